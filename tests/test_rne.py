"""Recursive Newton-Euler for general planar arms: textbook cases, invariants, the kernel."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from search.runs import bench_rne
from search.dynamics import (inverse as dynamics, closed_form_kernels as fused, measures, rne, rne_kernels as rne_fused)
from search.trajectories import techniques
from search.trajectories.via_points import MultiSegment
from search.dynamics.arm import MAX_JOINTS, Arm
from search.dynamics.paper import BEST_BILINEAR_MIDPOINT_DEG, BLEND_DURATION
from search.dynamics.task import Task
from search.problem.problem import Problem

needs_numba = pytest.mark.skipif(not fused.numba_available(), reason="numba is not installed")

RTOL = 1e-12
G = 9.81
PAPER_ARM = Arm.paper()


def random_states(n: int, n_joints: int, seed: int) -> tuple[np.ndarray, ...]:
    """n random (q, qd, qdd): angles in [-pi, pi], speeds and accelerations of order 1."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, (n, n_joints)), rng.normal(0, 2, (n, n_joints)),
            rng.normal(0, 3, (n, n_joints)))


def random_arm(n_joints: int, seed: int, gravity: float = G) -> Arm:
    """An arm with everything away from the defaults: offsets, inertias, payload, gravity."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.05, 0.5, n_joints)
    masses = rng.uniform(0.1, 2.0, n_joints)
    return Arm(lengths=lengths, masses=masses,
               com_offsets=lengths * rng.uniform(-0.2, 1.1, n_joints),
               inertias=masses * lengths**2 * rng.uniform(0.0, 0.2, n_joints),
               payload_mass=rng.uniform(0.05, 1.0), payload_inertia=rng.uniform(0, 1e-3),
               gravity=gravity)


def assert_torques_close(got: np.ndarray, expected: np.ndarray, rtol: float = RTOL) -> None:
    """Each sample's torques equal to rtol relative to that sample's largest torque."""
    scale = np.abs(expected).max(axis=-1, keepdims=True)
    assert np.all(np.abs(got - expected) <= rtol * scale), np.max(np.abs(got - expected) / scale)


# -- the arm description

def test_arm_defaults_are_homogeneous_bars_and_from_robot_matches():
    arm = Arm(lengths=(0.2, 0.1), masses=(3.0, 1.5))
    assert arm.com_offsets == (0.1, 0.05)
    assert arm.inertias == pytest.approx((3.0 * 0.04 / 12, 1.5 * 0.01 / 12), rel=1e-15)
    assert arm == Arm(lengths=[0.2, 0.1], masses=[3, 1.5], com_offsets=(0.1, 0.05),
                      inertias=arm.inertias)
    assert PAPER_ARM.is_paper_model and PAPER_ARM.n_joints == 3 and PAPER_ARM.name == "paper"
    assert not dataclasses.replace(PAPER_ARM, gravity=G).is_paper_model
    assert not dataclasses.replace(PAPER_ARM, payload_mass=0.01).is_paper_model
    assert not arm.is_paper_model


@pytest.mark.parametrize("kwargs, message", [
    ({"lengths": (), "masses": ()}, "1 to 6 links"),
    ({"lengths": (1.0,) * 7, "masses": (1.0,) * 7}, "1 to 6 links"),
    ({"lengths": (1.0, 1.0), "masses": (1.0,)}, "masses has 1 values for 2 links"),
    ({"lengths": (1.0, -1.0), "masses": (1.0, 1.0)}, "lengths must be positive"),
    ({"lengths": (1.0,), "masses": (0.0,)}, "masses must be positive"),
    ({"lengths": (1.0,), "masses": (float("nan"),)}, "masses must be finite"),
    ({"lengths": (1.0,), "masses": (1.0,), "inertias": (-1.0,)}, "inertias must be >= 0"),
    ({"lengths": (1.0,), "masses": (1.0,), "com_offsets": (1.0, 2.0)}, "com_offsets has 2"),
    ({"lengths": (1.0,), "masses": (1.0,), "gravity": -9.81}, "gravity must be finite and >= 0"),
    ({"lengths": (1.0,), "masses": (1.0,), "payload_mass": "heavy"}, "payload_mass must be a"),
    ({"lengths": (1.0,), "masses": (1.0,), "joint_limits": ((1.0, -1.0),)}, "low < high"),
    ({"lengths": (1.0,), "masses": (1.0,), "joint_limits": (1.0, 2.0)}, "pairs"),
    ({"lengths": (1.0,), "masses": (1.0,), "torque_limits": (0.0,)}, "torque_limits must be > 0"),
])
def test_arm_refuses_bad_values_with_a_clear_message(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Arm(**kwargs)


def test_joint_positions_and_limits():
    arm = Arm(lengths=(2.0, 1.0), masses=(1.0, 1.0), joint_limits=((-1.0, 1.0), (0.0, 2.0)),
              torque_limits=(5.0, 1.0))
    points = arm.joint_positions(np.array([np.pi / 2, -np.pi / 2]))  # up, then along +x
    np.testing.assert_allclose(points, [[0, 0], [0, 2], [1, 2]], atol=1e-15)
    q = np.array([[[0.0, 0.5], [0.9, 1.9]], [[0.0, 0.5], [1.1, -0.25]]])  # (P=2, S=2, J=2)
    problem = Problem(robot=arm, task=Task(start=(0, 0), end=(1, 1), duration=1.0, steps=10),
                      family=None)
    np.testing.assert_allclose(problem._joint_excess(q), [0.0, 0.1 + 0.25])   # rad


# -- the numpy RNE against closed forms

def test_rne_equals_the_papers_closed_form():
    """On the paper's arm, RNE torques and A(q) are eq. 2-4's to 1e-12 relative."""
    q, qd, qdd = random_states(2000, 3, seed=1)
    robot = Arm.paper()
    assert_torques_close(rne.inverse_dynamics(q, qd, qdd, PAPER_ARM),
                         dynamics.inverse_dynamics(q, qd, qdd, robot))
    np.testing.assert_allclose(rne.mass_matrix(q, PAPER_ARM), dynamics.mass_matrix(q, robot),
                               rtol=0, atol=RTOL * dynamics.mass_matrix(q, robot).max())


@pytest.mark.parametrize("gravity", [0.0, G])
def test_one_link_textbook(gravity):
    """Gamma = (I_c + m c^2) qdd + m g c cos(theta): a pendulum about its joint."""
    m, length, c, inertia = 1.3, 0.4, 0.3, 0.02
    arm = Arm(lengths=(length,), masses=(m,), com_offsets=(c,), inertias=(inertia,),
              gravity=gravity)
    q, qd, qdd = random_states(500, 1, seed=2)
    expected = (inertia + m * c**2) * qdd + m * gravity * c * np.cos(q)
    assert_torques_close(rne.inverse_dynamics(q, qd, qdd, arm), expected)


def spong_two_link(q, qd, qdd, m, lengths, c, inertia, g):
    """Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, the planar elbow arm."""
    q1, q2 = q[..., 0], q[..., 1]
    d1, d2 = qd[..., 0], qd[..., 1]
    (m1, m2), (l1, _), (c1, c2), (i1, i2) = m, lengths, c, inertia
    d11 = m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * np.cos(q2)) + i1 + i2
    d12 = m2 * (c2**2 + l1 * c2 * np.cos(q2)) + i2
    d22 = m2 * c2**2 + i2
    h = -m2 * l1 * c2 * np.sin(q2)
    phi1 = (m1 * c1 + m2 * l1) * g * np.cos(q1) + m2 * c2 * g * np.cos(q1 + q2)
    phi2 = m2 * c2 * g * np.cos(q1 + q2)
    tau1 = d11 * qdd[..., 0] + d12 * qdd[..., 1] + h * d2**2 + 2 * h * d1 * d2 + phi1
    tau2 = d12 * qdd[..., 0] + d22 * qdd[..., 1] - h * d1**2 + phi2
    return np.stack([tau1, tau2], axis=-1)


@pytest.mark.parametrize("gravity", [0.0, G])
def test_two_link_textbook(gravity):
    m, lengths, c, inertia = (2.0, 0.7), (0.5, 0.3), (0.2, 0.25), (0.05, 0.004)
    arm = Arm(lengths=lengths, masses=m, com_offsets=c, inertias=inertia, gravity=gravity)
    q, qd, qdd = random_states(1000, 2, seed=3)
    assert_torques_close(rne.inverse_dynamics(q, qd, qdd, arm),
                         spong_two_link(q, qd, qdd, m, lengths, c, inertia, gravity))


def test_payload_is_a_point_mass_at_the_tip():
    """A payload (m_p, I_p) at the tip = the last link with mass, centre and inertia moved."""
    arm = random_arm(3, seed=4)
    m, c, length = arm.masses[-1], arm.com_offsets[-1], arm.lengths[-1]
    mp, ip = arm.payload_mass, arm.payload_inertia
    merged_mass = m + mp
    merged_com = (m * c + mp * length) / merged_mass
    merged_inertia = (arm.inertias[-1] + m * (c - merged_com) ** 2
                      + ip + mp * (length - merged_com) ** 2)  # parallel-axis theorem
    merged = dataclasses.replace(
        arm, masses=arm.masses[:-1] + (merged_mass,),
        com_offsets=arm.com_offsets[:-1] + (merged_com,),
        inertias=arm.inertias[:-1] + (merged_inertia,), payload_mass=0.0, payload_inertia=0.0)
    q, qd, qdd = random_states(1000, 3, seed=5)
    with_payload = rne.inverse_dynamics(q, qd, qdd, arm)
    assert_torques_close(rne.inverse_dynamics(q, qd, qdd, merged), with_payload, rtol=1e-11)
    without = rne.inverse_dynamics(q, qd, qdd, dataclasses.replace(arm, payload_mass=0.0,
                                                                    payload_inertia=0.0))
    assert np.abs(without - with_payload).max() > 1e-3 * np.abs(with_payload).max()
    np.testing.assert_allclose(rne.kinetic_energy(q, qd, merged), rne.kinetic_energy(q, qd, arm),
                               rtol=1e-12)
    np.testing.assert_allclose(rne.potential_energy(q, merged), rne.potential_energy(q, arm),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n_joints", range(1, MAX_JOINTS + 1))
def test_mass_matrix_is_symmetric_positive_definite_and_gives_kinetic_energy(n_joints):
    arm = random_arm(n_joints, seed=10 + n_joints)
    q, qd, _ = random_states(300, n_joints, seed=20 + n_joints)
    a = rne.mass_matrix(q, arm)
    assert a.shape == (300, n_joints, n_joints)
    np.testing.assert_allclose(a, np.swapaxes(a, -1, -2), rtol=0, atol=RTOL * np.abs(a).max())
    assert np.linalg.eigvalsh(a).min() > 0
    quadratic = 0.5 * np.einsum("...i,...ij,...j->...", qd, a, qd)
    np.testing.assert_allclose(rne.kinetic_energy(q, qd, arm), quadratic, rtol=1e-12)


def test_potential_energy_of_a_known_posture():
    arm = Arm(lengths=(1.0, 2.0), masses=(3.0, 4.0), payload_mass=5.0, gravity=G)
    # link 1 straight up (centre at 0.5 m), link 2 back horizontal at height 1 m
    v = rne.potential_energy(np.array([np.pi / 2, -np.pi / 2]), arm)
    assert v == pytest.approx(G * (3.0 * 0.5 + 4.0 * 1.0 + 5.0 * 1.0), rel=1e-14)
    assert rne.potential_energy(np.zeros(2), dataclasses.replace(arm, gravity=0.0)) == 0.0


def smooth_motion(t: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """q(t) = q0 + a sin(w t + phase) per joint and its exact derivative, (S, J) each."""
    joint = np.arange(n_joints)
    q0, amplitude = 0.3 * (joint - 1), 0.8 / (1 + 0.3 * joint)
    omega, phase = 1.3 + 0.7 * joint, 0.4 * joint
    angle = omega * t[:, None] + phase
    return q0 + amplitude * np.sin(angle), amplitude * omega * np.cos(angle)


def test_energy_balance_with_potential_energy_converges_in_dt():
    """sum_k Gamma_k qd_k dt = Delta(K + V) up to O(dt), the error halving with dt."""
    arm = random_arm(3, seed=6)
    duration = 2.0
    errors = []
    for steps in (250, 500, 1000, 2000):
        t = np.linspace(0.0, duration, steps + 1)
        q, _ = smooth_motion(t, 3)
        history = dynamics.torque_history(q[None], duration / steps, arm)
        signed_work = (history["torque"] * history["qd"]).sum() * duration / steps
        # the sums cover [t_0, t_{N-1}]: compare with the exact energies there
        end_q, end_qd = smooth_motion(t[[0, steps - 1]], 3)
        energy = rne.kinetic_energy(end_q, end_qd, arm) + rne.potential_energy(end_q, arm)
        errors.append(abs(signed_work - (energy[1] - energy[0])))
        scale = np.abs(history["torque"] * history["qd"]).sum() * duration / steps
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    assert np.all((ratios > 0.4) & (ratios < 0.6)), ratios
    assert errors[-1] < 2e-3 * scale
    if fused.numba_available():  # the kernel's net work, 2 W+ - W, is the same sum
        kernel = rne_fused.measures_fused(q, duration / steps, arm)
        net = (2 * kernel.positive_work - kernel.work).sum()
        assert net == pytest.approx(signed_work, rel=1e-10)


# -- the measures

def test_measures_on_an_exact_small_case():
    torque = np.array([[[1.0, -2.0], [3.0, 4.0], [-1.0, 0.5]]])   # (P=1, K=3, J=2) Nm
    qd = np.array([[[2.0, 1.0], [-1.0, 0.5], [0.5, -4.0]]])       # rad/s
    got = measures.energy_measures(torque, qd, dt=0.5)
    np.testing.assert_array_equal(got.work, [[2.75, 3.0]])
    np.testing.assert_array_equal(got.positive_work, [[1.0, 1.0]])
    np.testing.assert_array_equal(got.squared_torque, [[5.5, 10.125]])
    np.testing.assert_array_equal(got.peak_torque, [[3.0, 4.0]])
    np.testing.assert_array_equal(got.total("work"), [5.75])
    np.testing.assert_array_equal(got.total("peak_torque"), [4.0])
    assert got.evaluation().total_work == pytest.approx([5.75])
    with pytest.raises(ValueError, match="unknown measure"):
        got.total("joules")
    nan = measures.energy_measures(np.array([[[np.nan]], [[1.0]]]), np.ones((2, 1, 1)), 1.0)
    for values in (nan.work, nan.positive_work, nan.squared_torque, nan.peak_torque):
        assert np.isnan(values[0, 0]) and values[1, 0] == 1.0


# -- the numba kernel

def constant_acceleration(start_speed: float, accel: float, steps: int, dt: float) -> np.ndarray:
    t = np.arange(steps + 1) * dt
    return (start_speed * t + 0.5 * accel * t**2)[None, :, None]


@needs_numba
def test_kernel_measures_on_exact_one_link_motions():
    """Constant acceleration a of a 1-link arm: Gamma = I_o a, qd_k = v + a (k + 1/2) dt."""
    arm = Arm(lengths=(0.5,), masses=(2.0,), com_offsets=(0.2,), inertias=(0.01,))
    inertia = 0.01 + 2.0 * 0.2**2
    steps, dt, accel = 100, 0.01, 2.0
    m = steps - 1  # samples with a torque
    speeding = rne_fused.measures_fused(constant_acceleration(0.0, accel, steps, dt), dt, arm)
    work = inertia * accel**2 * dt**2 * m**2 / 2
    np.testing.assert_allclose(speeding.work, [[work]], rtol=1e-9)
    np.testing.assert_allclose(speeding.positive_work, [[work]], rtol=1e-9)
    np.testing.assert_allclose(speeding.squared_torque, [[(inertia * accel) ** 2 * m * dt]],
                               rtol=1e-9)
    np.testing.assert_allclose(speeding.peak_torque, [[inertia * accel]], rtol=1e-9)
    start_speed = 3.0  # braking at -a from 3 rad/s: still turning forward at the end
    braking = rne_fused.measures_fused(constant_acceleration(start_speed, -accel, steps, dt), dt,
                                       arm)
    work = inertia * accel * (m * start_speed * dt - accel * dt**2 * m**2 / 2)
    np.testing.assert_allclose(braking.work, [[work]], rtol=1e-9)
    assert braking.positive_work[0, 0] == 0.0


def trajectories(arm: Arm, n_traj: int, seed: int, samples: int = 401) -> tuple[np.ndarray, float]:
    q, task = bench_rne.rne_trajectories(arm.n_joints, n_traj, samples, seed)
    return q, task.dt


@needs_numba
@pytest.mark.parametrize("n_joints", range(1, MAX_JOINTS + 1))
def test_kernel_equals_numpy_rne(n_joints):
    """Every measure to 1e-12 relative, for J = 1..6, gravity, payload, offsets, inertias."""
    arm = random_arm(n_joints, seed=30 + n_joints)
    q, dt = trajectories(arm, 5, seed=n_joints)
    expected = rne.measures_rne(q, dt, arm)
    got = rne_fused.measures_fused(q, dt, arm, threads=1)
    for name in measures.MEASURE_UNITS:
        np.testing.assert_allclose(getattr(got, name), getattr(expected, name), rtol=RTOL, atol=0)
    brief = rne_fused.evaluate_rne_fused(q, dt, arm)  # work and peak only, all threads
    np.testing.assert_array_equal(brief.work, got.work)
    np.testing.assert_array_equal(brief.peak_torque, got.peak_torque)
    horizontal = dataclasses.replace(arm, gravity=0.0)  # the branch without theta_1's sincos
    np.testing.assert_allclose(rne_fused.measures_fused(q, dt, horizontal).squared_torque,
                               rne.measures_rne(q, dt, horizontal).squared_torque, rtol=RTOL)


@needs_numba
def test_kernel_results_do_not_depend_on_threads_and_nan_stays_in_its_row():
    arm = random_arm(4, seed=7)
    q, dt = trajectories(arm, 9, seed=8)
    q[3, 100, 2] = np.nan
    one = rne_fused.measures_fused(q, dt, arm, threads=1)
    every = rne_fused.measures_fused(q, dt, arm)
    for name in measures.MEASURE_UNITS:
        np.testing.assert_array_equal(getattr(one, name), getattr(every, name))
        values = getattr(one, name)
        assert np.isnan(values[3]).any() and np.isfinite(np.delete(values, 3, axis=0)).all()
    with pytest.raises(ValueError, match=r"shape \(P, N \+ 1, 4\)"):
        rne_fused.measures_fused(q[..., :3], dt, arm)


def paper_trajectories() -> tuple[np.ndarray, float]:
    """The paper's four techniques and 37 random multi-segment motions (two numpy chunks)."""
    task = Task.paper(steps=2000)
    family = MultiSegment(via_points=3, blend_bounds=(0.1, 3.0))
    low, high = family.bounds(3)
    genomes = np.random.default_rng(9).uniform(low, high, size=(37, low.size))
    q = np.concatenate([
        techniques.accel_decel(task), techniques.cos_var(task),
        techniques.linear(task, BLEND_DURATION),
        techniques.bilinear(task, np.radians(BEST_BILINEAR_MIDPOINT_DEG), BLEND_DURATION),
        family.trajectories(genomes, task)])
    return q, task.dt


