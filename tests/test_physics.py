"""Physics tests of the closed-form dynamics in :mod:`search.dynamics.inverse`.

The closed form of Dumitriu et al. (2018), eq. 1-4 (A qdd = Gamma + b), is checked against
formulations written here from first principles and sharing no code with it:

* a recursive Newton-Euler solver for a planar serial chain of J homogeneous bars;
* the inertia matrix assembled from the kinetic energy, sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i,
  with link Jacobians written here (and themselves checked by complex-step differentiation);
* the work-energy theorem (no gravity: the integral of sum_i Gamma_i thetadot_i equals the change
  of kinetic energy);
* motions whose torques are known exactly (a single bar about a fixed pivot, a rigid rotation).

The evaluator's bookkeeping (batches, read-only input, symmetry of the work) is checked last.
"""
from __future__ import annotations

import numpy as np
import pytest

from search.dynamics.inverse import (bias_vector, evaluate, finite_differences, inverse_dynamics, mass_matrix, torque_history)
from search.trajectories.techniques import accel_decel, cos_var
from search.dynamics.arm import Arm
from search.dynamics.task import Task

# ----------------------------------------------------------------------------------------------
# Independent reference formulations (general J links, vectorised over samples)
# ----------------------------------------------------------------------------------------------


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of planar vectors a, b of shape (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def newton_euler(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 masses, lengths) -> np.ndarray:
    """Joint torques of a planar serial chain of homogeneous bars by recursive Newton-Euler.

    Link i (0-based) is a uniform bar of mass m_i and length l_i, pivoting at joint i, with its
    centre of mass at mid-length and inertia m_i l_i^2 / 12 about it. Angles are relative
    (q_0 from the x axis, q_i from link i-1). No gravity.

    Args:
        q, qd, qdd: shape (..., J).

    Returns:
        Gamma, shape (..., J): torque exerted on link i by link i-1 (or the base) at joint i.
    """
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    n_links = q.shape[-1]
    masses = np.asarray(masses, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    batch = q.shape[:-1]

    # Outward pass: kinematics of each link.
    phi = np.zeros(batch)          # absolute angle of link i
    omega = np.zeros(batch)        # absolute angular velocity of link i
    alpha = np.zeros(batch)        # absolute angular acceleration of link i
    a_joint = np.zeros(batch + (2,))  # acceleration of joint i (the base joint is fixed)
    axes, a_com, alphas = [], [], []
    for i in range(n_links):
        phi = phi + q[..., i]
        omega = omega + qd[..., i]
        alpha = alpha + qdd[..., i]
        e = np.stack([np.cos(phi), np.sin(phi)], axis=-1)   # along the bar
        n = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)  # normal, e rotated by +90 deg

        def point_acc(r, a0=a_joint, e=e, n=n, w=omega, al=alpha):
            # acceleration of the point at distance r along the bar from joint i
            return a0 + (al * r)[..., None] * n - (w**2 * r)[..., None] * e

        a_com.append(point_acc(0.5 * lengths[i]))
        axes.append(e)
        alphas.append(alpha)
        a_joint = point_acc(lengths[i])

    # Inward pass: forces and moments.
    torque = np.zeros(batch + (n_links,))
    f_next = np.zeros(batch + (2,))   # force of link i on link i+1 (zero beyond the tip)
    tau_next = np.zeros(batch)        # moment of link i on link i+1
    for i in reversed(range(n_links)):
        m, l = masses[i], lengths[i]
        inertia = m * l**2 / 12.0
        # Newton: f_i - f_{i+1} = m a_ci, where f_i is the force of link i-1 on link i.
        f_i = f_next + m * a_com[i]
        # Euler about the COM c_i: tau_i - tau_{i+1} + (p_i - c_i) x f_i + (p_{i+1} - c_i) x
        # (-f_{i+1}) = I alpha_i, with p_i - c_i = -(l/2) e_i and p_{i+1} - c_i = (l/2) e_i.
        half = 0.5 * l * axes[i]
        tau_i = inertia * alphas[i] + tau_next + _cross2(half, f_i) + _cross2(half, f_next)
        torque[..., i] = tau_i
        f_next, tau_next = f_i, tau_i
    return torque


def com_jacobians(q: np.ndarray, lengths) -> tuple[np.ndarray, np.ndarray]:
    """Linear-velocity Jacobians of every link's COM and angular-velocity Jacobians.

    Returns:
        Jv of shape (..., J, 2, J) (link, xy, joint) and Jw of shape (J, J) (link, joint).
    """
    q = np.asarray(q, dtype=float)
    n_links = q.shape[-1]
    lengths = np.asarray(lengths, dtype=float)
    phi = np.cumsum(q, axis=-1)
    normal = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)  # d e_k / d phi_k, (..., J, 2)
    jv = np.zeros(q.shape[:-1] + (n_links, 2, n_links), dtype=q.dtype)
    for i in range(n_links):          # link whose COM moves
        for j in range(i + 1):        # joint j moves links j..J-1
            # c_i = sum_{k<i} l_k e_k + (l_i / 2) e_i; d phi_k / d q_j = 1 for k >= j.
            col = 0.5 * lengths[i] * normal[..., i, :]
            for k in range(j, i):
                col = col + lengths[k] * normal[..., k, :]
            jv[..., i, :, j] = col
    jw = np.tril(np.ones((n_links, n_links)))
    return jv, jw


