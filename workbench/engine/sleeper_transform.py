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
then fit in one core's L2 cache beside the rail's state (docs/performance.md); 55 kB with the
FFT below.

An even block of even size n (a DST-IV, y_i = sum_m x_m sin(pi (2m+1)(2i+1) / (4n))) whose half
M = n/2 has a factor 2 runs as a complex FFT of size M instead (derived here): with
a_p = x_(2p), b_p = x_(n-1-2p) and z_p = (b_p + i a_p) e^(-i pi p / n), p < M,
Y_q = e^(-i pi (4q+1) / (4n)) sum_p z_p e^(-2 pi i p q / M) gives y_(2q) = Re Y_q and
y_(n-1-2q) = Im Y_q (the pairs (2q, n-1-2q) of outputs, the angle (4p+1)(4q+1) pi/(4n) split into
2 pi p q / M and twiddles). The FFT is radix 2 (decimation in time) down to the odd part M_b of M,
whose DFTs are direct: ~4 M M_b + 4 M log2(M/M_b) + 8 M real multiply-adds against n^2 = 4 M^2
(at 400 sleepers the top block 40 000 -> ~11 000).

Layout of a plan (the kernel's shared arrays, kernels.modal_rail):

* ``perm`` [N] int32: position p of the kernel's work row holds column perm[p] of the folded
  vector: level 0's even columns, level 1's, ..., then the base level's even and odd columns.
* ``perm`` then holds, after its N entries, each FFT level's input order (position k of the FFT's
  work rows takes z_p, p = perm[LV_FFT_ORDER + k]: the recursive even/odd order of decimation in time).
* ``levels`` [n_levels, N_LV] int32 (columns kernels.layout.LV_*): per level (top first, base
  last) its size N_l, the offset of its symmetric block E_l (ceil(N_l/2)^2 values, row-major) in
  ``table`` (-1 where the block runs by the FFT), the offset of its columns in the work row, for
  the base level the offset of its odd block O_b [ceil(N_b/2), floor(N_b/2)] followed by its
  transpose (-1 on the other levels), and for an FFT level the offset of its tables, of its input
  order in ``perm``, and M_b (-1, -1, 0 elsewhere).
* ``table`` [*] float64: the blocks, packed. An FFT level's tables, each a pair (c, s) that
  multiplies by c - i s: pre-twiddles cos, sin(pi p / n) [M each], post-twiddles
  cos, sin(pi (4q+1) / (4n)) [M each], the base DFT cos, sin(2 pi j k / M_b) [M_b^2 each], then per
  radix-2 stage of half-size h = M_b 2^t its twiddles cos, sin(pi k / h) [h each].
