"""What an evaluator returns, and the paper's forward differences.

Shared by the numpy reference (:mod:`search.dynamics.inverse`), the fused numba kernels
(:mod:`search.dynamics.closed_form_kernels`) and the analytic-state evaluator
(:mod:`search.dynamics.quadrature`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from search.dynamics.arm import Arm


@dataclass(frozen=True)
class Evaluation:
    """Objectives of a batch of P trajectories.

    Attributes:
        work: per-joint mechanical work W_i in J, shape (P, J).
        peak_torque: per-joint peak |Gamma_i| in Nm, shape (P, J).
    """

    work: np.ndarray
    peak_torque: np.ndarray

    @property
    def total_work(self) -> np.ndarray:
        """Total mechanical work W = sum_i W_i in J, shape (P,)."""
        return self.work.sum(axis=1)

    @property
    def max_peak_torque(self) -> np.ndarray:
        """Largest peak torque over all joints, max_i max_t |Gamma_i|, in Nm, shape (P,)."""
        return self.peak_torque.max(axis=1)

    @property
    def feasible(self) -> np.ndarray:
        """True where every objective is finite, shape (P,)."""
        return np.isfinite(self.work).all(axis=1) & np.isfinite(self.peak_torque).all(axis=1)


def check_closed_form(arm: Arm, n_joints: int) -> None:
    """Refuse what the paper's closed-form 3-link dynamics cannot evaluate."""
    if arm.n_joints != 3 or n_joints != 3:
        raise ValueError(
            f"the paper's closed-form dynamics is for 3 joints; got a {arm.n_joints}-link robot "
            f"and trajectories with {n_joints} joints"
        )


def finite_differences(q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's forward differences (eq. 5-6), aligned on the samples that have all three.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2.
        dt: time step in s.

    Returns:
        (q, qd, qdd), each of shape (P, N - 1, J): angles (rad), velocities (rad/s) and
        accelerations (rad/s^2) at samples k = 0..N-2.
    """
    qd = np.diff(q, axis=1) / dt
    qdd = np.diff(qd, axis=1) / dt
    return q[:, :-2], qd[:, :-1], qdd


def trajectory_batch(q: np.ndarray, n_joints: int | None = None) -> np.ndarray:
    """Joint angles as float64 (P, N + 1, J), (N + 1, J) being P = 1; a ValueError for any
    other shape, fewer than the 3 samples the forward differences need, or (when given)
    another number of joints than ``n_joints``. The one shape check of every evaluator."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 2:
        q = q[None]
    if q.ndim != 3 or q.shape[1] < 3 or (n_joints is not None and q.shape[2] != n_joints):
        raise ValueError(f"q must have shape (P, N + 1, {n_joints or 'J'}) with N + 1 >= 3 "
                         f"samples, got {q.shape}")
    return q