def com_positions(q: np.ndarray, lengths) -> np.ndarray:
    """COM positions of every link, shape (..., J, 2); works for complex q (complex step)."""
    lengths = np.asarray(lengths, dtype=float)
    phi = np.cumsum(q, axis=-1)
    steps = np.stack([np.cos(phi), np.sin(phi)], axis=-1) * lengths[:, None]
    joints = np.cumsum(steps, axis=-2) - steps     # p_i = sum_{k<i} l_k e_k
    return joints + 0.5 * steps


def energy_mass_matrix(q: np.ndarray, masses, lengths) -> np.ndarray:
    """M(q) = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i, shape (..., J, J)."""
    masses = np.asarray(masses, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    jv, jw = com_jacobians(q, lengths)
    inertia = masses * lengths**2 / 12.0
    translational = np.einsum("i,...iaj,...iak->...jk", masses, jv, jv)
    rotational = np.einsum("i,ij,ik->jk", inertia, jw, jw)
    return translational + rotational


def kinetic_energy(q: np.ndarray, qd: np.ndarray, masses, lengths) -> np.ndarray:
    """0.5 qd^T M(q) qd with the energy-derived M, shape (...)."""
    m = energy_mass_matrix(q, masses, lengths)
    return 0.5 * np.einsum("...j,...jk,...k->...", qd, m, qd)


# ----------------------------------------------------------------------------------------------
# Fixtures and helpers
# ----------------------------------------------------------------------------------------------

PAPER = Arm.paper()


def _random_robots(n: int, seed: int) -> list[Arm]:
    rng = np.random.default_rng(seed)
    return [Arm(masses=tuple(rng.uniform(0.01, 2.0, 3)), lengths=tuple(rng.uniform(0.01, 1.0, 3)),
                  name=f"random{k}") for k in range(n)]


ROBOTS = [PAPER] + _random_robots(4, seed=20180101)
ROBOT_IDS = [r.name for r in ROBOTS]


def _random_states(n: int, seed: int, vel_scale: float = 2.0, acc_scale: float = 3.0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 3))
    qd = rng.normal(0.0, vel_scale, (n, 3))
    qdd = rng.normal(0.0, acc_scale, (n, 3))
    return q, qd, qdd


def _power_integral(q: np.ndarray, dt: float, robot: Arm) -> np.ndarray:
    """Signed integral of sum_i Gamma_i thetadot_i dt on the evaluator's samples, shape (P,)."""
    hist = torque_history(q, dt, robot)
    return (hist["torque"] * hist["qd"]).sum(axis=(1, 2)) * dt


# ----------------------------------------------------------------------------------------------
# 0. The reference formulations themselves
# ----------------------------------------------------------------------------------------------


