"""Differential evolution, DE/rand/1/bin (Storn and Price 1997), on the first objective.

Each generation, for every target genome x_i of the population: three other genomes r1, r2, r3,
distinct from each other and from i, give the mutant v = x_r1 + F (x_r2 - x_r3); the trial takes
each gene from v with probability CR (and at least one, at a random gene), else from x_i. A
trial that leaves the gene bounds is reflected back into them (then clipped, should the
reflection overshoot the other bound). The trial replaces its target when Deb's rules rank it
no worse (``constraints.deb_not_worse``: feasible first, then the smaller violation, then the
smaller objective), so the population never gets worse.

All draws come from the run's numpy Generator, whole generations at a time; the population
(genomes, objective, violation) is the checkpointed state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from search.algorithms.base import Algorithm, parameter_keys
from search.algorithms.constraints import deb_not_worse
from search.dynamics.keys import key, positive, probability
from search.problem.problem import Objectives

#: The largest F accepted: beyond 2 the difference vector overshoots the population's spread
#: and DE degenerates into a random search on the bounds.
MAX_F = 2.0


@dataclass(frozen=True)
class DEParameters:
    """What differential evolution reads from ``algorithm``."""

    population: int             # at least 4: each mutant needs three others
    generations: int            # after the initial one
    F: float = key(f"de: differential weight, the scale of the difference x_r2 - x_r3 added "
                   f"to the base genome x_r1, in (0, {MAX_F:g}]", positive, default=0.5)
    CR: float = key("de: crossover rate, the probability that a trial gene comes from the "
                    "mutant (one gene always does)", probability, default=0.9)


def distinct_others(rng: np.random.Generator, size: int, count: int) -> np.ndarray:
    """For each i < ``size``, ``count`` indices drawn uniformly without replacement from the
    others, shape (size, count).

    Each column is drawn among the indices not yet taken by the row (i and the earlier columns)
    and mapped past them in increasing order, so no draw is rejected.
    """
    taken = np.arange(size)[:, None]
    for column in range(count):
        draw = rng.integers(0, size - 1 - column, size=size)
        for excluded in np.sort(taken, axis=1).T:    # ascending: each shift may meet the next
            draw = draw + (draw >= excluded)
        taken = np.concatenate([taken, draw[:, None]], axis=1)
    return taken[:, 1:]


def reflect(genomes: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Genes outside [low, high] mirrored back at the bound they crossed (at low, then at
    high), then clipped where a gene still lies outside (more than a width beyond)."""
    genomes = np.where(genomes < low, 2 * low - genomes, genomes)
    genomes = np.where(genomes > high, 2 * high - genomes, genomes)
    return np.clip(genomes, low, high)


class DifferentialEvolution(Algorithm):
    name = "de"
    description = "differential evolution (DE/rand/1/bin) on the first objective"
    Parameters = DEParameters
    keys = parameter_keys(DEParameters)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.genomes = np.empty((0, self.n_genes))
        self.values = np.empty(0)
        self.violation = np.empty(0)

    @classmethod
    def validate(cls, config, fail) -> None:
        if config.population < 4:
            raise fail("algorithm.population", f"must be at least 4 for de (each mutant needs "
                                               f"three other genomes), got {config.population}")
        if config.F > MAX_F:
            raise fail("algorithm.F", f"must be at most {MAX_F:g}, got {config.F}")

    @classmethod
    def generation_seconds(cls, size: int, genes: int) -> dict[str, float]:
        return {"size": size * genes * 1e-7}   # a few numpy passes over the (P, D) genomes

    def ask(self) -> np.ndarray:
        size = self.parameters.population
        if self.generation < 0:
            return self.rng.uniform(self.low, self.high, size=(size, self.n_genes))
        x = self.genomes
        r1, r2, r3 = distinct_others(self.rng, size, 3).T
        mutant = x[r1] + self.parameters.F * (x[r2] - x[r3])
        crossed = self.rng.random(x.shape) < self.parameters.CR
        crossed[np.arange(size), self.rng.integers(0, self.n_genes, size=size)] = True
        return reflect(np.where(crossed, mutant, x), self.low, self.high)

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        if objectives is not None:
            values, violation = np.asarray(objectives.first), np.asarray(objectives.violation)
            if self.generation < 0:
                self.genomes, self.values, self.violation = (
                    genomes.copy(), values.copy(), violation.copy())
            else:
                better = deb_not_worse(values, violation, self.values, self.violation)
                self.genomes = np.where(better[:, None], genomes, self.genomes)
                self.values = np.where(better, values, self.values)
                self.violation = np.where(better, violation, self.violation)
        self._told(genomes)

    def state(self) -> dict:
        state = super().state()
        state.update(genomes=self.genomes, values=self.values, violation=self.violation)
        return state

    def restore(self, state: dict) -> None:
        super().restore(state)
        genomes = np.asarray(state["genomes"], dtype=float).reshape(-1, self.n_genes)
        values = np.asarray(state["values"], dtype=float)
        violation = np.asarray(state["violation"], dtype=float)
        if values.shape != (genomes.shape[0],) or violation.shape != values.shape:
            raise ValueError("population arrays of different lengths")
        if self.generation >= 0 and genomes.shape[0] != self.parameters.population:
            raise ValueError(f"a population of {genomes.shape[0]}, not "
                             f"{self.parameters.population}")
        self.genomes, self.values, self.violation = genomes, values, violation
