"""Trajectories of a results folder with their objectives and time histories: :class:`Motion`.

A motion is a run's solution (a genome through the run's problem) or one of the paper's four
techniques on the config's task (sampled, evaluated by forward differences). The figures, the
reports and the explorer all draw these.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from search.config import RunConfig
from search.dynamics.inverse import evaluate, sampled_history
from search.problem.problem import Problem
from search.trajectories.paper_table import reference_trajectories
from search.trajectories.via_points import MultiSegment

__all__ = ["Motion", "genome_motion", "technique_motions"]


@dataclass(frozen=True, eq=False)
class Motion:
    """One trajectory of a results folder, with its objectives on the task's grid.

    Attributes:
        key: ``best_work``, ``knee``, ``lowest_peak``, or a paper technique's name.
        label: what the reports and figures call it.
        q: joint angles in rad, shape (N + 1, J).
        work: absolute work W_i of each joint in J, shape (J,).
        peak: max_t |Gamma_i| of each joint in Nm, shape (J,).
        total_work: W in J.
        max_peak: max_i max_t |Gamma_i| in Nm.
        blends: the (start, end) times in s of its parabolic blends (none for a family without
            blended knots).
        history: its time histories on the task's whole grid, what the history CSVs hold
            (``Problem.history``; ``search.dynamics.inverse.sampled_history`` for a technique):
            ``t`` (N + 1,) in s, and ``q``, ``qd``, ``qdd``, ``torque``, ``power``, each
            (N + 1, J) in SI units.

    ``work``, ``peak``, ``total_work`` and ``max_peak`` are the objectives' values (those of
    ``pareto.csv`` and ``best.json``): for the spline and dense families on their own quadrature,
    not from the history's samples.
    """

    key: str
    label: str
    q: np.ndarray
    work: np.ndarray
    peak: np.ndarray
    total_work: float
    max_peak: float
    blends: tuple[tuple[float, float], ...] = ()
    history: dict = field(default_factory=dict, repr=False)


def _one(history: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The first trajectory's arrays of a batch of histories ((P, S, J) -> (S, J))."""
    return {name: values if name == "t" else values[0] for name, values in history.items()}


def _windows(decoded: dict[str, np.ndarray]) -> tuple[tuple[float, float], ...]:
    """The blend windows (s) of the first genome of a family's ``decode``, if it has any."""
    windows = decoded.get("blend_windows")
    if windows is None:
        return ()
    return tuple((float(low), float(high)) for low, high in windows[0])


def genome_motion(problem: Problem, genome: np.ndarray, key: str, label: str) -> Motion:
    """The trajectory of one genome (D,) through ``problem``, with its objectives (the problem's
    own, as the run saved them), blend windows and time histories."""
    genome = np.asarray(genome, dtype=float)
    result = problem.evaluate(genome[None]).evaluation
    return Motion(key, label, problem.trajectories(genome[None])[0], result.work[0],
                  result.peak_torque[0], float(result.total_work[0]),
                  float(result.max_peak_torque[0]), _windows(problem.decode(genome)),
                  _one(problem.history(genome)))


def _technique_blends(name: str, config: RunConfig, task) -> tuple[tuple[float, float], ...]:
    """Blend windows of the paper's linear (no via point) and bilinear (one, at T/2) techniques:
    those of the via-point family they are, decoded; none for a+a- and cos_var."""
    via_points = {"linear": 0, "bilinear": 1}.get(name)
    if via_points is None:
        return ()
    family = MultiSegment(via_points=via_points, blend_duration=config.table1.blend_duration)
    return _windows(family.decode(family.straight_line_genome(task.n_joints)[None], task))


def technique_motions(config: RunConfig) -> dict[str, Motion]:
    """The paper's four techniques on the config's task, each evaluated once."""
    robot, task = config.robot_model(), config.task_model()
    trajectories = reference_trajectories(task, config.table1.blend_duration,
                                          np.radians(config.table1.bilinear_midpoint_deg))
    motions = {}
    for name, q in trajectories.items():
        result = evaluate(q[0][None], task.dt, robot)
        motions[name] = Motion(name, name, q[0], result.work[0], result.peak_torque[0],
                               float(result.total_work[0]), float(result.max_peak_torque[0]),
                               _technique_blends(name, config, task),
                               _one(sampled_history(q[0][None], task.dt, robot)))
    return motions
