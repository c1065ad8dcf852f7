"""The spatial arm (search.dynamics.spatial) and its compiled kernels (spatial_kernels).

Oracles: pinocchio's rnea and crba on two real arms (UR5, Panda); the planar kernels on the
shipped planar arms written as spatial chains; the energy balance with gravity; the numpy
reference for the compiled kernels.
"""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from search.dynamics import inverse, quadrature, rne, rne_kernels, spatial, spatial_kernels
from search.dynamics.arm import Arm
from search.dynamics.bound import robot_mass_matrix
from search.dynamics.spatial import SpatialArm

from spatial_robots import arm_from_model, panda, pinocchio_model, ur5, PANDA

ROBOTS = Path(__file__).resolve().parents[1] / "configs" / "robots"


def random_states(n_joints: int, shape=(3, 70), seed: int = 0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3.0, 3.0, shape + (n_joints,))
    return q, rng.normal(size=q.shape) * 2.0, rng.normal(size=q.shape) * 5.0


def relative_error(value, reference) -> float:
    return float(np.abs(np.asarray(value) - reference).max() / np.abs(reference).max())


# -- the dataclass

def test_fields_become_float_tuples_and_arms_hash():
    arm = SpatialArm.from_planar(Arm.paper())
    assert arm.n_joints == 3 and not arm.is_paper_model and not arm.has_gravity
    assert isinstance(arm.rotations[0][0][0], float) and isinstance(arm.masses, tuple)
    again = SpatialArm(**{f.name: getattr(arm, f.name) for f in dataclasses.fields(arm)})
    assert again == arm and hash(again) == hash(arm)
    assert not inverse.closed_form_applies(arm)
    heavy = dataclasses.replace(arm, gravity=(0.0, 0.0, -9.81))
    assert heavy.has_gravity and heavy.gravity_magnitude == 9.81


@pytest.mark.parametrize("field, value, words", [
    ("masses", (0.1, -0.1, 0.05), "masses must be >= 0"),
    ("masses", (0.0, 0.0, 0.0), "masses must have a positive total"),
    ("masses", (0.1,) * 8, "masses has 8 values"),
    ("axes", ((0, 0, 1), (0, 0, 1), (0, 0, 2)), "axes must be unit"),
    ("rotations", (np.eye(3), np.eye(3), np.diag([1.0, 1.0, -1.0])), "rotations[2] must be a proper"),
    ("inertias", (np.eye(3), np.eye(3), -np.eye(3)), "inertias[2] must be positive"),
    ("inertias", (np.eye(3), np.eye(3), np.triu(np.ones((3, 3)))), "inertias[2] must be symmetric"),
    ("translations", ((0, 0, 0), (0, 0, 0)), "translations must have shape (3, 3)"),
    ("coms", ((0, 0, float("nan")),) * 3, "coms must be finite"),
    ("gravity", (0.0, 9.81), "gravity must have shape (3,)"),
    ("payload_mass", -1.0, "payload_mass must be finite and >= 0"),
    ("joint_limits", ((0, 1), (1, 0), (0, 1)), "joint_limits of joint 2"),
    ("velocity_limits", (1.0, 0.0, 1.0), "velocity_limits must be > 0"),
    ("torque_limits", (1.0, 1.0), "torque_limits must have shape (3,)"),
    ("joint_names", ("a", "b"), "joint_names has 2 names"),
])
def test_bad_fields_are_refused_by_name(field, value, words):
    arm = SpatialArm.from_planar(Arm.paper())
    with pytest.raises(ValueError, match="^" + re.escape(words)):
        dataclasses.replace(arm, **{field: value})


def test_frame_origins_of_a_planar_arm_are_its_joint_positions():
    planar = Arm(lengths=(0.3, 0.2, 0.1), masses=(1.0, 1.0, 1.0))
    arm = SpatialArm.from_planar(planar)
    q = random_states(3)[0]
    origins = arm.frame_origins(q)
    assert origins.shape == q.shape[:-1] + (5, 3)
    np.testing.assert_allclose(origins[..., 1:, :2], planar.joint_positions(q), atol=1e-15)
    np.testing.assert_array_equal(origins[..., 0, :], 0.0)
    np.testing.assert_array_equal(origins[..., 2], 0.0)