def test_reference_newton_euler_single_bar_and_free_rotation():
    """Sanity of the reference RNE: one bar about a fixed pivot needs Gamma = (m l^2 / 3) qdd
    whatever its speed, and a J-link chain spun rigidly at constant speed from the base
    needs no base torque (its angular momentum about O is constant)."""
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(3, 50, 1))
    gamma = newton_euler(q, qd, qdd, [0.7], [0.4])
    np.testing.assert_allclose(gamma[..., 0], 0.7 * 0.4**2 / 3 * qdd[..., 0], rtol=1e-13)

    q = rng.uniform(-np.pi, np.pi, (50, 5))
    qd = np.zeros_like(q)
    qd[:, 0] = rng.normal(0.0, 3.0, 50)
    gamma = newton_euler(q, qd, np.zeros_like(q), rng.uniform(0.1, 1, 5), rng.uniform(0.1, 1, 5))
    scale = np.abs(gamma).max()
    assert scale > 1e-2
    np.testing.assert_allclose(gamma[:, 0], 0.0, atol=1e-13 * scale)


def test_reference_jacobians_match_complex_step():
    """Sanity of the reference COM Jacobians: they equal the complex-step derivative of the COM
    positions (exact to rounding), so the energy-derived mass matrix is built on true kinematics."""
    rng = np.random.default_rng(1)
    lengths = rng.uniform(0.01, 1.0, 4)
    q = rng.uniform(-np.pi, np.pi, (20, 4))
    jv, _ = com_jacobians(q, lengths)
    h = 1e-30
    for j in range(4):
        dq = np.zeros(4, dtype=complex)
        dq[j] = 1j * h
        numeric = com_positions(q + dq, lengths).imag / h
        np.testing.assert_allclose(jv[..., j], numeric, rtol=1e-13, atol=1e-15)


# ----------------------------------------------------------------------------------------------
# 1. Closed form vs recursive Newton-Euler
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS, ids=ROBOT_IDS)
def test_inverse_dynamics_matches_newton_euler(robot):
    """Gamma = A(q) qdd - b(q, qd) of the closed form equals the torques of an independent
    recursive Newton-Euler solution, for random states, to 1e-10 of each sample's max |Gamma|."""
    q, qd, qdd = _random_states(200, seed=ROBOT_IDS.index(robot.name))
    expected = newton_euler(q, qd, qdd, robot.masses, robot.lengths)
    got = inverse_dynamics(q, qd, qdd, robot)
    assert got.shape == (200, 3)
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(scale > 0)
    assert np.all(np.abs(got - expected) <= 1e-10 * scale), np.abs(got - expected).max()


@pytest.mark.parametrize("robot", ROBOTS, ids=ROBOT_IDS)
def test_mass_matrix_and_bias_vector_match_newton_euler_separately(robot):
    """Each part of eq. 4 on its own: column j of A is the RNE torque for qd = 0, qdd = e_j, and
    -b is the RNE torque for qdd = 0 (so a sign or a velocity-product term cannot compensate)."""
    q, qd, _ = _random_states(200, seed=7)
    zeros = np.zeros_like(q)
    a = mass_matrix(q, robot)
    for j in range(3):
        unit = np.zeros_like(q)
        unit[:, j] = 1.0
        col = newton_euler(q, zeros, unit, robot.masses, robot.lengths)
        np.testing.assert_allclose(a[..., :, j], col, rtol=1e-10,
                                   atol=1e-12 * np.abs(col).max())
    minus_b = newton_euler(q, qd, zeros, robot.masses, robot.lengths)
    np.testing.assert_allclose(-bias_vector(q, qd, robot), minus_b, rtol=1e-10,
                               atol=1e-12 * np.abs(minus_b).max())


def test_inverse_dynamics_broadcasts_over_leading_shape():
    """inverse_dynamics works sample by sample for any leading shape (here (4, 5, 10, 3)) and
    gives the same torques as on the flattened samples."""
    q, qd, qdd = _random_states(200, seed=3)
    flat = inverse_dynamics(q, qd, qdd, PAPER)
    shaped = inverse_dynamics(*(x.reshape(4, 5, 10, 3) for x in (q, qd, qdd)), PAPER)
    np.testing.assert_allclose(shaped.reshape(200, 3), flat, rtol=1e-15, atol=0)


