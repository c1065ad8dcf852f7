"""Inverse dynamics and the work and peak-torque objectives, for whole batches of trajectories.

This is the readable numpy reference path. It follows the paper (Dumitriu et al. 2018) exactly:

* eq. 4, Gamma = A(theta) thetaddot - b(theta, thetadot), with A and b in the closed form of
  eq. 2-3 for the planar 3-link arm moving in the horizontal plane (no gravity);
* eq. 5-6, forward finite differences on a uniform grid t_k = k dt, k = 0..N.

Which samples are used: a trajectory of N + 1 samples q_0..q_N gives N velocities
qd_k = (q_{k+1} - q_k) / dt (k = 0..N-1) and N - 1 accelerations qdd_k = (qd_{k+1} - qd_k) / dt
(k = 0..N-2). Torques exist at k = 0..N-2, from (q_k, qd_k, qdd_k). The work of joint i is
W_i = sum_{k=0}^{N-2} |Gamma_ik qd_ik| dt, and its peak torque is max_{k<=N-2} |Gamma_ik|.

Shapes are batch first: (P, N + 1, J) for P trajectories of N + 1 samples and J joints.
Units are SI: rad, rad/s, rad/s^2, Nm, J.

The closed form holds for the paper's model only (``arm.is_paper_model``: 3 homogeneous bars,
no payload, no gravity); its functions refuse other arms. The dispatching entry points,
:func:`evaluate`, :func:`torques`, :func:`torque_history` and :func:`measures`, take any arm
(:class:`search.dynamics.arm.Arm`, 1 to 6 links): the closed form for the paper's model and
recursive Newton-Euler (:mod:`search.dynamics.rne`, :mod:`search.dynamics.rne_kernels`)
otherwise. A spatial arm (:class:`search.dynamics.spatial.SpatialArm`, a URDF robot) never takes
the closed form (its ``is_paper_model`` is False): rne and rne_kernels send it to
:mod:`search.dynamics.spatial` and :mod:`search.dynamics.spatial_kernels`.
"""
from __future__ import annotations

import numpy as np

from search.dynamics import rne, rne_kernels
from search.dynamics.arm import Arm
from search.dynamics.evaluation import (Evaluation, check_closed_form, finite_differences,
                                        trajectory_batch)
from search.dynamics.closed_form_kernels import evaluate_fused, numba_available
from search.dynamics.measures import Measures

#: Samples evaluated per numpy chunk; bounds the memory of the temporaries (about 25 arrays of
#: this many samples x J doubles) whatever the batch size.
CHUNK_SAMPLES = 1 << 17


def closed_form_applies(arm: Arm) -> bool:
    """Whether the paper's closed form (eq. 2-4) describes ``arm``: its model of 3 homogeneous
    bars in the horizontal plane without payload (limits do not matter)."""
    return arm.is_paper_model


def _check_closed_form(arm: Arm, n_joints: int) -> None:
    """Refuse what the closed form cannot evaluate: not 3 joints, or not the paper's model."""
    check_closed_form(arm, n_joints)
    if not closed_form_applies(arm):
        raise ValueError(f"the paper's closed-form dynamics is for 3 homogeneous bars in the "
                         f"horizontal plane without payload; {arm.name!r} is not one: use "
                         f"search.dynamics.inverse.torques or evaluate (recursive Newton-Euler)")


