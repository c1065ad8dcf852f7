"""A search problem: robot + task + trajectory family, with objectives for whole generations."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .dynamics import Evaluation, evaluate, inverse_dynamics, torque_history
from .families import MultiSegment
from .spline import evaluate_on_grid
from .fused import evaluate_knots, numba_available
from .robot import Robot
from .task import Task

#: Samples per chunk of trajectories generated and evaluated at once (64 MiB of angles at J = 3).
CHUNK_SAMPLES = 1 << 21

#: Objective value given to infeasible genomes (non-finite torques, or a violated torque limit,
#: to which the violation in Nm is added): above any work (J) or peak torque (Nm) of a planar arm
#: here, so it loses every comparison, yet finite, so crowding distances and medians stay
#: defined; small enough that violations down to ~1e-10 Nm still order the infeasible ones.
INFEASIBLE = 1e6


@dataclass(frozen=True)
class Objectives:
    """Objectives of a generation of P genomes.

    Attributes:
        evaluation: per-joint work and peaks, (P, J) each (J, Nm), as computed.
        violation: torque-limit excess, sum_i max(0, peak_i - limit_i) in Nm, shape (P,);
            infinite where the evaluation is not finite.
    """

    evaluation: Evaluation
    violation: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.violation == 0

    @property
    def work(self) -> np.ndarray:
        """Total work in J, INFEASIBLE (+ violation) where infeasible, shape (P,)."""
        return np.where(self.feasible, self.evaluation.total_work,
                        INFEASIBLE + np.minimum(self.violation, INFEASIBLE))

    @property
    def peak_torque(self) -> np.ndarray:
        """max_i max_t |Gamma_i| in Nm, INFEASIBLE (+ violation) where infeasible, shape (P,)."""
        return np.where(self.feasible, self.evaluation.max_peak_torque,
                        INFEASIBLE + np.minimum(self.violation, INFEASIBLE))

    def matrix(self) -> np.ndarray:
        """(work, peak_torque) as shape (P, 2), for multi-objective selection."""
        return np.stack([self.work, self.peak_torque], axis=1)


@dataclass(frozen=True)
class Problem:
    """What a search optimises.

    Attributes:
        robot: the arm.
        task: the manoeuvre and its grid.
        family: maps genomes (P, D) to trajectories (P, N + 1, J).
        torque_limit: per-joint limits on |Gamma_i| in Nm, or None.
        threads: evaluator threads (None: all cores); results do not depend on it.
    """

    robot: Robot
    task: Task
    family: Any
    torque_limit: tuple[float, ...] | None = None
    threads: int | None = None

    @property
    def analytic(self) -> bool:
        """True for families with exact states and a quadrature of their own (spline, dense);
        False for the via-point families, evaluated by the paper's forward differences."""
        return not isinstance(self.family, MultiSegment)

    @property
    def n_genes(self) -> int:
        return self.family.n_genes(self.task.n_joints)

    @property
    def gene_names(self) -> list[str]:
        return self.family.gene_names(self.task.n_joints)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each (D,); the analytic families' scale with the task."""
        if self.analytic:
            return self.family.bounds(self.task)
        return self.family.bounds(self.task.n_joints)

    def initial_genome(self) -> np.ndarray:
        """A sensible genome to start a local search from: the straight line."""
        if self.analytic:
            return self.family.initial_genome(self.task)
        return self.family.straight_line_genome(self.task.n_joints)

    def decode(self, genomes: np.ndarray) -> dict[str, np.ndarray]:
        """The named parameters of genomes (P, D): the family's own ``decode``."""
        return self.family.decode(np.atleast_2d(np.asarray(genomes, dtype=float)), self.task)

    def trajectories(self, genomes: np.ndarray, refine: int = 1) -> np.ndarray:
        """Joint angles (P, N * refine + 1, J) in rad for genomes (P, D)."""
        task = self.task if refine == 1 else self.task.refined(refine)
        return self.family.trajectories(genomes, task)

    def history(self, genome: np.ndarray) -> dict[str, np.ndarray]:
        """Time histories of one genome on the task's grid, as
        ``search.dynamics.torque_history`` gives them: the analytic families' exact states at
        the samples, the via-point families' forward differences (the objective's own)."""
        genome = np.asarray(genome, dtype=float)[None]
        if not self.analytic:
            return torque_history(self.trajectories(genome), self.task.dt, self.robot)
        q, qd, qdd = self.family.states(genome, self.task.times, self.task)
        torque = inverse_dynamics(q, qd, qdd, self.robot)
        return {"t": self.task.times, "q": q, "qd": qd, "qdd": qdd, "torque": torque,
                "power": torque * qd}

    def evaluate(self, genomes: np.ndarray, refine: int = 1) -> Objectives:
        """Objectives of a whole generation in one vectorized call.

        Via-point families: with numba, the family's knots go to
        :func:`search.fused.evaluate_knots`, which generates the angles inside the kernel: the
        same bits as generating them with the family's numpy code and evaluating those, but in
        O(P) memory, whatever P and the grid. Without numba, the family's trajectories are
        generated and evaluated in chunks of ``CHUNK_SAMPLES`` samples.

        Analytic families (spline, dense): the work integral on the family's own quadrature,
        which resolves every phase of the motion however short (``search.states``); with
        ``refine``, the independent check: exact states on a uniform grid ``refine`` times finer
        than the task's (``search.spline.evaluate_on_grid``).

        Args:
            genomes: shape (P, D). Never written to.
            refine: evaluate on a grid this many times finer than the task's.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        task = self.task if refine == 1 else self.task.refined(refine)
        with np.errstate(all="ignore"):
            if self.analytic:
                result = (self.family.evaluate(genomes, self.task, self.robot) if refine == 1
                          else evaluate_on_grid(self.family, genomes, self.task, self.robot,
                                                factor=refine))
            elif numba_available():
                # The angles are generated inside the kernel from the knots, sample by sample
                # (the same bits as the family's numpy generator): nothing (P, N) sized exists.
                knot_times, knot_values, blend = self.family.knots(genomes, task)
                result = evaluate_knots(knot_times, knot_values, blend, task.times, task.dt,
                                        self.robot, threads=self.threads)
            else:
                result = self._evaluate_generated(genomes, task)
        violation = np.where(result.feasible, 0.0, np.inf)
        if self.torque_limit is not None:
            excess = np.maximum(result.peak_torque - np.asarray(self.torque_limit), 0.0).sum(1)
            violation = np.where(result.feasible, excess, violation)
        return Objectives(evaluation=result, violation=violation)

    def _evaluate_generated(self, genomes: np.ndarray, task: Task) -> Evaluation:
        """The numpy path: trajectories generated by the family, in chunks, then evaluated."""
        # Chunks bound the memory of the trajectories: about CHUNK_SAMPLES x J doubles each.
        step = max(1, CHUNK_SAMPLES // (task.steps + 1))
        work = np.empty((genomes.shape[0], task.n_joints))
        peak = np.empty_like(work)
        for start in range(0, genomes.shape[0], step):
            block = slice(start, start + step)
            part = evaluate(self.family.trajectories(genomes[block], task), task.dt,
                            self.robot, threads=self.threads)
            work[block], peak[block] = part.work, part.peak_torque
        return Evaluation(work=work, peak_torque=peak)