"""

from dataclasses import dataclass

import numpy as np

from kernels.layout import (LV_EVEN, LV_FFT, LV_FFT_BASE, LV_FFT_ORDER, LV_ODD, LV_SEG, LV_SIZE, N_LV)

MIN_SPLIT_SIZE = 8   # sizes at or below this (or odd) are the base level: the split stops there
MIN_FFT_SIZE = 16    # even blocks of at least this size whose half is even run by the FFT


@dataclass(frozen=True)
class SleeperTransformPlan:
    perm: np.ndarray     # [N + sum M] int32, folded column at work-row position p; the FFT input orders
    levels: np.ndarray   # [n_levels, N_LV] int32
    table: np.ndarray    # [*] float64, packed blocks (dimensionless sines and twiddles)

    @property
    def n_sleepers(self) -> int:
        return int(self.levels[0, LV_SIZE])

    @property
    def multiply_adds(self) -> int:
        """Real multiply-adds of one product (w = T g or h = T^T f) for one vector: n^2 per direct
        block; an FFT block 8 M (pre- and post-twiddles) + 4 M M_b (base DFTs) + 4 M per radix-2 stage."""
        out = 0
        for size, odd, fft, mb in self.levels[:, [LV_SIZE, LV_ODD, LV_FFT, LV_FFT_BASE]].tolist():
            n = (size + 1) // 2
            if fft >= 0:
                m = n // 2
                out += 8 * m + 4 * m * mb + 4 * m * int(round(np.log2(m // mb)))
            else:
                out += n * n
            if odd >= 0:
                out += n * (size - n)
        return out


def _even_block(size: int) -> np.ndarray:
    n = (size + 1) // 2
    i = np.arange(n)
    return np.sin(np.pi * np.outer(2 * i + 1, 2 * i + 1) / (2 * size))


def _fft_order(idx: np.ndarray, mb: int) -> list[int]:
    """Decimation-in-time input order: the even-indexed half's order, then the odd half's, down to
    blocks of mb."""
    if len(idx) == mb:
        return list(idx)
    return _fft_order(idx[0::2], mb) + _fft_order(idx[1::2], mb)


def _fft_tables(n: int) -> tuple[np.ndarray, list[int], int]:
    """(packed tables, input order, M_b) of the DST-IV of even size n by a complex FFT of M = n/2."""
    m = n // 2
    mb = m
    while mb % 2 == 0:
        mb //= 2
    p = np.arange(m)
    jk = np.outer(np.arange(mb), np.arange(mb))
    parts = [np.cos(np.pi * p / n), np.sin(np.pi * p / n),
             np.cos(np.pi * (4 * p + 1) / (4 * n)), np.sin(np.pi * (4 * p + 1) / (4 * n)),
             np.cos(2 * np.pi * jk / mb).ravel(), np.sin(2 * np.pi * jk / mb).ravel()]
    h = mb
    while h < m:
        k = np.arange(h)
        parts += [np.cos(np.pi * k / h), np.sin(np.pi * k / h)]
        h *= 2
    return np.concatenate(parts), _fft_order(np.arange(m), mb), mb


def _uses_fft(size: int, base: bool) -> bool:
    n = size // 2
    return not base and size % 2 == 0 and n % 4 == 0 and n >= MIN_FFT_SIZE


def plan(n_sleepers: int, fft: bool = True) -> SleeperTransformPlan:
    """The split of the N x N sleeper table for N = n_sleepers >= 1 (see the module docstring);
    ``fft`` False keeps every even block direct (the comparison in benchmarks/taichi_codegen.py)."""
    if n_sleepers < 1:
        raise ValueError(f"n_sleepers = {n_sleepers}: allowed >= 1")
    sizes = [n_sleepers]
    while sizes[-1] % 2 == 0 and sizes[-1] > MIN_SPLIT_SIZE:
        sizes.append(sizes[-1] // 2)
    blocks, levels, perm, orders = [], [], [], []
    offset = 0
    for lvl, size in enumerate(sizes):
        n = (size + 1) // 2
        base = lvl == len(sizes) - 1
        stride = 2 ** lvl                       # level l's column j is the top's column (j + 1) 2^l - 1
        row = [-1] * N_LV
        row[LV_SIZE], row[LV_SEG], row[LV_FFT_BASE] = size, len(perm), 0
        if fft and _uses_fft(size, base):
            tab, order, mb = _fft_tables(n)
            row[LV_FFT], row[LV_FFT_ORDER], row[LV_FFT_BASE] = offset, len(orders), mb
            orders.extend(order)
        else:
            tab = _even_block(size).ravel()
            row[LV_EVEN] = offset
        blocks.append(tab)
        offset += tab.size
        perm.extend((2 * m + 1) * stride - 1 for m in range(n))
        if base:                                # base level: the odd columns by their direct block
            no = size - n
            O = np.sin(np.pi * np.outer(2 * np.arange(n) + 1, 2 * np.arange(no) + 2) / (2 * size))
            row[LV_ODD] = offset
            blocks.extend([O.ravel(), O.T.ravel()])
            offset += 2 * O.size
            perm.extend((2 * m + 2) * stride - 1 for m in range(no))
        levels.append(row)
    assert sorted(perm) == list(range(n_sleepers))
    levels = np.array(levels, dtype=np.int32)
    levels[:, LV_FFT_ORDER] = np.where(levels[:, LV_FFT] >= 0, levels[:, LV_FFT_ORDER] + n_sleepers, -1)
    return SleeperTransformPlan(perm=np.array(perm + orders, dtype=np.int32), levels=levels,
                                table=np.ascontiguousarray(np.concatenate(blocks)))


def _dst4_fft(p: SleeperTransformPlan, lvl: int, x: np.ndarray) -> np.ndarray:
    """The even block of an FFT level applied to x [..., n], step by step as the kernel runs it
    (kernels.modal_rail.even_block_fft): pre-twiddles in input order, base DFTs, radix-2 stages,
    post-twiddles."""
    size, off, order, mb = p.levels[lvl, [LV_SIZE, LV_FFT, LV_FFT_ORDER, LV_FFT_BASE]].tolist()
    n = size // 2
    m = n // 2
    t = p.table
    pre_c, pre_s = t[off:off + m], t[off + m:off + 2 * m]
    post_c, post_s = t[off + 2 * m:off + 3 * m], t[off + 3 * m:off + 4 * m]
    bc = t[off + 4 * m:off + 4 * m + mb * mb].reshape(mb, mb)
    bs = t[off + 4 * m + mb * mb:off + 4 * m + 2 * mb * mb].reshape(mb, mb)
    tw = off + 4 * m + 2 * mb * mb
    q = p.perm[order:order + m]
    a, b = x[..., 2 * q], x[..., n - 1 - 2 * q]
    zr, zi = b * pre_c[q] + a * pre_s[q], a * pre_c[q] - b * pre_s[q]
    zr = zr.reshape(zr.shape[:-1] + (m // mb, mb))
    zi = zi.reshape(zi.shape[:-1] + (m // mb, mb))
    xr = (zr @ bc.T + zi @ bs.T).reshape(x.shape[:-1] + (m,))
    xi = (zi @ bc.T - zr @ bs.T).reshape(x.shape[:-1] + (m,))
    h = mb
    while h < m:
        o = tw + 2 * (h - mb)                   # stage of half-size h: cos [h], then sin [h]
        c, s = t[o:o + h], t[o + h:o + 2 * h]
        xr = xr.reshape(x.shape[:-1] + (m // (2 * h), 2, h))
        xi = xi.reshape(x.shape[:-1] + (m // (2 * h), 2, h))
        ur, ui, vr, vi = xr[..., 0, :], xi[..., 0, :], xr[..., 1, :], xi[..., 1, :]
        tr, ti = vr * c + vi * s, vi * c - vr * s
        xr = np.stack([ur + tr, ur - tr], axis=-2).reshape(x.shape[:-1] + (m,))
        xi = np.stack([ui + ti, ui - ti], axis=-2).reshape(x.shape[:-1] + (m,))
        h *= 2
    y = np.empty(x.shape)
    y[..., 0:n:2] = xr * post_c + xi * post_s
    y[..., n - 1::-2] = xi * post_c - xr * post_s
    return y


def _even(p: SleeperTransformPlan, lvl: int, x: np.ndarray) -> np.ndarray:
    """The level's even block applied to x [..., n] (symmetric: the same for the transpose)."""
    if p.levels[lvl, LV_FFT] >= 0:
        return _dst4_fft(p, lvl, x)
    size, off = int(p.levels[lvl, LV_SIZE]), int(p.levels[lvl, LV_EVEN])
    n = (size + 1) // 2
    return x @ p.table[off:off + n * n].reshape(n, n).T


