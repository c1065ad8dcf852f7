"""Pareto utilities for minimisation: non-dominated filtering and the exact 2-D hypervolume."""
from __future__ import annotations

import numpy as np


def non_dominated(objectives: np.ndarray) -> np.ndarray:
    """Mask of the points no other point dominates (all objectives minimised).

    A point dominates another when it is no worse in every objective and better in one.
    Duplicates of a non-dominated point are all kept.

    Args:
        objectives: shape (P, M).

    Returns:
        Boolean mask, shape (P,).
    """
    f = np.asarray(objectives, dtype=float)
    if f.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    no_worse = (f[:, None, :] <= f[None, :, :]).all(axis=2)   # [i, j]: i no worse than j
    better = (f[:, None, :] < f[None, :, :]).any(axis=2)
    dominated = (no_worse & better).any(axis=0)
    return ~dominated


def non_dominated_2d(objectives: np.ndarray) -> np.ndarray:
    """Same as :func:`non_dominated` for M = 2, in O(P log P) (for large archives)."""
    f = np.asarray(objectives, dtype=float)
    order = np.lexsort((f[:, 1], f[:, 0]))          # by f0, then f1
    mask = np.zeros(f.shape[0], dtype=bool)
    best_f1 = np.inf
    last = None
    for index in order:
        point = (f[index, 0], f[index, 1])
        if point[1] < best_f1:
            mask[index] = True
            best_f1 = point[1]
            last = point
        elif last is not None and point == last:
            mask[index] = True                      # an exact duplicate of a front point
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
    f = np.asarray(objectives, dtype=float).reshape(-1, 2)
    r0, r1 = reference
    f = f[(f[:, 0] < r0) & (f[:, 1] < r1) & np.isfinite(f).all(axis=1)]
    if f.shape[0] == 0:
        return 0.0
    f = f[non_dominated_2d(f)]
    f = f[np.argsort(f[:, 0])]                      # f0 increasing, so f1 decreasing
    widths = np.diff(np.append(f[:, 0], r0))
    return float(np.sum(widths * (r1 - f[:, 1])))
