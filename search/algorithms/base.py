"""What every search algorithm shares: seeding, whole-generation evaluation, the archive, the log.

An algorithm is a small state machine: ``start()`` evaluates the initial generation, ``step()``
one more, ``done`` says when the budget is spent. The runner drives it, logs a row after each call
and checkpoints ``state()``; ``restore(state)`` continues exactly where it stopped.

Every random draw of a run comes from two sources, both derived from the run's seed with
``np.random.SeedSequence(seed)`` and both held by the algorithm: a numpy ``Generator`` (initial
genomes, random draws) and a private Python ``random`` state that DEAP's operators use (see
``deap_setup.own_random``). Nothing depends on which process or how many workers ran it.
"""
from __future__ import annotations

import numpy as np

from ..config import AlgorithmConfig
from ..pareto import hypervolume_2d, non_dominated_2d
from ..problem import Objectives, Problem
from .deap_setup import build_toolbox, python_random_state

#: Columns of convergence.csv, in order. ``best_work`` and ``best_peak_torque`` are the best so
#: far; ``median_work`` and ``infeasible`` describe the genomes evaluated in that generation;
#: ``front_size`` and ``hypervolume`` the non-dominated set of every feasible genome so far;
#: ``wall_time`` (s since the run began) is the only one that differs between two runs of the
#: same config and seed.
LOG_COLUMNS = ("generation", "evaluations", "best_work", "median_work", "best_peak_torque",
               "front_size", "hypervolume", "infeasible", "wall_time")


class Algorithm:
    """Base class; subclasses implement ``start`` and ``step``.

    Args:
        problem: what to optimise.
        config: the algorithm's settings.
        seed: the run's seed.
        reference: hypervolume reference point (W in J, peak torque in Nm).
    """

    name = "base"

    def __init__(self, problem: Problem, config: AlgorithmConfig, seed: int,
                 reference: tuple[float, float]):
        self.problem = problem
        self.config = config
        self.reference = reference
        numpy_seed, python_seed = np.random.SeedSequence(seed).spawn(2)
        self.rng = np.random.Generator(np.random.PCG64(numpy_seed))
        self.random_state = [python_random_state(python_seed)]
        self.low, self.high = problem.bounds()
        self.generation = -1
        self.evaluations = 0
        self.elapsed = 0.0          # s of wall time spent in start/step, kept by the runner
        self.archive_genomes = np.empty((0, problem.n_genes))
        self.archive_objectives = np.empty((0, 2))
        self.best_genome: np.ndarray | None = None
        self.best_work = np.inf
        self._last: Objectives | None = None

    # -- to implement
    def start(self) -> None:
        raise NotImplementedError

    def step(self) -> None:
        raise NotImplementedError

    @property
    def done(self) -> bool:
        return self.generation >= self.config.generations

    # -- shared machinery
    def evaluate(self, genomes: np.ndarray) -> Objectives:
        """Evaluate one generation in one call; update the archive, the best and the counters."""
        objectives = self.problem.evaluate(genomes)
        self.evaluations += genomes.shape[0]
        matrix = objectives.matrix()
        feasible = objectives.feasible
        if feasible.any():
            index = int(np.argmin(np.where(feasible, objectives.work, np.inf)))
            if objectives.work[index] < self.best_work:
                self.best_work = float(objectives.work[index])
                self.best_genome = np.array(genomes[index], dtype=float)
            pool_genomes = np.concatenate([self.archive_genomes, genomes[feasible]])
            pool = np.concatenate([self.archive_objectives, matrix[feasible]])
            front = np.flatnonzero(non_dominated_2d(pool))
            # A genome evaluated again (an elite, an unchanged child) is one point, not two.
            first = {}
            for index in front:
                first.setdefault(pool_genomes[index].tobytes(), index)
            keep = np.fromiter(first.values(), dtype=np.intp, count=len(first))
            self.archive_genomes, self.archive_objectives = pool_genomes[keep], pool[keep]
        self._last = objectives
        return objectives

    def log_row(self) -> dict:
        """The convergence row after the latest ``start``/``step``."""
        last = self._last
        feasible = last.feasible
        works = last.evaluation.total_work[feasible]
        return {
            "generation": self.generation,
            "evaluations": self.evaluations,
            "best_work": self.best_work,
            "median_work": float(np.median(works)) if works.size else float("nan"),
            "best_peak_torque": float(self.archive_objectives[:, 1].min())
            if self.archive_objectives.size else float("nan"),
            "front_size": int(self.archive_objectives.shape[0]),
            "hypervolume": hypervolume_2d(self.archive_objectives, self.reference),
            "infeasible": int((~feasible).sum()),
            "wall_time": self.elapsed,
        }

    def front(self) -> tuple[np.ndarray, np.ndarray]:
        """Non-dominated (work, peak torque) of every feasible genome evaluated so far.

        Returns:
            (genomes (F, D), objectives (F, 2)), sorted by increasing work.
        """
        order = np.argsort(self.archive_objectives[:, 0], kind="stable")
        return self.archive_genomes[order], self.archive_objectives[order]

    # -- checkpoints
    def state(self) -> dict:
        """Everything needed to continue the run (picklable; the problem is not included)."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("problem", "config", "rng")}
        state["rng"] = self.rng.bit_generator.state
        return state

    def restore(self, state: dict) -> None:
        state = dict(state)
        self.rng.bit_generator.state = state.pop("rng")
        self.__dict__.update(state)



class PopulationAlgorithm(Algorithm):
    """An algorithm with a DEAP population and a toolbox of operators built from the config.

    The toolbox is rebuilt from the config, not checkpointed; the population is.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.toolbox = build_toolbox(self.config, self.low, self.high)
        self.population: list = []

    def state(self) -> dict:
        state = super().state()
        state.pop("toolbox")
        return state
