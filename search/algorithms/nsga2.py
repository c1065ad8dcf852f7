"""NSGA-II (Deb et al. 2002) on (total work, peak torque), with DEAP's selection.

Each generation: binary tournaments on dominance and crowding (``selTournamentDCD``), crossover
of each pair with probability ``crossover.probability``, mutation of each child with
``mutation.probability``, one vectorized evaluation of the children, and ``selNSGA2`` on parents
plus children. A per-joint torque limit, when set, is a constraint: violating genomes get
objectives beyond any feasible value, growing with the violation, so a feasible genome always
wins and among infeasible ones the smaller violation wins (Deb's constrained domination).
The population must be a multiple of 4 (``selTournamentDCD``).
"""
from __future__ import annotations

import random

from deap import creator, tools

from .base import PopulationAlgorithm
from .deap_setup import genome_array, make_individuals, own_random, rates


class NSGA2(PopulationAlgorithm):
    name = "nsga2"

    def _assign(self, individuals: list) -> None:
        objectives = self.evaluate(genome_array(individuals, self.low.size))
        for individual, row in zip(individuals, objectives.matrix().tolist()):
            individual.fitness.values = tuple(row)

    def start(self) -> None:
        genomes = self.rng.uniform(self.low, self.high, size=(self.config.population,
                                                              self.low.size))
        population = make_individuals(genomes, creator.WorkPeakIndividual)
        self.generation = 0
        self._assign(population)
        with own_random(self.random_state):
            self.population = tools.selNSGA2(population, len(population))  # sets crowding

    def step(self) -> None:
        crossover, mutation = rates(self.config)
        with own_random(self.random_state):
            parents = tools.selTournamentDCD(self.population, len(self.population))
            offspring = [self.toolbox.clone(ind) for ind in parents]
            for first, second in zip(offspring[::2], offspring[1::2]):
                if random.random() <= crossover:
                    self.toolbox.mate(first, second)
                    del first.fitness.values, second.fitness.values
            for child in offspring:
                if random.random() <= mutation:
                    self.toolbox.mutate(child)
                    del child.fitness.values
        self.generation += 1
        changed = [ind for ind in offspring if not ind.fitness.valid]
        if changed:
            self._assign(changed)
        with own_random(self.random_state):
            self.population = tools.selNSGA2(self.population + offspring, len(self.population))
