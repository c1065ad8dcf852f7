"""Random search: the paper's manual midpoint draws (eq. 9), automated.

``evaluations`` genomes drawn uniformly in the gene bounds, ``batch_size`` at a time, each batch
evaluated in one vectorized call and logged as one "generation".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from search.problem.problem import Objectives
from search.algorithms.base import Algorithm, parameter_keys


@dataclass(frozen=True)
class RandomParameters:
    """What random search reads from ``algorithm``."""

    evaluations: int      # draws in all
    batch_size: int       # draws per vectorized call and log row


class RandomSearch(Algorithm):
    name = "random"
    description = "uniform random draws in the gene bounds"
    Parameters = RandomParameters
    keys = parameter_keys(RandomParameters)

    @classmethod
    def budget_text(cls, config) -> str:
        return f"{config.evaluations} draws in batches of {config.batch_size}"

    @classmethod
    def generation_size(cls, config, largest: bool = True, genes: int = 0
                        ) -> tuple[int, str]:
        return min(config.batch_size, config.evaluations), "algorithm.batch_size"

    @property
    def done(self) -> bool:
        return self.told >= self.parameters.evaluations

    @property
    def total_generations(self) -> int:
        return math.ceil(self.parameters.evaluations / self.parameters.batch_size)

    def ask(self) -> np.ndarray:
        size = min(self.parameters.batch_size, self.parameters.evaluations - self.told)
        return self.rng.uniform(self.low, self.high, size=(size, self.n_genes))

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        self._told(genomes)
