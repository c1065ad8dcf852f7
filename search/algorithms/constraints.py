"""Deb's rules for constraints (Deb 2000; the constrained domination of NSGA-II, Deb et al. 2002).

A genome's objectives and its constraint violation (``Objectives.violation``: 0 where feasible,
larger the further it is from feasible) are kept apart, and compared in this order:

1. a feasible genome beats an infeasible one;
2. of two infeasible genomes, the smaller violation wins (equal violations: neither);
3. of two feasible genomes, the objectives decide (Pareto dominance, or the one objective).

Two forms of the same rules, one for each way the algorithms compare:

* :class:`ConstrainedFitness`, a DEAP fitness that carries the violation: its ordering (used by
  tournaments, ``selBest`` and elitism) and its ``dominates`` (used by ``selTournamentDCD`` and
  DEAP's own ``sortNondominated``) follow the rules;
* :func:`constrained_dominance`, the same ``dominates`` for every pair of a population at once,
  for the vectorized non-dominated sort (``nondominated``).

Where every genome is feasible both reduce exactly to the unconstrained comparisons, so
unconstrained runs are what they were before constraints were handled this way.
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
