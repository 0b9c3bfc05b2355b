"""The sleeper table's products by the recursive split (workbench.engine.sleeper_transform), the
plan the modal kernel runs. Oracle: the direct products with the full table
T[i, k'] = sin(pi (k' + 1)(2 i + 1) / (2 N)) of workbench.model.rail_modal (the folded sine columns
at the bay-centre sleepers), for sizes whose split ends odd, ends even (powers of two), or does
not split at all."""

import numpy as np
import pytest

from workbench.engine.sleeper_transform import MIN_SPLIT_SIZE, plan, projection, synthesis
from workbench.model.rail_modal import geometry


def full_table(n: int) -> np.ndarray:
    return np.sin(np.pi * np.outer(2 * np.arange(n) + 1, np.arange(1, n + 1)) / (2 * n))


SIZES = [1, 2, 3, 4, 7, 8, 9, 10, 16, 25, 44, 45, 64, 70, 100, 101, 128, 200, 400]


@pytest.mark.parametrize("n", SIZES)
def test_split_equals_the_full_table_both_ways(n):
    """w = T g and h = T^T f by the plan's levels equal the direct products within 1e-14 of the
    sum of the terms' magnitudes (round-off of an n-term sum), for a batch of random vectors."""
    rng = np.random.default_rng(n)
    g = rng.standard_normal((3, n))
    T = full_table(n)
    p = plan(n)
    scale = np.abs(g) @ np.abs(T)
    assert np.max(np.abs(synthesis(p, g) - g @ T.T) / scale.max()) < 1e-14
    assert np.max(np.abs(projection(p, g) - g @ T) / scale.max()) < 1e-14


@pytest.mark.parametrize("n", SIZES)
def test_plan_is_a_permutation_with_consistent_levels(n):
    """Every folded column sits at exactly one work-row position; each level halves the one above,
    the split stops at an odd size or at MIN_SPLIT_SIZE; the packed table holds exactly the blocks
    the levels name."""
    p = plan(n)
    assert sorted(p.perm.tolist()) == list(range(n))
    sizes = p.levels[:, 0].tolist()
    assert sizes[0] == n and all(a == 2 * b for a, b in zip(sizes, sizes[1:]))
    assert sizes[-1] % 2 == 1 or sizes[-1] <= MIN_SPLIT_SIZE
    assert all(s % 2 == 0 and s > MIN_SPLIT_SIZE for s in sizes[:-1])
    nb = (sizes[-1] + 1) // 2
    expected = sum(((s + 1) // 2) ** 2 for s in sizes) + 2 * nb * (sizes[-1] - nb)
    assert p.table.size == expected
    assert (p.levels[:-1, 3] == -1).all() and p.levels[-1, 3] >= 0


def test_split_costs_a_third_of_the_full_table_for_even_sizes():
    """Multiply-adds per product: N^2/4 + N^2/16 + ... -> ~N^2/3 for N = 2^k m (m odd, small),
    against N^2/2 for the mirror split alone; an odd N does not split (N (N+1)/2)."""
    assert plan(400).multiply_adds == 200 ** 2 + 100 ** 2 + 50 ** 2 + 25 ** 2 + 13 * 13 + 13 * 12
    assert plan(400).multiply_adds < 0.34 * 400 ** 2
    assert plan(101).multiply_adds == 51 * 101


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
