"""The sleeper table's products by the recursive split (workbench.engine.sleeper_transform), the
plan the modal kernel runs, with its even blocks direct or by the FFT. Oracle: the direct products
with the full table T[i, k'] = sin(pi (k' + 1)(2 i + 1) / (2 N)) of workbench.model.rail_modal (the
folded sine columns at the bay-centre sleepers), for sizes whose split ends odd, ends even (powers
of two), does not split at all, or has FFT levels (N divisible by 8 from 32 up), both for the
plan's NumPy twin and for the kernel's own functions (kernels.modal_rail)."""

import functools

import numpy as np
import pytest

from kernels.layout import LV_FFT, LV_FFT_BASE, LV_FFT_ORDER, LV_SIZE
from workbench.engine.sleeper_transform import MIN_SPLIT_SIZE, plan, projection, synthesis
from workbench.model.rail_modal import geometry


def full_table(n: int) -> np.ndarray:
    return np.sin(np.pi * np.outer(2 * np.arange(n) + 1, np.arange(1, n + 1)) / (2 * n))


SIZES = [1, 2, 3, 4, 7, 8, 9, 10, 16, 25, 32, 44, 45, 64, 70, 96, 100, 101, 128, 200, 256, 400]


@pytest.mark.parametrize("fft", [True, False])
@pytest.mark.parametrize("n", SIZES)
def test_split_equals_the_full_table_both_ways(n, fft):
    """w = T g and h = T^T f by the plan's levels equal the direct products within 1e-14 of the
    sum of the terms' magnitudes (round-off of an n-term sum), for a batch of random vectors."""
    rng = np.random.default_rng(n)
    g = rng.standard_normal((3, n))
    T = full_table(n)
    p = plan(n, fft=fft)
    scale = np.abs(g) @ np.abs(T)
    assert np.max(np.abs(synthesis(p, g) - g @ T.T) / scale.max()) < 1e-14
    assert np.max(np.abs(projection(p, g) - g @ T) / scale.max()) < 1e-14


