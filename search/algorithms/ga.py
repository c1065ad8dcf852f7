"""Single-objective genetic algorithm on total work, from DEAP's operators.

Generational, with elitism: each generation keeps the ``elites`` best unchanged, fills the rest by
``select`` then DEAP's ``varAnd`` (crossover with probability ``crossover.probability`` per pair,
mutation with ``mutation.probability`` per individual), and evaluates all new individuals in one
vectorized call. Defaults: tournament of 3, SBX (eta 15, p 0.9), polynomial mutation (eta 20,
1/D per gene), 2 elites.
"""
from __future__ import annotations

import heapq
from operator import attrgetter

from deap import algorithms, creator

from .base import PopulationAlgorithm
from .deap_setup import genome_array, make_individuals, own_random, rates


class GeneticAlgorithm(PopulationAlgorithm):
    name = "ga"

    def _assign(self, individuals: list) -> None:
        if not individuals:
            return
        objectives = self.evaluate(genome_array(individuals, self.low.size))
        for individual, work in zip(individuals, objectives.work.tolist()):
            individual.fitness.values = (work,)

    def start(self) -> None:
        genomes = self.rng.uniform(self.low, self.high, size=(self.config.population,
                                                              self.low.size))
        self.population = make_individuals(genomes, creator.WorkIndividual)
        self.generation = 0
        self._assign(self.population)

    def step(self) -> None:
        size, elites = self.config.population, min(self.config.elites, self.config.population)
        with own_random(self.random_state):
            # heapq.nlargest is documented equal to sorted(...)[:k], i.e. DEAP's selBest, but
            # O(P) for few elites instead of a full sort: 3% of a 200-individual generation.
            best = heapq.nlargest(elites, self.population, key=attrgetter("fitness"))
            kept = [self.toolbox.clone(ind) for ind in best]
            parents = self.toolbox.select(self.population, size - elites)
            offspring = algorithms.varAnd(parents, self.toolbox, *rates(self.config))
        self.generation += 1
        self._assign([ind for ind in offspring if not ind.fitness.valid])
        self.population = kept + offspring