def _odd_block(p: SleeperTransformPlan, lvl: int):
    size, off_o = int(p.levels[lvl, LV_SIZE]), int(p.levels[lvl, LV_ODD])
    n = (size + 1) // 2
    return p.table[off_o:off_o + n * (size - n)].reshape(n, size - n)


def synthesis(p: SleeperTransformPlan, g: np.ndarray) -> np.ndarray:
    """w = T g over the last axis, by the plan's levels in the kernel's order (NumPy twin of
    kernels.modal_rail.sleeper_values without the normalisation)."""
    ns = p.n_sleepers
    x = np.asarray(g, dtype=float)[..., p.perm[:ns]]
    base = len(p.levels) - 1
    size, seg = int(p.levels[base, LV_SIZE]), int(p.levels[base, LV_SEG])
    n = (size + 1) // 2
    w = _butterfly(_even(p, base, x[..., seg:seg + n]), x[..., seg + n:seg + size] @ _odd_block(p, base).T, size)
    for lvl in range(base - 1, -1, -1):
        size, seg = int(p.levels[lvl, LV_SIZE]), int(p.levels[lvl, LV_SEG])
        w = _butterfly(_even(p, lvl, x[..., seg:seg + size // 2]), w, size)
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
        size, seg = int(p.levels[lvl, LV_SIZE]), int(p.levels[lvl, LV_SEG])
        n = (size + 1) // 2
        rev = d[..., ::-1][..., :n]
        s = d[..., :n] + rev
        dd = d[..., :n] - rev
        if size % 2:                            # the middle sleeper is its own mirror
            s[..., n - 1] = d[..., n - 1]
            dd[..., n - 1] = 0.0
        hp[..., seg:seg + n] = _even(p, lvl, s)     # E symmetric: the same block serves the transpose
        if p.levels[lvl, LV_ODD] >= 0:
            hp[..., seg + n:seg + size] = dd @ _odd_block(p, lvl)
        d = dd
    h = np.empty(f.shape)
    h[..., p.perm[:p.n_sleepers]] = hp
    return h