def test_numpy_rne_evaluation_equals_the_papers():
    q, dt = paper_trajectories()
    expected = dynamics.evaluate_numpy(q, dt, Arm.paper())
    got = rne.evaluate_rne(q, dt, PAPER_ARM)
    np.testing.assert_allclose(got.work, expected.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(got.peak_torque, expected.peak_torque, rtol=RTOL, atol=0)


@needs_numba
def test_kernel_evaluation_equals_the_papers_closed_form_kernel():
    q, dt = paper_trajectories()
    expected = fused.evaluate_fused(q, dt, Arm.paper())
    got = rne_fused.evaluate_rne_fused(q, dt, PAPER_ARM)
    np.testing.assert_allclose(got.work, expected.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(got.peak_torque, expected.peak_torque, rtol=RTOL, atol=0)


@needs_numba
def test_benchmark_reports_every_case():
    result = bench_rne.benchmark_rne(n_traj=4, samples=21, repeats=1, joints=(1, 2),
                                     threads=(1,), check_trajectories=2)
    assert [(row["J"], row["threads"]) for row in result["rows"]] == [(1, 1), (2, 1)]
    assert all(row["max_rel_diff"] < RTOL and row["evaluate_samples_per_s"] > 0
               for row in result["rows"])
    assert result["paper"][0]["max_rel_diff"] < RTOL and result["paper"][0]["rne_over_closed"] > 0
    assert "RNE / closed" in bench_rne.format_rne_benchmark(result)
