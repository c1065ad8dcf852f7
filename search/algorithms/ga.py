"""Single-objective genetic algorithm on total work, from DEAP's operators.

Generational, with elitism: each generation keeps the ``elites`` best unchanged, fills the rest by
``select`` then DEAP's ``varAnd`` (crossover with probability ``crossover.probability`` per pair,
mutation with ``mutation.probability`` per individual), and evaluates all new individuals in one
vectorized call. Defaults: tournament of 3, SBX (eta 15, p 0.9), polynomial mutation (eta 20,
1/D per gene), 2 elites.

Constraints (a torque or joint limit) by Deb's rules: tournaments and elitism compare
feasibility first, then the violation, then W (``constraints.ConstrainedFitness``).
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass
from operator import attrgetter
from typing import TYPE_CHECKING

import numpy as np
from deap import algorithms, creator

from search.problem.problem import Objectives
from search.algorithms.base import PopulationAlgorithm, parameter_keys
from search.algorithms.deap_setup import (genome_array, make_individuals, own_random, rates, set_fitness)

if TYPE_CHECKING:   # the config names the algorithms: importing it here would be a cycle
    from search.config import OperatorConfig


@dataclass(frozen=True)
class GAParameters:
    """What the GA reads from ``algorithm``."""

    population: int
    generations: int            # after the initial one
    elites: int                 # copied unchanged into the next generation
    selection: OperatorConfig   # names from ``deap_setup.OPERATORS``
    crossover: OperatorConfig
    mutation: OperatorConfig


class GeneticAlgorithm(PopulationAlgorithm):
    name = "ga"
    description = "single-objective genetic algorithm on the first objective, with elitism"
    Parameters = GAParameters
    keys = parameter_keys(GAParameters)
    individual_class = "WorkIndividual"

    @classmethod
    def validate(cls, config, fail) -> None:
        if config.elites >= config.population:
            raise fail("algorithm.elites", f"must be below algorithm.population "
                                           f"({config.population}), got {config.elites}")

    def ask(self) -> np.ndarray:
        if self.generation < 0:
            genomes = self.rng.uniform(self.low, self.high,
                                       size=(self.parameters.population, self.n_genes))
            self._kept, self._offspring = [], make_individuals(genomes, creator.WorkIndividual)
        else:
            size, elites = self.parameters.population, min(self.parameters.elites,
                                                       self.parameters.population)
            with own_random(self.random_state):
                # heapq.nlargest is documented equal to sorted(...)[:k], i.e. DEAP's selBest,
                # but O(P) for few elites instead of a full sort.
                best = heapq.nlargest(elites, self.population, key=attrgetter("fitness"))
                self._kept = [self.toolbox.clone(ind) for ind in best]
                parents = self.toolbox.select(self.population, size - elites)
                self._offspring = algorithms.varAnd(parents, self.toolbox, *rates(self.parameters))
        self._pending = [ind for ind in self._offspring if not ind.fitness.valid]
        return genome_array(self._pending, self.n_genes)

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        if objectives is not None:
            set_fitness(self._pending, objectives.first[:, None], objectives.violation)
        self.population = self._kept + self._offspring
        self._pending = self._kept = self._offspring = []
        self._told(genomes)
