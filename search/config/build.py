"""From a validated config to the objects a run works with: family, problem, reference point.

Plots, reports and the runner all build their problem here, so a config means one thing.
"""
from __future__ import annotations

import functools

import numpy as np

from search.config import RunConfig
from search.problem.problem import Problem
from search.trajectories.paper_table import compute_table1


def build_family(config: RunConfig):
    """The trajectory family a config names, from the family registry (built once per config:
    :meth:`RunConfig.family_model`)."""
    return config.family_model()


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


#: How far beyond its anchors (the paper's four techniques and the sharpest straight-line motion,
#: see :func:`hypervolume_reference`) the default reference point lies, on both axes.
REFERENCE_MARGIN = 2.0
#: How far above the largest torque limit the default reference's peak lies when every joint
#: has one (a front holds feasible genomes only, none of whose peaks exceeds its joint's limit).
LIMIT_MARGIN = 1.1


def sharpest_line_objectives(config: RunConfig) -> tuple[float, float]:
    """(total work J, peak torque Nm) of the sharpest straight-line motion a search may make on
    the config's task: the linear technique with blends of ``MIN_BLEND_STEPS`` time steps (at
    most T/2), the shortest feature the grid resolves."""
    from search.config import MIN_BLEND_STEPS
    from search.dynamics.inverse import evaluate
    from search.trajectories.techniques import linear
    task = config.task_model()
    blend = min(MIN_BLEND_STEPS * task.dt, task.duration / 2)
    result = evaluate(linear(task, blend), task.dt, config.robot_model())
    return float(result.total_work[0]), float(result.max_peak_torque[0])


def hypervolume_reference(config: RunConfig) -> tuple[float, float]:
    """The config's reference point (first objective, second objective), or the default: in J
    and Nm, ``REFERENCE_MARGIN`` x the largest work and the largest peak torque of the paper's
    four techniques and of the sharpest straight-line motion (:func:`sharpest_line_objectives`)
    on the run's task and arm.

    The default depends on the task, the arm and the grid only (not on the family, the
    algorithm or the seed), so runs of one task compare on one scale. The techniques bound the
    work of the smooth, low-peak end of a front; the sharpest motion the peak of its impulsive,
    low-work end (a push over the shortest phase the grid resolves), which on the 2-link and
    the paper's tasks is 2.7 and 6.2 times the techniques' largest peak; the margin covers the
    fronts of every family and algorithm measured there (their largest peak: 1.35 x the sharpest
    motion's). Where every joint has a torque limit (the robot's or ``algorithm.torque_limit``,
    the tighter of the two), no front point's peak exceeds the largest of them, and the peak
    coordinate is at most ``LIMIT_MARGIN`` x that limit.
    """
    if config.algorithm.hypervolume_reference is not None:
        return config.algorithm.hypervolume_reference
    points = np.array(list(technique_objectives(config).values())
                      + [sharpest_line_objectives(config)])
    work, peak = REFERENCE_MARGIN * points.max(axis=0)
    limits = [v for v in (config.robot_model().torque_limits, config.algorithm.torque_limit)
              if v]
    if limits:   # every joint limited: no feasible genome, so no front point, peaks above them
        peak = min(peak, LIMIT_MARGIN * float(np.minimum.reduce(
            [np.asarray(v, dtype=float) for v in limits]).max()))
    return float(work), float(peak)


@functools.lru_cache(maxsize=32)
def _work_bound(robot, start: tuple, end: tuple, duration: float) -> float:
    from search.dynamics.bound import BoundNotApplicable, work_lower_bound
    from search.dynamics.task import Task
    try:
        return work_lower_bound(robot, Task(start=start, end=end, duration=duration,
                                            steps=3)).bound
    except BoundNotApplicable:
        return float("nan")


def work_bound(config: RunConfig) -> float:
    """The physical lower bound on the work of the config's task, d^2 / T^2 in J (see
    ``search.dynamics.bound``); computed once per robot, postures and duration in a process. NaN where
    no bound holds (an arm with gravity: ``search.dynamics.bound.not_applicable_reason`` says why);
    results files write it as null."""
    task = config.task_model()
    return _work_bound(config.robot_model(), task.start, task.end, task.duration)