# ----------------------------------------------------------------------------------------------
# 2. Mass matrix from the kinetic energy
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS, ids=ROBOT_IDS)
def test_mass_matrix_matches_kinetic_energy_form(robot):
    """A(q) equals sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i (homogeneous bars, I_i = m_i l_i^2/12)
    to rtol 1e-12, and is symmetric and positive definite."""
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, (200, 3))
    got = mass_matrix(q, robot)
    expected = energy_mass_matrix(q, robot.masses, robot.lengths)
    assert got.shape == (200, 3, 3)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max())
    np.testing.assert_array_equal(got, np.swapaxes(got, -1, -2))
    eig = np.linalg.eigvalsh(got)
    assert np.all(eig > 0)
    # Well clear of rounding: positive definiteness is not an accident of the last digits.
    assert np.all(eig[:, 0] > 1e-9 * eig[:, -1])


def test_mass_matrix_depends_only_on_relative_angles():
    """A(q) does not depend on theta1 (rotating the whole arm about O changes nothing) and is
    2*pi periodic in theta2 and theta3."""
    rng = np.random.default_rng(12)
    q = rng.uniform(-np.pi, np.pi, (100, 3))
    base = mass_matrix(q, PAPER)
    for shift in ([1.234, 0, 0], [0, 2 * np.pi, 0], [0, 0, -2 * np.pi]):
        np.testing.assert_allclose(mass_matrix(q + np.array(shift), PAPER), base,
                                   rtol=1e-12, atol=1e-16)


# ----------------------------------------------------------------------------------------------
# 3. Work-energy balance on sampled trajectories
# ----------------------------------------------------------------------------------------------


def _quintic(task: Task) -> np.ndarray:
    s = task.times / task.duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return (np.asarray(task.start) + shape[:, None] * task.displacement)[None]


# theta3 must not swing symmetrically about 0 (as in the paper's task, -20 to 20 deg): sin(theta3)
# is then odd about mid-manoeuvre and the theta3 velocity-product terms cancel in the power integral.
FAST_TASK = Task(start=(-1.0, 1.7, -0.35), end=(1.3, 0.6, 1.4), duration=1.0, steps=20000)
REST_TO_REST = [
    ("cos_var", cos_var), ("accel_decel", accel_decel), ("quintic", _quintic),
]


@pytest.mark.parametrize("robot", [PAPER, ROBOTS[1]], ids=["paper", "random0"])
@pytest.mark.parametrize("task", [Task.paper(20000), FAST_TASK], ids=["paper_task", "fast_task"])
@pytest.mark.parametrize("name,family", REST_TO_REST, ids=[n for n, _ in REST_TO_REST])
def test_rest_to_rest_signed_work_vanishes(robot, task, name, family):
    """No gravity, rest to rest: the signed integral of sum_i Gamma_i thetadot_i is the change of
    kinetic energy, zero. On the evaluator's forward-difference grid the residual is first order,
    about 1.9 / N of the absolute work evaluate(...).total_work; with N = 20000 it must be below
    2.5e-4 of it (a dropped, sign-flipped or mis-weighted velocity-product term leaves 1-20 %)."""
    q = family(task)
    signed = _power_integral(q, task.dt, robot)
    absolute = evaluate(q, task.dt, robot).total_work
    assert absolute[0] > 0
    assert abs(signed[0]) <= 2.5e-4 * absolute[0], (signed, absolute)


def test_signed_work_of_power_history_matches_evaluate():
    """evaluate's per-joint work is sum_k |Gamma_ik qd_ik| dt over the same samples as
    torque_history's power, and its peak torque is max_k |Gamma_ik|."""
    task = FAST_TASK
    q = np.concatenate([cos_var(task), accel_decel(task), _quintic(task)])
    hist = torque_history(q, task.dt, PAPER)
    ev = evaluate(q, task.dt, PAPER)
    np.testing.assert_allclose(ev.work, np.abs(hist["power"]).sum(axis=1) * task.dt, rtol=1e-12)
    np.testing.assert_allclose(ev.peak_torque, np.abs(hist["torque"]).max(axis=1), rtol=1e-15)
    np.testing.assert_allclose(hist["power"], hist["torque"] * hist["qd"], rtol=0, atol=0)


