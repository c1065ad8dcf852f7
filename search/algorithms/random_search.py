"""Random search: the paper's manual midpoint draws (eq. 9), automated.

``evaluations`` genomes drawn uniformly in the gene bounds, ``batch_size`` at a time, each batch
evaluated in one vectorized call and logged as one "generation".
"""
from __future__ import annotations

import math

from .base import Algorithm


class RandomSearch(Algorithm):
    name = "random"

    @property
    def done(self) -> bool:
        return self.evaluations >= self.config.evaluations

    @property
    def total_generations(self) -> int:
        return math.ceil(self.config.evaluations / self.config.batch_size)

    def start(self) -> None:
        self.step()

    def step(self) -> None:
        size = min(self.config.batch_size, self.config.evaluations - self.evaluations)
        genomes = self.rng.uniform(self.low, self.high, size=(size, self.low.size))
        self.generation += 1
        self.evaluate(genomes)