# -- pinocchio on real arms

@pytest.fixture(scope="module", params=["ur5", "panda"])
def real_arm(request):
    pytest.importorskip("pinocchio")
    return {"ur5": ur5, "panda": panda}[request.param]()


def test_inverse_dynamics_and_kernel_match_pinocchio(real_arm):
    import pinocchio as pin

    model, arm = real_arm
    data = model.createData()
    q, qd, qdd = random_states(arm.n_joints, (2, 40))
    expected = np.array([[pin.rnea(model, data, q[p, k], qd[p, k], qdd[p, k])
                          for k in range(q.shape[1])] for p in range(q.shape[0])])
    assert relative_error(spatial.inverse_dynamics(q, qd, qdd, arm), expected) < 1e-10
    assert relative_error(spatial_kernels.torques_fused(q, qd, qdd, arm), expected) < 1e-10
    assert relative_error(inverse.torques(q, qd, qdd, arm), expected) < 1e-10
    # gravity alone: the torque that holds the arm still
    still = np.zeros_like(q[0])
    holding = np.array([pin.rnea(model, data, x, v, v) for x, v in zip(q[0], still)])
    assert relative_error(spatial.inverse_dynamics(q[0], still, still, arm), holding) < 1e-10


def test_mass_matrix_is_symmetric_and_is_pinocchio_crba(real_arm):
    import pinocchio as pin

    model, arm = real_arm
    data = model.createData()
    q = random_states(arm.n_joints, (12,))[0]
    upper = np.array([pin.crba(model, data, x) for x in q])
    expected = np.triu(upper) + np.triu(upper, 1).transpose(0, 2, 1)
    matrix = spatial.mass_matrix(q, arm)
    np.testing.assert_allclose(matrix, matrix.transpose(0, 2, 1), rtol=0, atol=1e-14)
    assert relative_error(matrix, expected) < 1e-10
    assert relative_error(robot_mass_matrix(arm)(q), expected) < 1e-10
    potential = np.array([pin.computePotentialEnergy(model, data, x) for x in q])
    np.testing.assert_allclose(spatial.potential_energy(q, arm), potential, rtol=1e-12,
                               atol=1e-12)


def test_payload_is_merged_as_pinocchio_adds_it():
    """A payload at the tip equals pinocchio's model with the payload's inertia added to the
    last body (pin.Inertia's own parallel-axis sum)."""
    pin = pytest.importorskip("pinocchio")
    model = pinocchio_model(PANDA, 7)
    tip = np.array([0.01, -0.02, 0.107])  # the kernels merge the payload by the same function
    mass, inertia = 1.3, 0.004
    model.inertias[7] = model.inertias[7] + pin.Inertia(mass, tip, inertia * np.eye(3))
    data = model.createData()
    arm = dataclasses.replace(arm_from_model(pinocchio_model(PANDA, 7)), tip_translation=tip,
                              payload_mass=mass, payload_inertia=inertia)
    q, qd, qdd = random_states(7, (25,), seed=3)
    expected = np.array([pin.rnea(model, data, *state) for state in zip(q, qd, qdd)])
    assert relative_error(spatial.inverse_dynamics(q, qd, qdd, arm), expected) < 1e-10


def test_any_axis_and_placement_matches_pinocchio():
    """Axes off the coordinate axes and general placements (the generated kernel's general
    branch): a random 5-joint chain built in pinocchio."""
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(11)
    model = pin.Model()
    parent = 0
    for i in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.2)
        parent = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis), placement,
                                f"j{i}")
        root = rng.normal(size=(3, 3))
        model.appendBodyToJoint(parent, pin.Inertia(rng.uniform(0.5, 2.0),
                                                    rng.normal(size=3) * 0.1,
                                                    root @ root.T * 0.01), pin.SE3.Identity())
    model.gravity.linear = np.array([0.3, -2.0, -9.0])
    data = model.createData()
    arm = arm_from_model(model)
    q, qd, qdd = random_states(5, (30,), seed=5)
    expected = np.array([pin.rnea(model, data, *state) for state in zip(q, qd, qdd)])
    assert relative_error(spatial.inverse_dynamics(q, qd, qdd, arm), expected) < 1e-10
    assert relative_error(spatial_kernels.torques_fused(q[None], qd[None], qdd[None], arm)[0],
                          expected) < 1e-10