def test_finite_differences_are_forward_and_aligned():
    """eq. 5-6 on samples k = 0..N-2: qd_k = (q_{k+1} - q_k) / dt and qdd_k = (qd_{k+1} - qd_k) / dt,
    so for q = q0 + c t^2 they are exactly 2 c (t_k + dt / 2) and 2 c, next to q_k."""
    steps, duration = 50, 0.5
    dt = duration / steps
    t = np.linspace(0.0, duration, steps + 1)
    c = np.array([2.0, -3.0, 4.0])
    q = (0.1 + c * t[:, None] ** 2)[None]
    qk, qd, qdd = finite_differences(q, dt)
    assert qk.shape == qd.shape == qdd.shape == (1, steps - 1, 3)
    np.testing.assert_array_equal(qk, q[:, :-2])
    np.testing.assert_allclose(qd[0], 2 * c * (t[:-2, None] + dt / 2), rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(qdd[0], np.broadcast_to(2 * c, (steps - 1, 3)), rtol=1e-9)
    hist = torque_history(q, dt, PAPER)
    np.testing.assert_allclose(hist["t"], t[:-2], rtol=0, atol=1e-15)


START_MOVING_Q0 = np.array([0.3, -1.1, 2.0])
START_MOVING_C = np.array([2.0, -3.0, 4.0])  # rad/s^2: q(t) = q0 + c t^2


def _start_moving(steps: int, duration: float) -> tuple[np.ndarray, float]:
    t = np.linspace(0.0, duration, steps + 1)
    return (START_MOVING_Q0 + START_MOVING_C * t[:, None] ** 2)[None], duration / steps


@pytest.mark.parametrize("robot", [PAPER, ROBOTS[2]], ids=["paper", "random1"])
def test_work_energy_from_rest_to_motion_converges(robot):
    """From rest to motion (q = q0 + c t^2 over 0.5 s): the power integral on the evaluator's
    grid, sum_k Gamma_k . qd_k dt (k = 0..N-2, i.e. [0, t_{N-1}]), equals the exact
    KE(t_{N-1}) - KE(0), with an error that falls at least first order under grid refinement
    and is below 1e-2 of the KE change at N = 1600 (no Coriolis term: tens of % off)."""
    duration = 0.5
    errors = []
    for steps in (100, 200, 400, 800, 1600):
        q, dt = _start_moving(steps, duration)
        work = _power_integral(q, dt, robot)[0]
        t_end = (steps - 1) * dt
        q_end = START_MOVING_Q0 + START_MOVING_C * t_end**2
        qd_end = 2 * START_MOVING_C * t_end
        delta_ke = kinetic_energy(q_end, qd_end, robot.masses, robot.lengths)  # KE(0) = 0
        errors.append(abs(work - delta_ke) / delta_ke)
    errors = np.array(errors)
    assert errors[-1] < 1e-2, errors
    ratios = errors[1:] / errors[:-1]
    assert np.all(ratios < 0.6), ratios   # first order halves the error


# ----------------------------------------------------------------------------------------------
# 4. Motions with exact torques
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS, ids=ROBOT_IDS)
def test_outer_joint_alone_is_a_bar_about_a_pivot(robot):
    """Joints 1 and 2 held fixed, joint 3 at constant acceleration alpha from rest: link 3 is a
    bar about a fixed pivot, so Gamma3 = (m3 l3^2 / 3) alpha at every sample (the velocity terms
    of b3 involve only thetadot1 + thetadot2 = 0), to 1e-12; and at t = 0 (at rest) Gamma1, Gamma2
    are the reaction moments A13 alpha, A23 alpha given by Newton-Euler."""
    m3, l3 = robot.masses[2], robot.lengths[2]
    alpha = 2.5
    steps, duration = 200, 1.0
    t = np.linspace(0.0, duration, steps + 1)
    q = np.tile([0.4, -1.2, 0.3], (steps + 1, 1))
    q[:, 2] += 0.5 * alpha * t**2
    hist = torque_history(q[None], duration / steps, robot)
    expected = m3 * l3**2 / 3 * alpha
    np.testing.assert_allclose(hist["torque"][0, :, 2], expected, rtol=1e-9)

    # Exactly at rest, through inverse_dynamics.
    q0 = q[0]
    qdd = np.array([0.0, 0.0, alpha])
    gamma = inverse_dynamics(q0, np.zeros(3), qdd, robot)
    np.testing.assert_allclose(gamma[2], expected, rtol=1e-12)
    np.testing.assert_allclose(gamma, newton_euler(q0, np.zeros(3), qdd, robot.masses,
                                                   robot.lengths), rtol=1e-12)


