"""Pareto utilities for minimisation: non-dominated filtering and the exact 2-D hypervolume."""
from __future__ import annotations

import numpy as np


def non_dominated_2d(objectives: np.ndarray) -> np.ndarray:
    """Mask of the points no other point dominates (two objectives, both minimised), shape (P,)
    of ``objectives`` (P, 2), in O(P log P). A point dominates another when it is no worse in
    both objectives and better in one; duplicates of a non-dominated point are all kept.

    Vectorised sweep: sorted by f0 then f1, a point is on the front when its f1 is below every
    earlier one (NaN never is, and does not count as earlier); exact duplicates of a front point,
    which the sort puts right after it, are kept with it.
    """
    f = np.asarray(objectives, dtype=float).reshape(-1, 2)
    n_points = f.shape[0]
    mask = np.zeros(n_points, dtype=bool)
    if n_points == 0:
        return mask
    order = np.lexsort((f[:, 1], f[:, 0]))          # by f0, then f1
    s = f[order]
    earlier_best = np.empty(n_points)
    earlier_best[0] = np.inf
    np.minimum.accumulate(np.where(np.isnan(s[:-1, 1]), np.inf, s[:-1, 1]),  # NaN: ignored
                          out=earlier_best[1:])
    front = s[:, 1] < earlier_best
    # Runs of exactly equal points (0.0 == -0.0; a NaN equals nothing): a run whose first point
    # is on the front is kept whole; no later point of a run can be on the front by itself.
    starts = np.ones(n_points, dtype=bool)
    starts[1:] = (s[1:, 0] != s[:-1, 0]) | (s[1:, 1] != s[:-1, 1])
    run = np.cumsum(starts) - 1
    mask[order] = front[starts][run]
    return mask


def hypervolume_2d(objectives: np.ndarray, reference: tuple[float, float]) -> float:
    """Exact area dominated by the points and bounded by the reference point (minimisation).

    Points that do not strictly dominate the reference contribute nothing.

    Args:
        objectives: shape (P, 2).
        reference: (r0, r1), in the units of the objectives.

    Returns:
        The area, in the product of the objectives' units.
    """
    f = _within(np.asarray(objectives, dtype=float).reshape(-1, 2), reference)
    f = f[non_dominated_2d(f)]
    return _area(f[np.argsort(f[:, 0])], reference)   # f0 increasing, so f1 decreasing


def front_hypervolume_2d(front: np.ndarray, reference: tuple[float, float]) -> float:
    """:func:`hypervolume_2d` of a ``front`` (F, 2) that is non-dominated already and sorted
    by increasing f0 (as :class:`search.problem.archive.Archive` keeps one), without filtering
    and sorting it again: the same terms in the same places, so the same sum."""
    return _area(_within(np.asarray(front, dtype=float).reshape(-1, 2), reference), reference)


def _within(f: np.ndarray, reference: tuple[float, float]) -> np.ndarray:
    """The points (P, 2) that strictly dominate the reference point, finite ones only."""
    return f[(f[:, 0] < reference[0]) & (f[:, 1] < reference[1]) & np.isfinite(f).all(axis=1)]


def _area(f: np.ndarray, reference: tuple[float, float]) -> float:
    """Area dominated by non-dominated points (F, 2) sorted by increasing f0, up to the
    reference point they all dominate."""
    if f.shape[0] == 0:
        return 0.0
    r0, r1 = reference
    widths = np.diff(np.append(f[:, 0], r0))
    return float(np.sum(widths * (r1 - f[:, 1])))


def merge_front_2d(front: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What joining ``candidates`` (K, 2) to a ``front`` (F, 2) does to it, without redoing the
    union: :func:`non_dominated_2d` of ``concatenate([front, candidates])`` split in two, in
    O(K log F) when no candidate enters, O(F + K log F) when some do.

    ``front`` is a non-dominated set (exact duplicates allowed, as :func:`non_dominated_2d`
    keeps them) sorted by increasing f0, so its f1 never increases along it. Neither holds NaN.

    Returns:
        (dominated (F,): the front points some candidate dominates, enters (K,): the
        candidates on the front of the union).
    """
    front = np.asarray(front, dtype=float).reshape(-1, 2)
    candidates = np.asarray(candidates, dtype=float).reshape(-1, 2)
    f0, f1 = front[:, 0], front[:, 1]
    q0, q1 = candidates[:, 0], candidates[:, 1]
    dominated = np.zeros(front.shape[0], dtype=bool)
    enters = np.ones(candidates.shape[0], dtype=bool)
    if front.shape[0]:
        # Of the front points with f0 <= q0, the last has the lowest f1: it dominates q if
        # anything on the front does (an exact duplicate of q does not).
        last = np.searchsorted(f0, q0, side="right") - 1
        p0, p1 = f0[last], f1[last]                  # last = -1 (none) is masked out
        enters = ~((last >= 0) & (p1 <= q1) & ((p1 < q1) | (p0 < q0)))
        if not enters.any():                         # the generation found nothing new
            return dominated, enters
    # Among the candidates, only those off the front's reach need comparing: one the front
    # dominates dominates nothing the front does not (dominance is transitive).
    enters[enters] = non_dominated_2d(candidates[enters])
    if not front.shape[0] or not enters.any():
        return dominated, enters
    # A candidate on the union's front dominates the front points with f0 >= q0 and f1 >= q1
    # but one of them unequal: the positions [f0 >= q0, f1 > q1) and [f0 > q0, f1 >= q1) along
    # the front (f1 non-increasing: -f1 is sorted). A candidate off it dominates none that
    # another candidate on it does not (dominance is transitive).
    q0, q1 = q0[enters], q1[enters]
    starts = np.concatenate([np.searchsorted(f0, q0, side="left"),
                             np.searchsorted(f0, q0, side="right")])
    ends = np.concatenate([np.searchsorted(-f1, -q1, side="left"),
                           np.searchsorted(-f1, -q1, side="right")])
    size = front.shape[0] + 1
    depth = (np.bincount(starts, minlength=size)
             - np.bincount(np.maximum(starts, ends), minlength=size))   # empty ranges: 0
    return np.cumsum(depth[:-1]) > 0, enters