@pytest.mark.parametrize("n", SIZES)
def test_plan_is_a_permutation_with_consistent_levels(n):
    """Every folded column sits at exactly one work-row position; each level halves the one above,
    the split stops at an odd size or at MIN_SPLIT_SIZE; the packed table holds exactly the blocks
    the levels name."""
    p = plan(n)
    assert sorted(p.perm[:n].tolist()) == list(range(n))
    sizes = p.levels[:, LV_SIZE].tolist()
    assert sizes[0] == n and all(a == 2 * b for a, b in zip(sizes, sizes[1:]))
    assert sizes[-1] % 2 == 1 or sizes[-1] <= MIN_SPLIT_SIZE
    assert all(s % 2 == 0 and s > MIN_SPLIT_SIZE for s in sizes[:-1])
    nb = (sizes[-1] + 1) // 2
    expected = 2 * nb * (sizes[-1] - nb)
    n_orders = 0
    for s, fft, order, mb in p.levels[:, [LV_SIZE, LV_FFT, LV_FFT_ORDER, LV_FFT_BASE]]:
        if fft < 0:
            expected += ((s + 1) // 2) ** 2
            continue
        m = s // 4                              # FFT size: half the even block
        assert mb % 2 == 1 and m % mb == 0 and (m // mb) & (m // mb - 1) == 0 and m // mb >= 2
        assert sorted(p.perm[order:order + m].tolist()) == list(range(m))
        expected += 4 * m + 2 * mb * mb + 2 * (m - mb)
        n_orders += m
    assert p.table.size == expected and p.perm.size == n + n_orders
    assert (p.levels[:-1, 3] == -1).all() and p.levels[-1, 3] >= 0


def test_split_costs_a_third_of_the_full_table_and_the_fft_less():
    """Multiply-adds per product: direct even blocks N^2/4 + N^2/16 + ... -> ~N^2/3 for N = 2^k m
    (m odd, small), against N^2/2 for the mirror split alone; an odd N does not split
    (N (N+1)/2). With the FFT (400 sleepers: blocks of 200 and 100 by FFTs of 100 = 4 x 25 and
    50 = 2 x 25) 8 M + 4 M M_b + 4 M log2(M / M_b) per FFT block."""
    direct = 200 ** 2 + 100 ** 2 + 50 ** 2 + 25 ** 2 + 13 * 13 + 13 * 12
    assert plan(400, fft=False).multiply_adds == direct < 0.34 * 400 ** 2
    fft = (8 * 100 + 4 * 100 * 25 + 4 * 100 * 2) + (8 * 50 + 4 * 50 * 25 + 4 * 50 * 1) + 50 ** 2 + 25 ** 2 + 13 * 13 + 13 * 12
    assert plan(400).multiply_adds == fft < 0.4 * direct
    assert plan(101).multiply_adds == 51 * 101
    assert plan(100).multiply_adds == plan(100, fft=False).multiply_adds   # 100 = 4 x 25: no FFT level


def test_table_is_the_rail_geometrys_sleeper_table():
    """The plan's full-table oracle is the modal rail's own folded sine table (sleepers at the bay
    centres, workbench.model.rail_modal.geometry): the transform the kernel runs is the one the
    model defines, not a table of this test's making."""
    g = geometry(26.4, 0.6, 100)
    n = g.n_sleepers
    assert np.allclose(g.sleeper_sin, full_table(n), atol=1e-13)


def test_plan_refuses_an_empty_track():
    with pytest.raises(ValueError, match="n_sleepers"):
        plan(0)


@functools.cache
def _kernels():
    """The kernel's sleeper_values (on two rows) and project_loads on a [V, N_SCR, N] scratch array
    seen flat, [V, N_SCR N] (the kernel's scratch_flat)."""
    import taichi as ti

    from kernels.layout import SCR_FOLD_H, SCR_FOLD_P, SCR_LOAD_P, SCR_PAD_W, SCR_PROJ_P, SCR_WEB_F
    from kernels.modal_rail import project_loads, sleeper_values

    @ti.kernel
    def run(tab: ti.types.ndarray(dtype=ti.f64, ndim=1), lv: ti.types.ndarray(dtype=ti.i32, ndim=2),
            perm: ti.types.ndarray(dtype=ti.i32, ndim=1), scr: ti.types.ndarray(dtype=ti.f64, ndim=2),
            norm: ti.f64):
        for v in range(scr.shape[0]):
            sleeper_values(v, tab, lv, perm, scr, norm, SCR_FOLD_P, SCR_PAD_W, True)
            sleeper_values(v, tab, lv, perm, scr, norm, SCR_FOLD_H, SCR_WEB_F, True)
            project_loads(v, tab, lv, perm, scr, SCR_LOAD_P, SCR_PROJ_P, True)
    return run


@pytest.mark.parametrize("n", [9, 32, 45, 64, 96, 100, 128, 200, 400])
def test_kernel_functions_equal_the_full_table(taichi_cpu, n):
    """kernels.modal_rail.sleeper_values (times the normalisation; twice, on two work rows, as a
    discrete web's two sheets run it) and project_loads, run in a Taichi kernel on random rows,
    equal the full table's products within 1e-13 of the terms' magnitudes — FFT levels included
    (32 and up, divisible by 8)."""
    from kernels.layout import N_SCR, SCR_FOLD_H, SCR_FOLD_P, SCR_LOAD_P, SCR_PAD_W, SCR_PROJ_P, SCR_WEB_F
    rng = np.random.default_rng(100 + n)
    scr = rng.standard_normal((2, N_SCR, n))
    start = scr.copy()
    p = plan(n)
    _kernels()(p.table, p.levels, p.perm, scr.reshape(scr.shape[0], -1), 0.7)   # a view: scr is updated
    T = full_table(n)
    for row_in, row_out, M, norm in ((SCR_FOLD_P, SCR_PAD_W, T, 0.7), (SCR_FOLD_H, SCR_WEB_F, T, 0.7),
                                      (SCR_LOAD_P, SCR_PROJ_P, T.T, 1.0)):
        want = norm * start[:, row_in] @ M.T
        scale = norm * (np.abs(start[:, row_in]) @ np.abs(M.T)).max()
        assert np.max(np.abs(scr[:, row_out] - want)) < 1e-13 * scale, (n, row_out)