def _rigid_rotation_torques(q: np.ndarray, w: np.ndarray, masses, lengths) -> np.ndarray:
    """Torques holding an arm rigid while it spins about O at constant rate w.

    Every COM moves on a circle, a_cj = -w^2 c_j. The moment about joint i of the effective forces
    of links j >= i, sum_j (c_j - p_i) x m_j a_cj = w^2 sum_j m_j p_i x (c_j - p_i), is the joint
    torque (no angular accelerations, so no I alpha terms).
    """
    lengths = np.asarray(lengths, dtype=float)
    phi = np.cumsum(q, axis=-1)
    steps = np.stack([np.cos(phi), np.sin(phi)], axis=-1) * lengths[:, None]
    joints = np.cumsum(steps, axis=-2) - steps
    coms = joints + 0.5 * steps
    out = np.zeros(q.shape)
    for i in range(q.shape[-1]):
        for j in range(i, q.shape[-1]):
            out[..., i] += masses[j] * _cross2(joints[..., i, :], coms[..., j, :] - joints[..., i, :])
    return out * (w**2)[..., None]


@pytest.mark.parametrize("robot", ROBOTS, ids=ROBOT_IDS)
def test_rigid_rotation_at_constant_speed(robot):
    """theta1 = w t with theta2, theta3 constant: Gamma1 is exactly 0 (the angular momentum about
    O is constant) and Gamma2, Gamma3 are the moments keeping the outer links rigid against the
    centrifugal loads, w^2 sum_{j>=i} m_j p_i x (c_j - p_i), also equal to Newton-Euler."""
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (200, 3))
    w = rng.normal(0.0, 3.0, 200)
    qd = np.zeros_like(q)
    qd[:, 0] = w
    gamma = inverse_dynamics(q, qd, np.zeros_like(q), robot)
    scale = np.abs(gamma).max()
    assert scale > 0
    assert np.all(np.abs(gamma[:, 0]) <= 1e-15 * scale)
    expected = _rigid_rotation_torques(q, w, robot.masses, robot.lengths)
    np.testing.assert_allclose(gamma, expected, rtol=1e-10, atol=1e-13 * scale)
    np.testing.assert_allclose(gamma, newton_euler(q, qd, np.zeros_like(q), robot.masses,
                                                   robot.lengths), rtol=1e-10, atol=1e-13 * scale)
    # The centrifugal moments are real: a bent arm needs a holding torque at joint 3.
    assert np.abs(gamma[:, 2]).max() > 1e-3 * scale


def test_rigid_rotation_sampled_trajectory():
    """The same rigid rotation sampled on a grid and differenced by the evaluator: Gamma1 stays
    at rounding level (1e-9 of the holding torques) and Gamma2, Gamma3 are constant in time."""
    robot = PAPER
    w, steps, duration = 1.7, 400, 2.0
    t = np.linspace(0.0, duration, steps + 1)
    q = np.column_stack([w * t, np.full_like(t, 0.9), np.full_like(t, -1.4)])
    hist = torque_history(q[None], duration / steps, robot)
    torque = hist["torque"][0]
    expected = _rigid_rotation_torques(np.array([0.0, 0.9, -1.4]), np.array(w),
                                       robot.masses, robot.lengths)
    scale = np.abs(expected).max()
    assert abs(expected[0]) < 1e-15 * scale
    np.testing.assert_allclose(torque, np.broadcast_to(expected, torque.shape),
                               rtol=0, atol=1e-9 * scale)


