"""The sleeper table's products by a recursive split (a fast discrete sine transform in the
kernel's own terms): the plan the modal kernel runs and its NumPy twin.

With the sleepers at the bay centres x_i = (i + 1/2) l_s, every folded sine column k' of the modal
rail is T[i, k'] = sin(pi (k' + 1)(2 i + 1) / (2 N)) at sleeper i (N sleepers; the table of
workbench.model.rail_modal). The kernel needs two products of it per step: the rail at the
sleepers w = T g (a DST-III up to scaling) and the sleeper loads projected back h = T^T f (a DST-II).

The split (derived here, checked by tests/test_sleeper_transform.py against the full table):

* mirror symmetry, T[N-1-i, k] = (-1)^k T[i, k]: with E_i the sum over the even columns and O_i
  the sum over the odd ones, w_i = E_i + O_i and w_(N-1-i) = E_i - O_i for i < ceil(N/2);
* the even columns' block E[i, m] = sin(pi (2m + 1)(2i + 1) / (2N)) is symmetric in (i, m)
  (a DST-IV of size N/2), so one table serves both products, each read row by row;
* the odd columns' block is the same transform at half the size,
  sin(pi (2m + 2)(2i + 1) / (2N)) = sin(pi (m + 1)(2i + 1) / (2 (N/2))), so O = T_(N/2) g_odd,
  and the split recurses while the size is even (and above MIN_SPLIT_SIZE).

At the bottom (an odd size, or a small one) the mirror split is done with the direct odd block.
Cost per product ~N^2/4 + N^2/16 + ... ~ N^2/3 multiply-adds against N^2/2 for the mirror split
alone (N^2 for the full table), and the tables the kernel streams every step shrink from N^2 to
~N^2/3 values: at 400 sleepers 0.43 MB against 1.28 MB for the mirror split's two tables, which
then fit in one core's L2 cache beside the rail's state (docs/performance.md).

Layout of a plan (the kernel's shared arrays, kernels.modal_rail):

* ``perm`` [N] int32: position p of the kernel's work row holds column perm[p] of the folded
  vector: level 0's even columns, level 1's, ..., then the base level's even and odd columns.
* ``levels`` [n_levels, 4] int32 (columns kernels.layout.LV_*): per level (top first, base last) its size N_l, the offset of its
  symmetric block E_l (ceil(N_l/2)^2 values, row-major) in ``table``, the offset of its columns in
  the work row, and for the base level the offset of its odd block O_b [ceil(N_b/2), floor(N_b/2)]
  followed by its transpose (-1 on the other levels).
* ``table`` [*] float64: the blocks, packed.
"""

from dataclasses import dataclass

import numpy as np

from kernels.layout import LV_ODD, LV_SIZE

MIN_SPLIT_SIZE = 8   # sizes at or below this (or odd) are the base level: the split stops there


@dataclass(frozen=True)
class SleeperTransformPlan:
    perm: np.ndarray     # [N] int32, folded column at work-row position p
    levels: np.ndarray   # [n_levels, N_LV] int32
    table: np.ndarray    # [*] float64, packed blocks (dimensionless sines)

    @property
    def n_sleepers(self) -> int:
        return int(self.levels[0, LV_SIZE])

    @property
    def multiply_adds(self) -> int:
        """Multiply-adds of one product (w = T g or h = T^T f) for one vector."""
        out = 0
        for size, _, _, odd in self.levels:
            n = (size + 1) // 2
            out += n * n + (n * (size - n) if odd >= 0 else 0)
        return out


def _even_block(size: int) -> np.ndarray:
    n = (size + 1) // 2
    i = np.arange(n)
    return np.sin(np.pi * np.outer(2 * i + 1, 2 * i + 1) / (2 * size))


