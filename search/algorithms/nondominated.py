"""NSGA-II's environmental selection on whole populations at once: DEAP's ``selNSGA2``, the same
choices bit for bit, in numpy, with Deb's constrained domination when violations are given
(``constraints``: what DEAP's own loop does on a ``ConstrainedFitness``).

DEAP's ``sortNondominated`` compares every pair of fitnesses in Python (4.4 million calls of
``Fitness.dominates`` in a 150-generation run of 100, 60% of the run). Here the dominance of all
pairs is one (F, F) array, and the fronts are peeled a whole front at a time. Every order DEAP
produces is kept, because later tournaments depend on it:

* individuals with equal fitness form one entry, in order of first appearance, and stay together;
* the first front lists its entries in that order; each later front lists an entry when the last
  of its dominators in the previous front is processed, i.e. ordered by (position of that
  dominator in the previous front, entry index), exactly DEAP's loop;
* crowding distances follow ``assignCrowdingDist``: Python's stable sort of the front by each
  objective in turn, each sort starting from the previous one's order, the same floating-point
  operations in the same order;
* the last front is cut by decreasing crowding distance, ties in front order (``sorted(...,
  reverse=True)`` is stable).

One departure: a crowding distance DEAP would make NaN (a front holding infinite objectives,
i.e. diverged evaluations) is 0 here, so such genomes lose the tie-breaks instead of poisoning
them.
"""
from __future__ import annotations

import numpy as np

from search.algorithms.constraints import constrained_dominance


def fronts_of(values: np.ndarray, k: int, violation: np.ndarray | None = None
              ) -> list[np.ndarray]:
    """The first fronts of ``values`` (minimised objectives, shape (P, M)) holding at least
    ``min(P, k)`` individuals, as index arrays in DEAP's order; with ``violation`` (P,), by
    Deb's constrained domination."""
    if k == 0 or values.shape[0] == 0:
        return []
    # Individuals are one entry when their fitnesses are equal: values and violation alike.
    keys = values if violation is None else np.column_stack([values, violation])
    unique, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")             # entries in order of first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    fits = unique[order]                                  # (F, M[+1]) distinct fitnesses
    members = [np.flatnonzero(rank[inverse] == e) for e in range(fits.shape[0])]
    objectives = values.shape[1]
    dominates = constrained_dominance(                    # [i, j]: entry i dominates entry j
        fits[:, :objectives], None if violation is None else fits[:, objectives])
    count = dominates.sum(axis=0)
    current = np.flatnonzero(count == 0)
    fronts = [current]
    placed = sum(members[e].size for e in current)
    wanted = min(values.shape[0], k)
    while placed < wanted:
        block = dominates[current]                        # (|current|, F)
        count = count - block.sum(axis=0)
        reached = np.flatnonzero((count == 0) & block.any(axis=0))
        if reached.size == 0:
            break
        last = block.shape[0] - 1 - np.argmax(block[::-1][:, reached], axis=0)
        current = reached[np.lexsort((reached, last))]
        fronts.append(current)
        placed += sum(members[e].size for e in current)
    return [np.concatenate([members[e] for e in front]) for front in fronts]


def crowding_distances(values: np.ndarray) -> np.ndarray:
    """DEAP's ``assignCrowdingDist`` of one front (values (F, M), minimised or not): shape (F,)."""
    count, objectives = values.shape
    distances = np.zeros(count)
    if count == 0:
        return distances
    order = np.arange(count)
    for i in range(objectives):
        order = order[np.argsort(values[order, i], kind="stable")]
        distances[order[0]] = np.inf
        distances[order[-1]] = np.inf
        low, high = values[order[0], i], values[order[-1], i]
        if high == low:
            continue
        norm = objectives * float(high - low)
        with np.errstate(invalid="ignore"):
            distances[order[1:-1]] += (values[order[2:], i] - values[order[:-2], i]) / norm
    return np.where(np.isnan(distances), 0.0, distances)


def select_nsga2(values: np.ndarray, k: int, violation: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """DEAP's ``selNSGA2(individuals, k)`` on their objective values.

    Args:
        values: minimised objectives of the individuals, shape (P, M).
        k: how many to choose.
        violation: their constraint violations, shape (P,) (0: feasible), for Deb's rules;
            None: all feasible.

    Returns:
        (chosen, crowding): the chosen individuals' indices in DEAP's order, shape (<= k,), and
        the crowding distance DEAP assigns to every individual placed in a front (NaN for the
        others), shape (P,).
    """
    values = np.asarray(values, dtype=float)
    if violation is not None:
        violation = np.asarray(violation, dtype=float)
    fronts = fronts_of(values, k, violation)
    crowding = np.full(values.shape[0], np.nan)
    for front in fronts:
        crowding[front] = crowding_distances(values[front])
    if not fronts:
        return np.empty(0, dtype=np.intp), crowding
    chosen = [front for front in fronts[:-1]]
    left = k - sum(front.size for front in chosen)
    if left > 0:
        last = fronts[-1]
        chosen.append(last[np.argsort(-crowding[last], kind="stable")[:left]])
    return np.concatenate(chosen) if chosen else np.empty(0, dtype=np.intp), crowding
