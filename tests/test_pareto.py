"""Pareto utilities on hand-made cases (minimisation)."""
import numpy as np
import pytest

from search.problem.pareto import hypervolume_2d, non_dominated_2d


def non_dominated(objectives: np.ndarray) -> np.ndarray:
    """The reference: mask (P,) of the points of ``objectives`` (P, M) no other point dominates
    (no worse in every objective, better in one; all minimised), by comparing every pair."""
    f = np.asarray(objectives, dtype=float)
    if f.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    no_worse = (f[:, None, :] <= f[None, :, :]).all(axis=2)   # [i, j]: i no worse than j
    better = (f[:, None, :] < f[None, :, :]).any(axis=2)
    dominated = (no_worse & better).any(axis=0)
    return ~dominated


def test_non_dominated_hand_case():
    """(1,3), (2,2), (3,1) trade off; (2,3) and (3,3) are dominated."""
    points = np.array([[1, 3], [2, 2], [3, 1], [2, 3], [3, 3]], dtype=float)
    expected = [True, True, True, False, False]
    assert non_dominated(points).tolist() == expected
    assert non_dominated_2d(points).tolist() == expected


def test_duplicates_of_a_front_point_are_kept_and_weak_domination_removes():
    """Equal points do not dominate each other; (1,2) dominates (1,3) (equal first, better second)."""
    points = np.array([[1, 2], [1, 2], [1, 3], [0.5, 4]], dtype=float)
    assert non_dominated(points).tolist() == [True, True, False, True]
    assert non_dominated_2d(points).tolist() == [True, True, False, True]


def test_fast_and_plain_filters_agree_on_random_points():
    """The O(P log P) 2-D filter equals the all-pairs definition, ties included."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        points = rng.integers(0, 8, size=(40, 2)).astype(float)
        assert (non_dominated_2d(points) == non_dominated(points)).all()


def test_hypervolume_of_one_point_is_a_rectangle():
    assert hypervolume_2d(np.array([[1.0, 2.0]]), (4.0, 5.0)) == pytest.approx(9.0)


def test_hypervolume_staircase():
    """Three points of a staircase: 2*1 + 1*2 + 1*3 = 7 against (4, 4)."""
    points = np.array([[1, 3], [2, 2], [3, 1]], dtype=float)
    assert hypervolume_2d(points, (4.0, 4.0)) == pytest.approx(1 * 1 + 1 * 2 + 1 * 3)


def test_dominated_and_outside_points_add_nothing():
    """Dominated points, points beyond the reference and non-finite points do not count."""
    points = np.array([[1, 3], [2, 2], [3, 1]], dtype=float)
    extra = np.array([[2.5, 2.5], [5, 0.5], [0.5, 5], [np.nan, 0], [np.inf, 1]])
    assert hypervolume_2d(np.vstack([points, extra]), (4.0, 4.0)) == pytest.approx(6.0)
    assert hypervolume_2d(np.empty((0, 2)), (1.0, 1.0)) == 0.0


def test_hypervolume_is_monotone_under_adding_points():
    """Adding a point never lowers the hypervolume; adding a dominating one raises it."""
    rng = np.random.default_rng(5)
    points = rng.uniform(0, 1, size=(30, 2))
    before = hypervolume_2d(points, (1.0, 1.0))
    assert hypervolume_2d(np.vstack([points, rng.uniform(0, 1, (5, 2))]), (1, 1)) >= before
    assert hypervolume_2d(np.vstack([points, [[0.0, 0.0]]]), (1, 1)) == pytest.approx(1.0)