def plan(n_sleepers: int) -> SleeperTransformPlan:
    """The split of the N x N sleeper table for N = n_sleepers >= 1 (see the module docstring)."""
    if n_sleepers < 1:
        raise ValueError(f"n_sleepers = {n_sleepers}: allowed >= 1")
    sizes = [n_sleepers]
    while sizes[-1] % 2 == 0 and sizes[-1] > MIN_SPLIT_SIZE:
        sizes.append(sizes[-1] // 2)
    blocks, levels, perm = [], [], []
    offset = 0
    for lvl, size in enumerate(sizes):
        n = (size + 1) // 2
        stride = 2 ** lvl                       # level l's column j is the top's column (j + 1) 2^l - 1
        E = _even_block(size)
        row = [size, offset, len(perm), -1]
        blocks.append(E.ravel())
        offset += E.size
        perm.extend((2 * m + 1) * stride - 1 for m in range(n))
        if lvl == len(sizes) - 1:               # base level: the odd columns by their direct block
            no = size - n
            O = np.sin(np.pi * np.outer(2 * np.arange(n) + 1, 2 * np.arange(no) + 2) / (2 * size))
            row[LV_ODD] = offset
            blocks.extend([O.ravel(), O.T.ravel()])
            offset += 2 * O.size
            perm.extend((2 * m + 2) * stride - 1 for m in range(no))
        levels.append(row)
    out = SleeperTransformPlan(perm=np.array(perm, dtype=np.int32), levels=np.array(levels, dtype=np.int32),
                               table=np.ascontiguousarray(np.concatenate(blocks)))
    assert sorted(out.perm.tolist()) == list(range(n_sleepers))
    return out


def _blocks(p: SleeperTransformPlan, lvl: int):
    size, off_e, seg, off_o = (int(x) for x in p.levels[lvl])
    n = (size + 1) // 2
    E = p.table[off_e:off_e + n * n].reshape(n, n)
    O = p.table[off_o:off_o + n * (size - n)].reshape(n, size - n) if off_o >= 0 else None
    return size, n, seg, E, O


def synthesis(p: SleeperTransformPlan, g: np.ndarray) -> np.ndarray:
    """w = T g over the last axis, by the plan's levels in the kernel's order (NumPy twin of
    kernels.modal_rail.sleeper_values without the normalisation)."""
    x = np.asarray(g, dtype=float)[..., p.perm]
    size, n, seg, E, O = _blocks(p, len(p.levels) - 1)
    e = x[..., seg:seg + n] @ E.T
    o = x[..., seg + n:seg + size] @ O.T
    w = _butterfly(e, o, size)
    for lvl in range(len(p.levels) - 2, -1, -1):
        size, n, seg, E, _ = _blocks(p, lvl)
        w = _butterfly(x[..., seg:seg + n] @ E.T, w, size)
    return w


def _butterfly(e: np.ndarray, o: np.ndarray, size: int) -> np.ndarray:
    """w_i = e_i + o_i, w_(size-1-i) = e_i - o_i (the middle of an odd size: e_i alone, o_i = 0)."""
    n = e.shape[-1]
    w = np.empty(e.shape[:-1] + (size,))
    w[..., :n] = e + o
    w[..., size - n:][..., ::-1] = e - o
    if size % 2:
        w[..., n - 1] = e[..., n - 1] + o[..., n - 1]
    return w


def projection(p: SleeperTransformPlan, f: np.ndarray) -> np.ndarray:
    """h = T^T f over the last axis (NumPy twin of kernels.modal_rail.project_loads)."""
    f = np.asarray(f, dtype=float)
    hp = np.empty(f.shape)
    d = f
    for lvl in range(len(p.levels)):
        size, n, seg, E, O = _blocks(p, lvl)
        rev = d[..., ::-1][..., :n]
        s = d[..., :n] + rev
        dd = d[..., :n] - rev
        if size % 2:                            # the middle sleeper is its own mirror
            s[..., n - 1] = d[..., n - 1]
            dd[..., n - 1] = 0.0
        hp[..., seg:seg + n] = s @ E            # E symmetric: rows serve the transpose
        if O is not None:
            hp[..., seg + n:seg + size] = dd @ O
        d = dd
    h = np.empty(f.shape)
    h[..., p.perm] = hp
    return h
