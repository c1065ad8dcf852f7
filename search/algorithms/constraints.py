"""Deb's rules for constraints (Deb 2000; the constrained domination of NSGA-II, Deb et al. 2002).

A genome's objectives and its constraint violation (``Objectives.violation``: 0 where feasible,
larger the further it is from feasible) are kept apart, and compared in this order:

1. a feasible genome beats an infeasible one;
2. of two infeasible genomes, the smaller violation wins (equal violations: neither);
3. of two feasible genomes, the objectives decide (Pareto dominance, or the one objective).

Three forms of the same rules, one for each way the algorithms compare:

* :class:`ConstrainedFitness`, a DEAP fitness that carries the violation: its ordering (used by
  tournaments, ``selBest`` and elitism) and its ``dominates`` (used by ``selTournamentDCD`` and
  DEAP's own ``sortNondominated``) follow the rules;
* :func:`constrained_dominance`, the same ``dominates`` for every pair of a population at once,
  for the vectorized non-dominated sort (``nondominated``);
* :func:`deb_tiers` and :func:`deb_ranks`, the total order of one objective under one or more
  levels of constraints, as plain arrays, for strategies that rank one number per genome
  (CMA-ES): it never depends on the objective's scale; :func:`deb_not_worse`, the same order
  between two genomes of each pair (differential evolution's trial against its target).

Where every genome is feasible they reduce exactly to the unconstrained comparisons.
"""
from __future__ import annotations

import numpy as np
from deap import base


class ConstrainedFitness(base.Fitness):
    """A DEAP fitness with a constraint violation (``violation``, >= 0; 0: feasible).

    Better means, in order: smaller violation, then larger weighted values (DEAP's ``wvalues``,
    compared lexicographically as DEAP does). ``dominates`` is Deb's constrained domination.
    """

    violation: float = 0.0

    def dominates(self, other: "ConstrainedFitness", obj=slice(None)) -> bool:
        if self.violation != other.violation:
            return self.violation < other.violation
        return self.violation == 0 and super().dominates(other, obj)

    # Each comparison is one frame, no tuple built: tournaments make millions of them.
    def __hash__(self) -> int:
        return hash((self.violation, self.wvalues))

    def __gt__(self, other) -> bool:
        if self.violation != other.violation:
            return self.violation < other.violation
        return self.wvalues > other.wvalues

    def __ge__(self, other) -> bool:
        if self.violation != other.violation:
            return self.violation < other.violation
        return self.wvalues >= other.wvalues

    def __lt__(self, other) -> bool:
        if self.violation != other.violation:
            return self.violation > other.violation
        return self.wvalues < other.wvalues

    def __le__(self, other) -> bool:
        if self.violation != other.violation:
            return self.violation > other.violation
        return self.wvalues <= other.wvalues

    def __eq__(self, other) -> bool:
        return self.violation == other.violation and self.wvalues == other.wvalues

    def __ne__(self, other) -> bool:
        return not self.__eq__(other)

    def __deepcopy__(self, memo):
        twin = super().__deepcopy__(memo)
        twin.violation = self.violation
        return twin


def constrained_dominance(values: np.ndarray, violation: np.ndarray | None = None) -> np.ndarray:
    """Deb's constrained domination of every pair: ``[i, j]`` is True when i dominates j.

    Args:
        values: minimised objectives, shape (F, M).
        violation: constraint violations, shape (F,), >= 0; None: all feasible (plain Pareto
            dominance).

    Returns:
        Boolean array, shape (F, F).
    """
    no_worse = (values[:, None, :] <= values[None, :, :]).all(axis=2)
    better = (values[:, None, :] < values[None, :, :]).any(axis=2)
    pareto = no_worse & better
    if violation is None:
        return pareto
    feasible = violation == 0
    return np.where(feasible[:, None] & feasible[None, :], pareto,
                    violation[:, None] < violation[None, :])


def deb_tiers(values: np.ndarray, *violations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deb's order of one minimised objective as (tier, key) per genome, compared
    lexicographically: the smaller tier wins, then the smaller key.

    Args:
        values: the objective, shape (P,).
        violations: levels of constraint violation, each shape (P,), >= 0 (0: satisfied), the
            most important first: a genome that violates level i ranks behind every genome that
            satisfies levels 0..i, whatever the later levels (CMA-ES's sweep: the problem's
            constraints, then the stage's peak limit).

    Returns:
        tier, int array (P,): 0 satisfies every level; K - i (K levels) violates level i first;
        K + 1 has a non-finite violation (a diverged evaluation) or, satisfying every level, a
        non-finite value. key, float array (P,): the value (tier 0), the violation of level i
        (tier K - i), 0 (tier K + 1, all equal).
    """
    values = np.asarray(values, dtype=float)
    tier = np.zeros(values.shape, dtype=np.int64)
    key = values.copy()
    undecided = np.ones(values.shape, dtype=bool)
    last = len(violations) + 1
    for level, violation in enumerate(violations):
        violation = np.asarray(violation, dtype=float)
        broken = undecided & ~(violation == 0)      # NaN counts as broken
        tier[broken] = np.where(np.isfinite(violation[broken]), last - 1 - level, last)
        key[broken] = violation[broken]
        undecided &= ~broken
    tier[undecided & ~np.isfinite(values)] = last
    key[tier == last] = 0.0
    return tier, key


def deb_ranks(values: np.ndarray, *violations: np.ndarray) -> np.ndarray:
    """Dense ranks of Deb's order (:func:`deb_tiers`, same arguments): 0 for the best, one more
    for each next distinct (tier, key); genomes Deb's rules do not separate share a rank.

    Returns:
        int array, shape (P,).
    """
    return dense_ranks(*deb_tiers(values, *violations))


def dense_ranks(tier: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Dense ranks of (tier, key) pairs compared lexicographically (see :func:`deb_ranks`)."""
    order = np.lexsort((key, tier))
    tier, key = tier[order], key[order]
    new = np.ones(order.size, dtype=np.int64)
    new[1:] = (tier[1:] != tier[:-1]) | (key[1:] != key[:-1])
    ranks = np.empty(order.size, dtype=np.int64)
    ranks[order] = np.cumsum(new) - 1
    return ranks


def deb_not_worse(values: np.ndarray, violation: np.ndarray, other_values: np.ndarray,
                  other_violation: np.ndarray) -> np.ndarray:
    """Whether each genome is at least as good as its counterpart by Deb's rules, one minimised
    objective and one level of constraints (:func:`deb_tiers`), shape (P,).

    Args:
        values, violation: the genomes' objective and violation (>= 0), shape (P,) each.
        other_values, other_violation: their counterparts', shape (P,) each.
    """
    tier, key = deb_tiers(values, violation)
    other_tier, other_key = deb_tiers(other_values, other_violation)
    return (tier < other_tier) | ((tier == other_tier) & (key <= other_key))
