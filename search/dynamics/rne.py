"""Recursive Newton-Euler inverse dynamics of a planar serial arm, vectorised in numpy.

The reference for any :class:`search.dynamics.arm.Arm` (1 to 6 links, any mass distribution,
payload, gravity); :func:`search.dynamics.inverse.inverse_dynamics`, the paper's closed form, is
the special case of 3 homogeneous bars without gravity, and the two agree to rounding.

The recursion, in the frame of each link (x along the link from joint i to joint i + 1, y
normal to it, counter-clockwise), with absolute angular speed w_i = qd_1 + ... + qd_i and
acceleration al_i = qdd_1 + ... + qdd_i:

* forward, base to tip: a_i, the acceleration of joint i (m/s^2), starts from the base's
  a_1 = R(theta_1)^T (0, g) (gravity as an upward acceleration of the base, so that no link
  needs a weight term) and goes on by a_{i+1} = R(theta_{i+1})^T (a_i + (-w_i^2 l_i, al_i l_i));
  the centre of mass of link i accelerates at ac_i = a_i + (-w_i^2 c_i, al_i c_i);
* backward, tip to base: f_i, the force (N) that link i - 1 exerts on link i, and n_i, the
  moment (Nm) about joint i, start at the tip from the payload, f_{J+1} = m_p a_tip and
  n_{J+1} = I_p al_J, and go on by f_i = m_i ac_i + R(theta_{i+1}) f_{i+1} and
  n_i = n_{i+1} + I_i al_i + c_i (m_i ac_i)_y + l_i (R(theta_{i+1}) f_{i+1})_y.

The joint torque is Gamma_i = n_i. R(theta) is the rotation by theta; only the relative angles
enter, except theta_1 with gravity.

A :class:`search.dynamics.spatial.SpatialArm` handed to :func:`inverse_dynamics`,
:func:`mass_matrix`, :func:`kinetic_energy` or :func:`potential_energy` goes to
:mod:`search.dynamics.spatial` (so :func:`measures_rne` and :func:`evaluate_rne` take one too).

Shapes: any leading shape (..., J), batch first; evaluations take (P, N + 1, J). SI units.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from search.dynamics import spatial
from search.dynamics.arm import Arm
from search.dynamics.evaluation import Evaluation, finite_differences, trajectory_batch
from search.dynamics.measures import Measures, energy_measures

#: Samples evaluated per numpy chunk: bounds the memory of the temporaries (about 20 arrays of
#: this many samples x J doubles) whatever the batch size.
CHUNK_SAMPLES = 1 << 16


def _states(arm: Arm, *arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays as floats broadcast to one shape whose last axis has J entries."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
    if arrays[0].ndim < 1 or arrays[0].shape[-1] != arm.n_joints:
        raise ValueError(f"joint arrays need a last axis of {arm.n_joints} joints (the arm's), "
                         f"got shape {arrays[0].shape}")
    return arrays


def inverse_dynamics(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: Arm) -> np.ndarray:
    """Joint torques by recursive Newton-Euler (see the module docstring), any leading shape.

    Args:
        q: relative joint angles in rad, shape (..., J).
        qd: joint speeds in rad/s, shape (..., J) (broadcast with q).
        qdd: joint accelerations in rad/s^2, shape (..., J).
        arm: the arm.

    Returns:
        Gamma in Nm, shape (..., J): the torque each joint's drive applies to its outer link.
    """
    if isinstance(arm, spatial.SpatialArm):
        return spatial.inverse_dynamics(q, qd, qdd, arm)
    q, qd, qdd = _states(arm, q, qd, qdd)
    lengths, masses, coms, inertias = arm.link_parameters()
    n_joints = arm.n_joints
    cos, sin = np.cos(q), np.sin(q)
    speed = np.cumsum(qd, axis=-1)          # w_i, rad/s
    accel = np.cumsum(qdd, axis=-1)         # al_i, rad/s^2
    speed_sq = speed * speed
    # forward: a_i in link i's frame, then the centre-of-mass accelerations
    ax = arm.gravity * sin[..., 0]
    ay = arm.gravity * cos[..., 0]
    com_x, com_y = [], []
    for i in range(n_joints):
        if i > 0:
            ux = ax - speed_sq[..., i - 1] * lengths[i - 1]
            uy = ay + accel[..., i - 1] * lengths[i - 1]
            ax = cos[..., i] * ux + sin[..., i] * uy
            ay = cos[..., i] * uy - sin[..., i] * ux
        com_x.append(ax - speed_sq[..., i] * coms[i])
        com_y.append(ay + accel[..., i] * coms[i])
    last = n_joints - 1
    # backward, from the payload at the tip of link J (in link J's frame)
    fx = arm.payload_mass * (ax - speed_sq[..., last] * lengths[last])
    fy = arm.payload_mass * (ay + accel[..., last] * lengths[last])
    moment = arm.payload_inertia * accel[..., last]
    torque = np.empty(q.shape)
    for i in range(last, -1, -1):
        if i < last:  # f_{i+1} from link i + 1's frame into link i's
            fx, fy = (cos[..., i + 1] * fx - sin[..., i + 1] * fy,
                      sin[..., i + 1] * fx + cos[..., i + 1] * fy)
        moment = (moment + inertias[i] * accel[..., i] + coms[i] * masses[i] * com_y[i]
                  + lengths[i] * fy)
        fx = fx + masses[i] * com_x[i]
        fy = fy + masses[i] * com_y[i]
        torque[..., i] = moment
    return torque


def mass_matrix(q: np.ndarray, arm: Arm) -> np.ndarray:
    """The joint-space inertia matrix A(q) (Gamma = A(q) qdd + velocity and gravity terms).

    Column j is the RNE torque of a unit acceleration of joint j at rest without gravity.

    Args:
        q: joint angles in rad, shape (..., J).
        arm: the arm.

    Returns:
        A in kg m^2, shape (..., J, J), symmetric.
    """
    if isinstance(arm, spatial.SpatialArm):
        return spatial.mass_matrix(q, arm)
    (q,) = _states(arm, q)
    still = dataclasses.replace(arm, gravity=0.0)
    unit = np.eye(arm.n_joints)
    zero = np.zeros(arm.n_joints)
    columns = [inverse_dynamics(q, zero, unit[j], still) for j in range(arm.n_joints)]
    return np.stack(columns, axis=-1)


def _centres_and_speeds(q: np.ndarray, qd: np.ndarray, arm: Arm) -> list[tuple]:
    """Per body (links 1..J, then the payload at the tip): (y, vx, vy, w).

    y is the height of its centre of mass above the base joint (m), (vx, vy) the velocity of
    that centre (m/s), w its angular speed (rad/s); from the absolute link angles directly.
    """
    lengths, _, coms, _ = arm.link_parameters()
    phi = np.cumsum(q, axis=-1)
    speed = np.cumsum(qd, axis=-1)
    c, s = np.cos(phi), np.sin(phi)
    joint = (np.zeros(q.shape[:-1]),) * 3  # y, vx, vy of joint i; the base is fixed

    def along(i: int, offset: float) -> tuple:
        y, vx, vy = joint
        return (y + offset * s[..., i], vx - offset * speed[..., i] * s[..., i],
                vy + offset * speed[..., i] * c[..., i], speed[..., i])

    bodies = []
    for i in range(arm.n_joints):
        bodies.append(along(i, coms[i]))
        joint = along(i, lengths[i])[:3]
    bodies.append(joint + (speed[..., -1],))
    return bodies


def kinetic_energy(q: np.ndarray, qd: np.ndarray, arm: Arm) -> np.ndarray:
    """Kinetic energy in J: K = sum_i (m_i |v_ci|^2 + I_i w_i^2) / 2, plus the payload's
    (m_p |v_tip|^2 + I_p w_J^2) / 2.

    Computed from the Cartesian velocities of the centres of mass (not from RNE), so it is an
    independent check of :func:`mass_matrix`: K = qd^T A(q) qd / 2.

    Args:
        q: joint angles in rad, shape (..., J).
        qd: joint speeds in rad/s, shape (..., J).
        arm: the arm.

    Returns:
        K in J, shape (...).
    """
    if isinstance(arm, spatial.SpatialArm):
        return spatial.kinetic_energy(q, qd, arm)
    q, qd = _states(arm, q, qd)
    _, masses, _, inertias = arm.link_parameters()
    mass = list(masses) + [arm.payload_mass]
    inertia = list(inertias) + [arm.payload_inertia]
    energy = np.zeros(q.shape[:-1])
    for m, inertia_i, (_, vx, vy, w) in zip(mass, inertia, _centres_and_speeds(q, qd, arm)):
        energy = energy + 0.5 * (m * (vx * vx + vy * vy) + inertia_i * w * w)
    return energy


def potential_energy(q: np.ndarray, arm: Arm) -> np.ndarray:
    """V = g (sum_i m_i y_ci + m_p y_tip), heights in m above the base joint; 0 without gravity.

    Args:
        q: joint angles in rad, shape (..., J).
        arm: the arm.

    Returns:
        V in J, shape (...).
    """
    if isinstance(arm, spatial.SpatialArm):
        return spatial.potential_energy(q, arm)
    (q,) = _states(arm, q)
    _, masses, _, _ = arm.link_parameters()
    mass = list(masses) + [arm.payload_mass]
    bodies = _centres_and_speeds(q, np.zeros_like(q), arm)
    return arm.gravity * sum(m * y for m, (y, _, _, _) in zip(mass, bodies))


def measures_rne(q: np.ndarray, dt: float, arm: Arm) -> Measures:
    """Every energy measure (:mod:`search.dynamics.measures`) of trajectories, numpy, chunked.

    The paper's sample convention: torques at k = 0..N-2 from (q_k, qd_k, qdd_k) by forward
    differences; every measure sums or maximises over those samples.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2, uniform step; (N + 1, J) is P = 1.
            Never written to.
        dt: time step in s.
        arm: the arm.

    Returns:
        :class:`search.dynamics.measures.Measures`, each array (P, J).
    """
    q = trajectory_batch(q, arm.n_joints)
    n_traj, n_samples, n_joints = q.shape
    parts = []
    step = max(1, CHUNK_SAMPLES // n_samples)
    with np.errstate(invalid="ignore", over="ignore"):
        for start in range(0, n_traj, step):
            qk, qd, qdd = finite_differences(q[start:start + step], dt)
            parts.append(energy_measures(inverse_dynamics(qk, qd, qdd, arm), qd, dt))
    if not parts:
        empty = np.empty((0, n_joints))
        return Measures(empty, empty.copy(), empty.copy(), empty.copy())
    return Measures(**{field.name: np.concatenate([getattr(p, field.name) for p in parts])
                       for field in dataclasses.fields(Measures)})


def evaluate_rne(q: np.ndarray, dt: float, arm: Arm) -> Evaluation:
    """Work and peak torques as :func:`search.dynamics.inverse.evaluate_numpy`, any arm, by RNE.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2, uniform time step. Never written to.
        dt: time step in s.
        arm: the arm.

    Returns:
        An :class:`Evaluation`: ``work`` (J) and ``peak_torque`` (Nm), each (P, J).
    """
    return measures_rne(q, dt, arm).evaluation()
