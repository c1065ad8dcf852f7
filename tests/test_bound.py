"""Tests of the work lower bound W >= d^2 / T^2 in :mod:`search.dynamics.bound`.

Checked against closed forms (one link, a constant metric), against the straight line of a
2-link arm, against the dynamics module (a geodesic is a torque-free motion; no trajectory of the
paper's task does less work than the bound), and as a minimiser of the discrete energy.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from search.dynamics import inverse as dynamics, paper
from search.trajectories import techniques
from search.trajectories.via_points import MultiSegment
from search.dynamics.bound import (bound_summary, discrete_energy, geodesic_distance, path_length, robot_mass_matrix, work_lower_bound)
from search.dynamics.arm import Arm
from search.trajectories.paper_table import reference_trajectories
from search.dynamics.task import Task

#: Measured (M = 128 segments, tolerance 1e-4): d = 0.0824017 sqrt(J) s, bound 1.6975e-5 J;
#: the geodesic swings joint 2 up to 139.85 deg and joint 3 down to -111.68 deg.
PAPER_BOUND_RANGE = (1.69e-5, 1.705e-5)


def two_link_mass_matrix(q: np.ndarray) -> np.ndarray:
    """Textbook A(q) of a planar 2-link arm of uniform bars (m = 1 kg, l = 1 m), (..., 2, 2)."""
    m1 = m2 = 1.0
    l1 = l2 = 1.0
    lc1, lc2 = l1 / 2, l2 / 2
    i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    c2 = np.cos(q[..., 1])
    a11 = i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    a12 = i2 + m2 * (lc2**2 + l1 * lc2 * c2)
    a22 = np.full_like(a11, i2 + m2 * lc2**2)
    return np.stack([np.stack([a11, a12], -1), np.stack([a12, a22], -1)], -2)


def straight_line(start, end, segments: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, segments + 1)[:, None]
    return np.asarray(start, float) + s * (np.asarray(end, float) - np.asarray(start, float))


@pytest.fixture(scope="module")
def paper_bound():
    return work_lower_bound(Arm.paper(), Task.paper())


# ----------------------------------------------------------------------------------------------
# Closed forms
# ----------------------------------------------------------------------------------------------


def test_one_link_bound_is_inertia_times_squared_rate():
    robot = Arm(masses=(0.3,), lengths=(0.4,), name="bar")
    inertia = 0.3 * 0.4**2 / 3  # a uniform bar about its pivot, kg m^2
    task = Task(start=(0.3,), end=(2.1,), duration=3.0, steps=10)
    result = work_lower_bound(robot, task,
                              mass_matrix=lambda q: np.full(q.shape + (1,), inertia))
    assert result.bound == pytest.approx(inertia * 1.8**2 / 3.0**2, rel=1e-12)
    assert result.distance == pytest.approx(np.sqrt(inertia) * 1.8, rel=1e-12)
    np.testing.assert_allclose(result.geodesic.path, straight_line((0.3,), (2.1,),
                                                                   result.geodesic.segments),
                               atol=1e-12)


def test_constant_metric_geodesic_is_the_straight_line():
    a = np.array([[2.0, 0.5, 0.1], [0.5, 1.0, 0.2], [0.1, 0.2, 0.5]])
    start, end = np.array([0.1, -1.0, 2.0]), np.array([1.5, 0.4, -0.5])
    result = geodesic_distance(lambda q: np.broadcast_to(a, q.shape + (3,)), start, end)
    dq = end - start
    assert result.distance**2 == pytest.approx(dq @ a @ dq, rel=1e-9)
    np.testing.assert_allclose(result.path, straight_line(start, end, result.segments),
                               atol=1e-6)


def test_equal_postures_are_at_distance_zero():
    result = geodesic_distance(two_link_mass_matrix, (0.2, 0.3), (0.2, 0.3))
    assert result.distance == 0.0


def test_postures_of_different_sizes_are_refused():
    with pytest.raises(ValueError, match="same shape"):
        geodesic_distance(two_link_mass_matrix, (0.0, 0.0), (1.0, 0.0, 0.0))


# ----------------------------------------------------------------------------------------------
# 2-link arm: the geodesic bends away from the straight line
# ----------------------------------------------------------------------------------------------


def test_two_link_geodesic_is_shorter_than_the_straight_line():
    start, end = (0.0, 0.5), (2.5, 0.5)
    result = geodesic_distance(two_link_mass_matrix, start, end)
    straight = float(path_length(two_link_mass_matrix, straight_line(start, end, 4096)))
    assert straight == pytest.approx(3.98768, rel=1e-5)
    assert result.distance < 0.9 * straight  # measured 3.5043 against 3.9877
    # d is the length of the returned polyline (constant speed: M E = L^2).
    assert result.distance == pytest.approx(float(path_length(two_link_mass_matrix,
                                                              result.path)), rel=1e-6)


def test_curved_starts_escape_the_straight_line_saddle():
    # By symmetry q2 -> -q2 the straight line from (0, 0) to (pi, 0) is a geodesic, a saddle:
    # the optimiser started on it stays there and only the curved starts find the fold.
    start, end = (0.0, 0.0), (np.pi, 0.0)
    result = geodesic_distance(two_link_mass_matrix, start, end)
    straight = float(path_length(two_link_mass_matrix, straight_line(start, end, 16)))
    starts = dict(result.start_distances)
    assert starts["straight"] == pytest.approx(straight, rel=1e-9)
    assert min(starts.values()) < 0.9 * straight
    assert result.distance < 0.9 * straight  # measured 4.3505 against 5.1302
    assert np.degrees(np.abs(result.path[:, 1]).max()) > 90  # the elbow folds (147 deg)


# ----------------------------------------------------------------------------------------------
# The paper's task
# ----------------------------------------------------------------------------------------------


def geodesic_trajectory(path: np.ndarray, task: Task, blend: float) -> np.ndarray:
    """The geodesic followed at constant speed between parabolic blends, shape (1, N + 1, J)."""
    unit = Task((0.0,), (1.0,), task.duration, task.steps)
    s = techniques.linear(unit, blend)[0, :, 0]
    return CubicSpline(np.linspace(0.0, 1.0, path.shape[0]), path)(s)[None]


def test_paper_bound_value_and_swings(paper_bound):
    low, high = PAPER_BOUND_RANGE
    assert low < paper_bound.bound < high
    assert paper_bound.bound == pytest.approx(paper_bound.distance**2 / 20.0**2, rel=1e-12)
    assert paper_bound.geodesic.converged
    degrees = np.degrees(paper_bound.geodesic.path)
    assert -113.0 < degrees[:, 2].min() < -110.0  # joint 3 swings out although it goes -20 -> 20
    assert 139.0 < degrees[:, 1].max() < 141.0


def test_no_trajectory_of_the_paper_task_does_less_work(paper_bound):
    task = Task.paper().refined(10)  # 20000 steps
    robot = Arm.paper()
    trajectories = list(reference_trajectories(
        task, paper.BLEND_DURATION, np.radians(paper.BEST_BILINEAR_MIDPOINT_DEG)).values())
    family = MultiSegment(via_points=3)
    low, high = family.bounds(task.n_joints)
    genomes = np.random.default_rng(0).uniform(low, high, size=(48, low.size))
    trajectories.append(family.trajectories(genomes, task))
    # The geodesic itself, the nearest to the bound: what it still pays is the gap of
    # sum_i |Gamma_i qd_i| >= |dK/dt| while it speeds up and slows down.
    along_geodesic = geodesic_trajectory(paper_bound.geodesic.path, task, paper.BLEND_DURATION)
    trajectories.append(along_geodesic)
    works = np.concatenate([dynamics.evaluate(q, task.dt, robot).total_work
                            for q in trajectories])
    assert works.shape == (4 + 48 + 1,)
    assert np.all(works >= paper_bound.bound)
    # measured 2.277e-5 J, 1.342 times the bound: the bound is not loose by a large factor.
    assert works[-1] < 1.4 * paper_bound.bound


def test_bound_scales_as_inverse_squared_duration(paper_bound):
    short = Task(Task.paper().start, Task.paper().end, duration=4.0, steps=400)
    result = work_lower_bound(Arm.paper(), short)
    assert result.bound == pytest.approx(25.0 * paper_bound.bound, rel=1e-9)


def test_geodesic_is_a_minimiser_of_the_discrete_energy(paper_bound):
    metric = robot_mass_matrix(Arm.paper())
    path = paper_bound.geodesic.path
    base = float(discrete_energy(metric, path))
    rng = np.random.default_rng(1)
    for _ in range(20):
        step = np.zeros_like(path)
        step[1:-1] = rng.normal(size=(path.shape[0] - 2, path.shape[1]))
        step *= 1e-3 / np.abs(step).max()
        up, down = (float(discrete_energy(metric, path + sign * step)) for sign in (1, -1))
        assert up > base and down > base
        # stationary: the first-order change is negligible next to the second-order one
        assert abs(up - down) < 1e-2 * (up + down - 2 * base)


def test_geodesic_is_a_torque_free_motion():
    # Followed at constant speed a geodesic needs no torque: integrating A qdd = b (eq. 3-4 with
    # Gamma = 0, from search.dynamics.inverse) from the start with the path's initial velocity traces it.
    robot = Arm.paper()
    task = Task.paper()
    result = geodesic_distance(robot_mass_matrix(robot), task.start, task.end, tolerance=0.0,
                               max_segments=512)
    path, segments = result.path, result.segments
    assert segments == 512 and not result.converged
    velocity = (-3 * path[0] + 4 * path[1] - path[2]) * segments / 2  # rad per unit time

    def free_motion(_, state):
        q, qd = state[:3], state[3:]
        qdd = np.linalg.solve(dynamics.mass_matrix(q, robot), dynamics.bias_vector(q, qd, robot))
        return np.concatenate([qd, qdd])

    solution = solve_ivp(free_motion, (0.0, 1.0), np.concatenate([path[0], velocity]),
                         t_eval=np.linspace(0.0, 1.0, segments + 1), method="DOP853",
                         rtol=1e-11, atol=1e-13)
    # measured 0.007, 0.019, 0.197 deg (the error shrinks as 1/M^2)
    assert np.degrees(np.abs(solution.y[:3].T - path).max()) < 0.5


def test_bound_summary_is_plain_json(paper_bound):
    summary = json.loads(json.dumps(bound_summary(Arm.paper(), Task.paper())))
    assert summary["kind"] == "geodesic"
    assert summary["bound_J"] == pytest.approx(paper_bound.bound, rel=1e-9)
    assert summary["segments"] == paper_bound.geodesic.segments
    path = np.array(summary["path_deg"])
    assert path.shape == (summary["segments"] + 1, 3)
    for joint, swing in enumerate(summary["swing_deg"]):
        assert swing["min"] == pytest.approx(path[:, joint].min(), abs=1e-5)
        assert swing["max"] == pytest.approx(path[:, joint].max(), abs=1e-5)
    assert [s["start"] for s in summary["swing_deg"]] == pytest.approx([-60.0, 100.0, -20.0])
    assert [s["end"] for s in summary["swing_deg"]] == pytest.approx([75.0, 60.0, 20.0])
    # motions along the straight line in joint space (the paper's a+a-, cos_var, linear) have a
    # higher floor: measured 2.240e-5 J
    assert summary["straight_line_bound_J"] == pytest.approx(2.2403e-5, rel=1e-3)
    assert len(summary["starts"]) == 1 + 3 * 3 * 2
