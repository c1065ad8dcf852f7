"""The numbers of the paper's Table 1: the four fixed techniques' works and peak torques on a
task (:func:`compute_table1`); :mod:`search.runs.table1` writes them beside the published ones."""
from __future__ import annotations

import numpy as np

from search.trajectories import techniques
from search.dynamics.inverse import evaluate
from search.dynamics.arm import Arm
from search.dynamics.task import Task


def reference_trajectories(task: Task, blend_duration: float,
                           bilinear_midpoint: np.ndarray) -> dict[str, np.ndarray]:
    """The paper's four techniques on ``task``, each of shape (1, N + 1, J) in rad.

    Args:
        blend_duration: blend duration in s of the linear and bilinear techniques.
        bilinear_midpoint: the bilinear midpoint at T/2 in rad, shape (J,).
    """
    return {
        "a+a-": techniques.accel_decel(task),
        "cos_var": techniques.cos_var(task),
        "linear": techniques.linear(task, blend_duration),
        "bilinear": techniques.bilinear(task, bilinear_midpoint, blend_duration),
    }


def compute_table1(robot: Arm, task: Task, blend_duration: float,
                   bilinear_midpoint: np.ndarray) -> dict[str, tuple[float, ...]]:
    """Our Table 1: per technique (W1, W2, W3, W, max_G1, max_G2, max_G3), in J and Nm."""
    rows = {}
    for technique, q in reference_trajectories(task, blend_duration, bilinear_midpoint).items():
        result = evaluate(q, task.dt, robot)
        rows[technique] = tuple(float(v) for v in np.concatenate(
            [result.work[0], result.total_work, result.peak_torque[0]]))
    return rows