# ----------------------------------------------------------------------------------------------
# 5. Evaluator bookkeeping
# ----------------------------------------------------------------------------------------------


def _random_batch(n_traj: int, steps: int, seed: int) -> tuple[np.ndarray, float]:
    """Smooth random trajectories (a few Fourier modes per joint), shape (P, N + 1, 3)."""
    rng = np.random.default_rng(seed)
    duration = 2.0
    t = np.linspace(0.0, duration, steps + 1)
    q = rng.uniform(-np.pi, np.pi, (n_traj, 1, 3))
    for k in range(1, 4):
        amp = rng.normal(0.0, 0.5 / k, (n_traj, 1, 3))
        ph = rng.uniform(0, 2 * np.pi, (n_traj, 1, 3))
        q = q + amp * np.sin(2 * np.pi * k * t[None, :, None] / duration + ph)
    return q, duration / steps


def test_evaluate_batch_equals_each_trajectory_alone():
    """Each trajectory's work and peak torque do not depend on what else is in the batch, also
    when the batch is split into several evaluation chunks (300 trajectories of 1001 samples,
    3 chunks)."""
    q, dt = _random_batch(300, 1000, seed=21)
    ev = evaluate(q, dt, PAPER)
    assert ev.work.shape == (300, 3) and ev.peak_torque.shape == (300, 3)
    assert ev.total_work.shape == (300,)
    for p in range(300):
        alone = evaluate(q[p], dt, PAPER)        # a 2-D trajectory is a batch of one
        np.testing.assert_allclose(alone.work[0], ev.work[p], rtol=1e-13, atol=0)
        np.testing.assert_allclose(alone.peak_torque[0], ev.peak_torque[p], rtol=1e-13, atol=0)
    reversed_ev = evaluate(q[::-1], dt, PAPER)
    np.testing.assert_allclose(reversed_ev.work[::-1], ev.work, rtol=1e-13, atol=0)
    np.testing.assert_allclose(ev.total_work, ev.work.sum(axis=1), rtol=1e-15)


def test_evaluate_and_torque_history_do_not_modify_input():
    """evaluate and torque_history accept a read-only array, never write to it, and give the
    same result as on a writable copy."""
    q, dt = _random_batch(5, 200, seed=22)
    original = q.copy()
    q.setflags(write=False)
    ev = evaluate(q, dt, PAPER)
    hist = torque_history(q, dt, PAPER)
    fd = finite_differences(q, dt)
    np.testing.assert_array_equal(q, original)
    ev_copy = evaluate(original.copy(), dt, PAPER)
    np.testing.assert_array_equal(ev.work, ev_copy.work)
    np.testing.assert_array_equal(ev.peak_torque, ev_copy.peak_torque)
    np.testing.assert_array_equal(hist["torque"], torque_history(original, dt, PAPER)["torque"])
    assert fd[0].shape == (5, 199, 3)


def test_work_invariant_to_full_turns_and_base_rotation():
    """Adding 2*pi to theta1 everywhere (or any constant: no gravity, the arm is symmetric about
    O), or 2*pi to theta2 or theta3, leaves work and peak torques unchanged up to the rounding
    of the finite differences (rtol 1e-7)."""
    q, dt = _random_batch(20, 500, seed=23)
    base = evaluate(q, dt, PAPER)
    assert np.all(base.total_work > 0)
    for shift in ([2 * np.pi, 0, 0], [-0.77, 0, 0], [0, 2 * np.pi, 0], [0, 0, -2 * np.pi],
                  [2 * np.pi, -2 * np.pi, 2 * np.pi]):
        shifted = evaluate(q + np.array(shift), dt, PAPER)
        np.testing.assert_allclose(shifted.work, base.work, rtol=1e-7)
        np.testing.assert_allclose(shifted.peak_torque, base.peak_torque, rtol=1e-7)