def mass_matrix(q: np.ndarray, arm: Arm) -> np.ndarray:
    """The symmetric inertia matrix A(theta) of eq. 2.

    Args:
        q: joint angles in rad, shape (..., 3).
        arm: a 3-link arm.

    Returns:
        A in kg m^2, shape (..., 3, 3).
    """
    _check_closed_form(arm, q.shape[-1])
    m1, m2, m3 = arm.masses
    l1, l2, l3 = arm.lengths
    c2, c3, c23 = np.cos(q[..., 1]), np.cos(q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    k12 = (m2 / 2 + m3) * l1 * l2
    a11 = ((m1 / 3 + m2 + m3) * l1**2 + (m2 / 3 + m3) * l2**2 + 2 * k12 * c2
           + m3 * l3 * (l1 * c23 + l2 * c3 + l3 / 3))
    a12 = (m2 / 3 + m3) * l2**2 + k12 * c2 + m3 * l3 * (0.5 * l1 * c23 + l2 * c3 + l3 / 3)
    a13 = m3 * l3 * (0.5 * l1 * c23 + 0.5 * l2 * c3 + l3 / 3)
    a22 = (m2 / 3 + m3) * l2**2 + m3 * l3 * (l2 * c3 + l3 / 3)
    a23 = m3 * l3 * (0.5 * l2 * c3 + l3 / 3)
    a33 = np.full_like(a11, m3 * l3**2 / 3)
    rows = [[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def bias_vector(q: np.ndarray, qd: np.ndarray, arm: Arm) -> np.ndarray:
    """The velocity-product vector b(theta, thetadot) of eq. 3 (A qdd = Gamma + b).

    Args:
        q: joint angles in rad, shape (..., 3).
        qd: joint velocities in rad/s, shape (..., 3).
        arm: a 3-link arm.

    Returns:
        b in Nm, shape (..., 3).
    """
    _check_closed_form(arm, q.shape[-1])
    _, m2, m3 = arm.masses
    l1, l2, l3 = arm.lengths
    s2, s3, s23 = np.sin(q[..., 1]), np.sin(q[..., 2]), np.sin(q[..., 1] + q[..., 2])
    d1, d2, d3 = qd[..., 0], qd[..., 1], qd[..., 2]
    k12 = (m2 / 2 + m3) * l1 * l2
    h3 = m3 * l3 / 2
    b1 = (k12 * s2 * d2 * (2 * d1 + d2)
          + h3 * (l1 * s23 * (d2 + d3) * (2 * d1 + d2 + d3) + l2 * s3 * d3 * (2 * d1 + 2 * d2 + d3)))
    b2 = -k12 * s2 * d1**2 + h3 * (-l1 * s23 * d1**2 + l2 * s3 * d3 * (2 * d1 + 2 * d2 + d3))
    b3 = -h3 * (l1 * s23 * d1**2 + l2 * s3 * (d1 + d2) ** 2)
    return np.stack([b1, b2, b3], axis=-1)


def inverse_dynamics(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: Arm) -> np.ndarray:
    """Joint torques Gamma = A(q) qdd - b(q, qd) (eq. 4), for any leading shape.

    Args:
        q, qd, qdd: angles (rad), velocities (rad/s), accelerations (rad/s^2), shape (..., 3).
        arm: a 3-link arm.

    Returns:
        Gamma in Nm, shape (..., 3).
    """
    return np.einsum("...ij,...j->...i", mass_matrix(q, arm), qdd) - bias_vector(q, qd, arm)


def torques(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: Arm) -> np.ndarray:
    """Joint torques of any arm: :func:`inverse_dynamics` (the closed form) for the paper's
    model, recursive Newton-Euler (:func:`search.dynamics.rne.inverse_dynamics`) for every other
    one.

    Args:
        q, qd, qdd: angles (rad), velocities (rad/s), accelerations (rad/s^2), shape (..., J).
        arm: the arm (1 to 6 links).

    Returns:
        Gamma in Nm, shape (..., J).
    """
    if closed_form_applies(arm):
        return inverse_dynamics(q, qd, qdd, arm)
    return rne.inverse_dynamics(q, qd, qdd, arm)


def torque_history(q: np.ndarray, dt: float, arm: Arm) -> dict[str, np.ndarray]:
    """Time histories of a few trajectories at the samples the objectives sum, k = 0..N-2 (the
    paper's forward differences); :func:`sampled_history` completes them to T for the history
    CSVs and figures. Any arm (see :func:`torques`).

    Args:
        q: joint angles in rad, shape (P, N + 1, J).
        dt: time step in s.
        arm: the arm.

    Returns:
        A dict of arrays at samples k = 0..N-2: ``t`` (s, shape (N - 1,)), and ``q`` (rad),
        ``qd`` (rad/s), ``qdd`` (rad/s^2), ``torque`` (Nm), ``power`` (W), each (P, N - 1, J).
    """
    q = np.asarray(q, dtype=float)
    qk, qd, qdd = finite_differences(q, dt)
    torque = torques(qk, qd, qdd, arm)
    t = np.arange(qk.shape[1]) * dt
    return {"t": t, "q": qk, "qd": qd, "qdd": qdd, "torque": torque, "power": torque * qd}


def sampled_history(q: np.ndarray, dt: float, arm: Arm) -> dict[str, np.ndarray]:
    """Time histories of sampled trajectories over the whole motion, t_k = k dt, k = 0..N:
    what the history CSVs, the figures and the explorer show of a via-point family's solution,
    a paper technique and a trajectory CSV.

    Samples k = 0..N-2 are the paper's forward differences, the samples the objectives sum
    (:func:`torque_history`, bit for bit). The differences leave the velocity at k = N and the
    accelerations at k = N-1, N undefined; they are completed with the arm at rest after T,
    holding the last posture (q_{N+1} = q_{N+2} = q_N), which is how the via-point families and
    the techniques end by construction: qd_{N-1} = (q_N - q_{N-1}) / dt, qd_N = 0,
    qdd_{N-1} = -qd_{N-1} / dt and qdd_N = 0, so Gamma_N is the torque holding the arm at rest
    (zero without gravity). The two completed samples are outside the objectives' sums:
    W_i = sum_{k=0}^{N-2} |power_ik| dt and the peak is max_{k<=N-2} |Gamma_ik|, as in
    :func:`evaluate_numpy`.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2.
        dt: time step in s.
        arm: the arm.

    Returns:
        ``t`` (s, shape (N + 1,)), and ``q`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2),
        ``torque`` (Nm), ``power`` (W), each (P, N + 1, J).
    """
    q = np.asarray(q, dtype=float)
    held = np.concatenate([q, q[:, -1:], q[:, -1:]], axis=1)
    history = torque_history(held, dt, arm)
    history["t"] = np.arange(q.shape[1]) * dt
    return history


def evaluate_numpy(q: np.ndarray, dt: float, arm: Arm) -> Evaluation:
    """Work and peak torques of a batch of trajectories, in numpy, chunked over trajectories.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2, uniform time step. Never written to.
        dt: time step in s.
        arm: the arm.

    Returns:
        An :class:`Evaluation` with arrays of shape (P, J).
    """
    q = trajectory_batch(q)
    _check_closed_form(arm, q.shape[2])
    n_traj, n_samples, n_joints = q.shape
    work = np.empty((n_traj, n_joints))
    peak = np.empty((n_traj, n_joints))
    step = max(1, CHUNK_SAMPLES // n_samples)
    with np.errstate(invalid="ignore", over="ignore"):
        for start in range(0, n_traj, step):
            block = slice(start, start + step)
            qk, qd, qdd = finite_differences(q[block], dt)
            torque = inverse_dynamics(qk, qd, qdd, arm)
            work[block] = np.abs(torque * qd).sum(axis=1) * dt
            peak[block] = np.abs(torque).max(axis=1)
    return Evaluation(work=work, peak_torque=peak)


def evaluate(q: np.ndarray, dt: float, arm: Arm, threads: int | None = None) -> Evaluation:
    """Work and peak torques of a batch of trajectories: the project's default evaluator.

    The paper's model (:func:`closed_form_applies`) goes to the fused closed-form kernel
    (:func:`search.dynamics.closed_form_kernels.evaluate_fused`, which agrees with
    :func:`evaluate_numpy` to rounding), every other arm to the fused recursive Newton-Euler
    kernel (:func:`search.dynamics.rne_kernels.evaluate_rne_fused`); without numba, to their
    numpy references.

    Args:
        q: joint angles in rad, shape (P, N + 1, J) (a single (N + 1, J) trajectory is accepted
            and treated as P = 1). Never written to.
        dt: time step in s.
        arm: the arm (1 to 6 links).
        threads: numba threads for the fused path (None: numba's default); ignored by numpy.

    Returns:
        An :class:`Evaluation`: ``work`` (P, J) in J, ``total_work`` (P,) in J, ``peak_torque``
        (P, J) in Nm.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 2:
        q = q[None]
    if not closed_form_applies(arm):
        if numba_available():
            return rne_kernels.evaluate_rne_fused(q, dt, arm, threads=threads)
        return rne.evaluate_rne(q, dt, arm)
    if numba_available():
        return evaluate_fused(q, dt, arm, threads=threads)
    return evaluate_numpy(q, dt, arm)


def measures(q: np.ndarray, dt: float, arm: Arm, threads: int | None = None) -> Measures:
    """Every energy measure (:mod:`search.dynamics.measures`) of a batch of trajectories, any arm.

    By recursive Newton-Euler (fused with numba, numpy without), also for the paper's model:
    there it equals the closed form to ~1e-15 relative, and the closed-form kernels compute work
    and peaks only.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), or (N + 1, J) for P = 1. Never written to.
        dt: time step in s.
        arm: the arm.
        threads: numba threads (None: numba's default).

    Returns:
        :class:`search.dynamics.measures.Measures`, each array (P, J).
    """
    if numba_available():
        return rne_kernels.measures_fused(q, dt, arm, threads=threads)
    return rne.measures_rne(q, dt, arm)