# -- planar arms as spatial chains

def planar_arms() -> list[Arm]:
    from search.config.loading import load_robot

    arms = [load_robot(path) for path in sorted(ROBOTS.glob("*.yaml"))]
    arms.append(Arm(lengths=(0.3, 0.25, 0.15, 0.1, 0.1, 0.05), masses=(1.5, 1.0, 0.6, 0.4, 0.2, 0.1),
                    com_offsets=(0.1, -0.02, 0.07, 0.05, 0.04, 0.02), payload_mass=0.3,
                    payload_inertia=2e-4, gravity=9.81, name="six_link_vertical"))
    return arms


@pytest.mark.parametrize("planar", planar_arms(), ids=lambda arm: arm.name)
def test_planar_arm_as_a_spatial_chain_gives_the_planar_objectives(planar):
    arm = SpatialArm.from_planar(planar)
    rng = np.random.default_rng(2)
    q = np.cumsum(rng.normal(scale=0.02, size=(5, 151, planar.n_joints)), axis=1)
    dt = 0.01
    expected = rne_kernels.measures_fused(q, dt, planar, threads=1)
    got = inverse.measures(q, dt, arm, threads=1)
    for field in ("work", "positive_work", "squared_torque", "peak_torque"):
        np.testing.assert_allclose(getattr(got, field), getattr(expected, field), rtol=1e-12,
                                   atol=0, err_msg=field)
    evaluation = inverse.evaluate(q, dt, arm, threads=1)
    np.testing.assert_allclose(evaluation.work, expected.work, rtol=1e-12, atol=0)
    states = random_states(planar.n_joints, (4, 90), seed=7)
    weights = np.random.default_rng(8).uniform(0.0, 0.01, 90)
    exact = quadrature.evaluate_states(*states, weights, planar, threads=1)
    got = quadrature.evaluate_states(*states, weights, arm, threads=1)
    np.testing.assert_allclose(got.work, exact.work, rtol=1e-12, atol=0)
    np.testing.assert_allclose(got.peak_torque, exact.peak_torque, rtol=1e-12, atol=0)
    np.testing.assert_allclose(rne.potential_energy(states[0], arm),
                               rne.potential_energy(states[0], planar), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rne.mass_matrix(states[0][0], arm),
                               rne.mass_matrix(states[0][0], planar), rtol=1e-12, atol=1e-15)


# -- physics: the energy balance

def test_power_integrates_to_the_change_of_potential_energy():
    """From rest to rest, the integral of sum_i Gamma_i qd_i is V(end) - V(start) (the kinetic
    energy is 0 at both ends): Gauss-Legendre on an exact quintic motion of the UR5 with gravity
    (the kernel's torques) and with a payload (the numpy reference's)."""
    pytest.importorskip("pinocchio")
    _, arm = ur5()
    start = np.array([0.2, -1.0, 0.5, -0.3, 1.0, 0.0])
    end = np.array([1.4, -2.3, 1.7, 0.4, -0.5, 2.0])
    duration = 1.5
    nodes, weights = quadrature.gauss_legendre(np.linspace(0.0, duration, 41), 8)
    s = nodes / duration
    delta = end - start
    q = start + (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None] * delta
    qd = ((30 * s**2 - 60 * s**3 + 30 * s**4) / duration)[:, None] * delta
    qdd = ((60 * s - 180 * s**2 + 120 * s**3) / duration**2)[:, None] * delta
    loaded = dataclasses.replace(arm, payload_mass=2.0, payload_inertia=0.003)
    for torque, model in ((spatial_kernels.torques_fused(q[None], qd[None], qdd[None], arm)[0],
                           arm),
                          (spatial.inverse_dynamics(q, qd, qdd, loaded), loaded)):
        change = np.diff(spatial.potential_energy(np.stack([start, end]), model))[0]
        assert abs(change) > 1.0
        net = np.sum(weights * np.sum(torque * qd, axis=-1))
        assert net == pytest.approx(change, rel=1e-11)


# -- the compiled kernels against the numpy reference

