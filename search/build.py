"""From a validated config to the objects a run works with: family, problem, reference point.

Plots, reports and the runner all build their problem here, so a config means one thing.
"""
from __future__ import annotations

import functools

import numpy as np

from .config import RunConfig
from .families import FAMILIES
from .problem import Problem
from .table1 import compute_table1


def build_family(config: RunConfig):
    """The trajectory family a config names, from the family registry (``families.FAMILIES``)."""
    return FAMILIES[config.family.name].build(config.family)


def build_problem(config: RunConfig, threads: int | None = None) -> Problem:
    """The problem a config describes; ``threads`` for its evaluator (None: all cores)."""
    return Problem(robot=config.robot_model(), task=config.task_model(),
                   family=build_family(config), torque_limit=config.algorithm.torque_limit,
                   threads=threads, objectives=config.objectives)


def technique_objectives(config: RunConfig) -> dict[str, tuple[float, float]]:
    """(total work J, peak torque Nm) of the paper's four techniques on the config's task."""
    rows = compute_table1(config.robot_model(), config.task_model(),
                          config.table1.blend_duration,
                          np.radians(config.table1.bilinear_midpoint_deg))
    # Each row is (W_1..W_J, W, max_G1..max_G_J): W sits after the J per-joint works.
    n_joints = config.task_model().n_joints
    return {name: (row[n_joints], max(row[n_joints + 1:])) for name, row in rows.items()}


def hypervolume_reference(config: RunConfig) -> tuple[float, float]:
    """The config's reference point, or 1.1 x the worst work and peak of the four techniques."""
    if config.algorithm.hypervolume_reference is not None:
        return config.algorithm.hypervolume_reference
    points = np.array(list(technique_objectives(config).values()))
    return tuple(float(v) for v in 1.1 * points.max(axis=0))


@functools.lru_cache(maxsize=32)
def _work_bound(robot, start: tuple, end: tuple, duration: float) -> float:
    from .bound import BoundNotApplicable, work_lower_bound
    from .task import Task
    try:
        return work_lower_bound(robot, Task(start=start, end=end, duration=duration,
                                            steps=3)).bound
    except BoundNotApplicable:
        return float("nan")


def work_bound(config: RunConfig) -> float:
    """The physical lower bound on the work of the config's task, d^2 / T^2 in J (see
    ``search.bound``); computed once per robot, postures and duration in a process. NaN where
    no bound holds (an arm with gravity: ``search.bound.not_applicable_reason`` says why);
    results files write it as null."""
    task = config.task_model()
    return _work_bound(config.robot_model(), task.start, task.end, task.duration)
