"""The paper's four fixed techniques (a+a-, cos_var, linear, bilinear) and the blended
via-point paths they and the via-point families (:mod:`search.trajectories.via_points`) share.

Every generator is batch first: it returns joint angles of shape (P, N + 1, J) in rad on the
task's time grid, with no Python loop over trajectories or samples.

Blended via-point paths
-----------------------
The linear, bilinear and multi-segment trajectories share one construction. Take the piecewise
linear path through knots (tau_0, theta_0), ..., (tau_M, theta_M), held constant before tau_0 and
after tau_M, with tau_0 = b/2 and tau_M = T - b/2, and average it over a sliding window of width b
(the blend duration). Each corner becomes a parabolic blend of duration b centred on its knot, so:

* the motion starts at rest at t = 0 and arrives at rest at t = T, at the exact end postures;
* the accelerations are bounded (piecewise constant), the velocities continuous;
* with no interior knot it is the classic linear segment with parabolic blends, and with
  b = T/2 it is exactly the paper's a+a- technique (eq. 7 with p = 1/2);
* an interior corner is cut (the path passes near, not through, an interior knot), as in
  Craig's via-point scheme.

The window average of the path is computed in closed form from its antiderivative.
"""
from __future__ import annotations


import numpy as np

from search.dynamics.task import Task


def _ramp_integral(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Antiderivative, from -inf, of the ramp clip(x, a, b) - a (a < b), elementwise."""
    u = np.clip(x, a, b)
    return 0.5 * (u - a) ** 2 + (b - a) * np.maximum(x - b, 0.0)


def blended_path(t: np.ndarray, knot_times: np.ndarray, knot_values: np.ndarray,
                 blend: np.ndarray) -> np.ndarray:
    """Window-averaged piecewise-linear paths (see the module docstring).

    Args:
        t: sample times in s, shape (N + 1,).
        knot_times: increasing knot times in s, shape (P, M + 1); the first is blend/2, the last
            T - blend/2.
        knot_values: joint angles at the knots in rad, shape (P, M + 1, J).
        blend: blend duration b in s, shape (P,).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    half = (0.5 * blend)[:, None]
    later, earlier = t[None, :] + half, t[None, :] - half
    q = np.repeat(knot_values[:, :1, :], t.shape[0], axis=1)
    for j in range(knot_times.shape[1] - 1):  # loop over segments (few), never over samples
        a, b = knot_times[:, j:j + 1], knot_times[:, j + 1:j + 2]
        slope = (knot_values[:, j + 1] - knot_values[:, j]) / (b - a)  # (P, J) rad/s
        fraction = (_ramp_integral(later, a, b) - _ramp_integral(earlier, a, b)) / (2 * half)
        q += fraction[:, :, None] * slope[:, None, :]
    return q


def _straight(task: Task, shape: np.ndarray) -> np.ndarray:
    """theta_0 + s(t) (theta_F - theta_0) for a normalised time law s of shape (N + 1,)."""
    return (np.asarray(task.start) + shape[:, None] * task.displacement)[None]


def accel_decel(task: Task) -> np.ndarray:
    """The paper's a+a- technique (eq. 7, p = 1/2): constant acceleration, then deceleration.

    Returns:
        Joint angles in rad, shape (1, N + 1, J).
    """
    s = task.times / task.duration
    return _straight(task, np.where(s <= 0.5, 2 * s**2, 1 - 2 * (1 - s) ** 2))


def cos_var(task: Task) -> np.ndarray:
    """The paper's cos_var technique (eq. 8). Returns shape (1, N + 1, J) in rad."""
    return _straight(task, 0.5 * (1 - np.cos(np.pi * task.times / task.duration)))


def via_point_knots(task: Task, via_values: np.ndarray, blend: np.ndarray,
                    segment_weights: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knots of blended paths from the start posture through K via points to the end posture.

    Args:
        task: the task (postures, duration).
        via_values: interior knot angles in rad, shape (P, K, J); K may be 0.
        blend: blend duration in s, shape (P,), each in (0, T/2].
        segment_weights: relative durations of the K + 1 segments between tau_0 = b/2 and
            tau_M = T - b/2, shape (P, K + 1), positive; None means equal durations.

    Returns:
        (knot_times (P, K + 2) in s, knot_values (P, K + 2, J) in rad, blend (P,) in s): the
        arguments of :func:`blended_path`.
    """
    n_traj, n_via, _ = via_values.shape
    start = np.broadcast_to(np.asarray(task.start), (n_traj, 1, task.n_joints))
    end = np.broadcast_to(np.asarray(task.end), (n_traj, 1, task.n_joints))
    values = np.concatenate([start, via_values, end], axis=1)
    if segment_weights is None:
        segment_weights = np.ones((n_traj, n_via + 1))
    cumulative = np.concatenate(
        [np.zeros((n_traj, 1)), np.cumsum(segment_weights, axis=1)], axis=1)
    cumulative /= cumulative[:, -1:]
    first = 0.5 * blend[:, None]
    times = first + cumulative * (task.duration - 2 * first)
    return times, values, np.asarray(blend, dtype=float)


def via_point_path(task: Task, via_values: np.ndarray, blend: np.ndarray,
                   segment_weights: np.ndarray | None = None) -> np.ndarray:
    """Blended paths through via points (see :func:`via_point_knots` for the arguments).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    return blended_path(task.times, *via_point_knots(task, via_values, blend, segment_weights))


def linear(task: Task, blend_duration: float) -> np.ndarray:
    """The paper's linear technique: one segment with parabolic blends. Shape (1, N + 1, J)."""
    return via_point_path(task, np.zeros((1, 0, task.n_joints)), np.array([blend_duration]))


def bilinear(task: Task, midpoint: np.ndarray, blend_duration: float) -> np.ndarray:
    """The paper's bilinear technique: two blended segments through a midpoint at T/2.

    Args:
        midpoint: joint angles at T/2 in rad, shape (J,) or (P, J).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    mid = np.atleast_2d(np.asarray(midpoint, dtype=float))
    return via_point_path(task, mid[:, None, :], np.full(mid.shape[0], blend_duration))