def test_fused_measures_equal_the_numpy_reference_and_ignore_threads():
    pytest.importorskip("pinocchio")
    _, arm = ur5()
    rng = np.random.default_rng(9)
    q = np.cumsum(rng.normal(scale=0.03, size=(5, 203, 6)), axis=1)  # blocks and a remainder
    dt = 0.004
    reference = rne.measures_rne(q, dt, arm)
    fused = spatial_kernels.measures_fused(q, dt, arm, threads=1)
    for field in ("work", "positive_work", "squared_torque", "peak_torque"):
        np.testing.assert_allclose(getattr(fused, field), getattr(reference, field),
                                   rtol=1e-13, atol=0, err_msg=field)
    two = spatial_kernels.measures_fused(q, dt, arm, threads=2)
    for field in ("work", "positive_work", "squared_torque", "peak_torque"):
        np.testing.assert_array_equal(getattr(two, field), getattr(fused, field))
    evaluation = spatial_kernels.evaluate_rne_fused(q, dt, arm, threads=2)
    np.testing.assert_array_equal(evaluation.work, fused.work)
    np.testing.assert_array_equal(evaluation.peak_torque, fused.peak_torque)
    states = random_states(6, (5, 131), seed=10)
    weights = rng.uniform(0.0, 0.01, (5, 131))
    numpy_states = quadrature.evaluate_states_numpy(*states, weights, arm)
    one = quadrature.evaluate_states(*states, weights, arm, threads=1)
    np.testing.assert_allclose(one.work, numpy_states.work, rtol=1e-13, atol=0)
    np.testing.assert_allclose(one.peak_torque, numpy_states.peak_torque, rtol=1e-13, atol=0)
    two = quadrature.evaluate_states(*states, weights, arm, threads=2)
    np.testing.assert_array_equal(two.work, one.work)
    np.testing.assert_array_equal(two.peak_torque, one.peak_torque)
    torques = spatial_kernels.torques_fused(*states, arm, threads=2)
    np.testing.assert_array_equal(torques, spatial_kernels.torques_fused(*states, arm, threads=1))


def test_kernel_sincos_is_libm_to_an_ulp_and_libm_beyond_its_range():
    """Angles near multiples of pi / 2 and far out (libm takes over from 4e5 on), NaN, inf:
    the kernel's torques of a one-joint arm whose torque is a known function of sin and cos."""
    arm = SpatialArm(rotations=(np.eye(3),), translations=((0, 0, 0),), axes=((0, 0, 1),),
                     masses=(1.0,), coms=((1.0, 0, 0),), inertias=(np.zeros((3, 3)),),
                     gravity=(0.0, -1.0, 0.0))
    k = np.arange(-40, 41)
    q = np.concatenate([k * np.pi / 2, k * np.pi / 2 + 1e-9, np.linspace(-7, 7, 1001),
                        [3.9e5, 4.1e5, 1e8, -1e300]])
    zero = np.zeros_like(q)
    torque = spatial_kernels.torques_fused(q[None, :, None], zero[None, :, None],
                                           zero[None, :, None], arm)[0, :, 0]
    np.testing.assert_allclose(torque, np.cos(q), rtol=0, atol=2.3e-16)  # m g c cos q
    bad = spatial_kernels.torques_fused(np.array([[[np.nan], [np.inf], [0.0]]]),
                                        np.zeros((1, 3, 1)), np.zeros((1, 3, 1)), arm)
    assert np.isnan(bad[0, :2, 0]).all() and bad[0, 2, 0] == 1.0


def test_a_kernel_is_loaded_from_numbas_disk_cache_the_second_time():
    """The generated module is a file named by its source's hash: a fresh import of it (as in a
    new process) takes the compiled kernel from numba's on-disk cache, and the results agree."""
    arm = SpatialArm.from_planar(Arm(lengths=(0.3, 0.2), masses=(1.0, 0.5), gravity=9.81))
    states = random_states(2, (2, 50), seed=12)
    first = spatial_kernels.torques_fused(*states, arm, threads=1)
    spatial_kernels.compiled.cache_clear()
    kernels = spatial_kernels.compiled(arm)
    again = spatial_kernels.torques_fused(*states, arm, threads=1)
    np.testing.assert_array_equal(again, first)
    assert sum(kernels.walk.stats.cache_hits.values()) == 1
    renamed = dataclasses.replace(arm, name="another name")
    assert spatial_kernels.kernel_source(renamed) == kernels.source
