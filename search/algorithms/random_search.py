"""Random search: the paper's manual midpoint draws (eq. 9), automated.

``evaluations`` genomes drawn uniformly in the gene bounds, ``batch_size`` at a time, each batch
evaluated in one vectorized call and logged as one "generation".
"""
from __future__ import annotations

import math

import numpy as np

from ..problem import Objectives
from .base import Algorithm


class RandomSearch(Algorithm):
    name = "random"
    keys = frozenset({"evaluations", "batch_size"})

    @property
    def done(self) -> bool:
        return self.told >= self.config.evaluations

    @property
    def total_generations(self) -> int:
        return math.ceil(self.config.evaluations / self.config.batch_size)

    def ask(self) -> np.ndarray:
        size = min(self.config.batch_size, self.config.evaluations - self.told)
        return self.rng.uniform(self.low, self.high, size=(size, self.n_genes))

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        self._told(genomes)
