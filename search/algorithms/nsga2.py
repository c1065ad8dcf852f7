"""NSGA-II (Deb et al. 2002) on (total work, peak torque), with DEAP's selection.

Each generation: binary tournaments on dominance and crowding (``selTournamentDCD``), crossover
of each pair with probability ``crossover.probability``, mutation of each child with
``mutation.probability``, one vectorized evaluation of the children, and ``selNSGA2`` on parents
plus children (the same choices as DEAP's, its non-dominated sort vectorized in
``nondominated``). Constraints (a torque or joint limit) by Deb's constrained domination, in
the tournaments and the sort alike: a feasible genome dominates an infeasible one, of two
infeasible ones the smaller violation dominates, feasible ones compare by Pareto dominance
(``constraints``). The population must be a multiple of 4 (``selTournamentDCD``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from deap import creator, tools

from search.problem.problem import Objectives
from search.algorithms.base import PopulationAlgorithm, parameter_keys
from search.algorithms.deap_setup import (genome_array, make_individuals, own_random, rates, set_fitness)
from search.algorithms.nondominated import select_nsga2

if TYPE_CHECKING:   # the config names the algorithms: importing it here would be a cycle
    from search.config import OperatorConfig


@dataclass(frozen=True)
class NSGA2Parameters:
    """What NSGA-II reads from ``algorithm`` (its selection is fixed: DCD tournaments)."""

    population: int             # a multiple of 4
    generations: int            # after the initial one
    crossover: OperatorConfig   # names from ``deap_setup.OPERATORS``
    mutation: OperatorConfig


class NSGA2(PopulationAlgorithm):
    name = "nsga2"
    description = "NSGA-II, a front of the two objectives"
    Parameters = NSGA2Parameters
    keys = parameter_keys(NSGA2Parameters)
    individual_class = "WorkPeakIndividual"

    @classmethod
    def validate(cls, config, fail) -> None:
        if config.population % 4:
            raise fail("algorithm.population", f"must be a multiple of 4 for nsga2, "
                                               f"got {config.population}")

    def ask(self) -> np.ndarray:
        if self.generation < 0:
            genomes = self.rng.uniform(self.low, self.high,
                                       size=(self.parameters.population, self.n_genes))
            self._offspring = make_individuals(genomes, creator.WorkPeakIndividual)
        else:
            crossover, mutation = rates(self.parameters)
            with own_random(self.random_state) as draw:
                parents = tools.selTournamentDCD(self.population, len(self.population))
                offspring = [self.toolbox.clone(ind) for ind in parents]
                for first, second in zip(offspring[::2], offspring[1::2]):
                    if draw.random() <= crossover:
                        self.toolbox.mate(first, second)
                        del first.fitness.values, second.fitness.values
                for child in offspring:
                    if draw.random() <= mutation:
                        self.toolbox.mutate(child)
                        del child.fitness.values
            self._offspring = offspring
        self._pending = [ind for ind in self._offspring if not ind.fitness.valid]
        return genome_array(self._pending, self.n_genes)

    @staticmethod
    def _select(individuals: list, k: int) -> list:
        """DEAP's ``selNSGA2(individuals, k)``, the same choices and crowding distances, with
        the whole population's constrained non-dominated sort in numpy
        (``nondominated.select_nsga2``)."""
        values = np.array([ind.fitness.values for ind in individuals], dtype=float)
        violation = np.array([ind.fitness.violation for ind in individuals], dtype=float)
        chosen, crowding = select_nsga2(values, k, violation)
        for individual, distance in zip(individuals, crowding.tolist()):
            if distance == distance:
                individual.fitness.crowding_dist = distance
        return [individuals[i] for i in chosen.tolist()]

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        if objectives is not None:
            set_fitness(self._pending, objectives.matrix(), objectives.violation)
        if self.generation < 0:   # sets the crowding distances the first tournaments use
            self.population = self._select(self._offspring, len(self._offspring))
        else:
            self.population = self._select(self.population + self._offspring,
                                           len(self.population))
        self._pending = self._offspring = []
        self._told(genomes)
