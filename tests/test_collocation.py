"""Tests of the direct-collocation reference (tests/collocation.py): its symbolic dynamics against
the project's, and its optima against closed forms on one link and the bound on the paper's arm.

On one link in the horizontal plane Gamma = I qdd exactly, with I = I_c + m c^2 + m_p l^2 + I_p
the inertia about the joint, so for a displacement d in time T, at rest at both ends:

* min peak: bang-bang, qdd = +-4 d / T^2 switching at T / 2, P = 4 I d / T^2;
* min W at peak limit P: push at P for tau, coast at v, stop at -P for tau, with tau = I v / P and
  d = v (T - tau), so v = P (T - sqrt(T^2 - 4 I d / P)) / (2 I) and W = I v^2;
* min W: the infimum I d^2 / T^2 (= the bound d^2 / T^2 of the metric I), approached from above
  as the push shortens; on a mesh of N intervals the push takes one, W - I d^2 / T^2 ~ 1 / N.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("casadi")

import collocation  # noqa: E402  (tests/collocation.py, after the skip)
from search.dynamics.arm import Arm  # noqa: E402
from search.dynamics.bound import work_lower_bound  # noqa: E402
from search.dynamics.inverse import torques  # noqa: E402
from search.dynamics.task import Task  # noqa: E402

from conftest import ROOT  # noqa: E402

ONE_LINK = Arm(masses=(1.3,), lengths=(0.4,), com_offsets=(0.1,), inertias=(0.02,),
               payload_mass=0.5, payload_inertia=1e-3, name="one_link")
ONE_LINK_INERTIA = 0.02 + 1.3 * 0.1**2 + 0.5 * 0.4**2 + 1e-3   # kg m^2 about the joint
ONE_LINK_TASK = Task(start=(0.2,), end=(1.4,), duration=2.0, steps=10)
D, T = 1.2, 2.0


def random_arm(n_joints: int, seed: int) -> Arm:
    """Everything away from the defaults: offsets (some behind the joint), inertias, payload,
    gravity."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.05, 0.5, n_joints)
    masses = rng.uniform(0.1, 2.0, n_joints)
    return Arm(lengths=lengths, masses=masses,
               com_offsets=lengths * rng.uniform(-0.2, 1.1, n_joints),
               inertias=masses * lengths**2 * rng.uniform(0.0, 0.2, n_joints),
               payload_mass=rng.uniform(0.05, 1.0), payload_inertia=rng.uniform(0, 1e-3),
               gravity=9.81 * (seed % 2))


@pytest.mark.parametrize("arm", [Arm.paper(), *(random_arm(j, j) for j in range(1, 7))],
                         ids=lambda arm: f"{arm.name}-{arm.n_joints}")
def test_symbolic_torques_equal_the_projects(arm):
    """The CasADi RNE equals search.dynamics.inverse.torques (the paper's closed form for the
    paper's arm, numpy RNE otherwise) on random states."""
    rng = np.random.default_rng(7)
    q, qd, qdd = (rng.uniform(-3, 3, (200, arm.n_joints)) for _ in range(3))
    got = np.array(collocation.torque_function(arm)(q.T, qd.T, qdd.T)).T
    expected = torques(q, qd, qdd, arm)
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(np.abs(got - expected) <= 1e-12 * scale)


def test_one_link_min_peak_is_bang_bang():
    peak = 4 * ONE_LINK_INERTIA * D / T**2
    solution = collocation.solve(ONE_LINK, ONE_LINK_TASK, "min_peak", 8,
                                 collocation.straight_guess(ONE_LINK_TASK))
    assert solution.success and solution.value == pytest.approx(peak, rel=1e-6)
    # +4 d / T^2 for the first half, -4 d / T^2 for the second
    accelerations = np.concatenate([solution.motion.qdd_left, solution.motion.qdd_right], axis=1)
    assert accelerations[:4] == pytest.approx(4 * D / T**2, rel=1e-5)
    assert accelerations[4:] == pytest.approx(-4 * D / T**2, rel=1e-5)
    assert solution.q[[0, -1], 0] == pytest.approx([0.2, 1.4], abs=1e-12)


def test_one_link_min_work_at_a_peak_limit_converges_to_push_coast_stop():
    limit = 8 * ONE_LINK_INERTIA * D / T**2          # twice the min peak
    speed = limit * (T - np.sqrt(T**2 - 4 * ONE_LINK_INERTIA * D / limit)) / (2 * ONE_LINK_INERTIA)
    work = ONE_LINK_INERTIA * speed**2
    errors = []
    for intervals in (8, 16, 32):
        solution = collocation.solve(ONE_LINK, ONE_LINK_TASK, "min_work_at_peak", intervals,
                                     collocation.straight_guess(ONE_LINK_TASK), peak_limit=limit)
        assert solution.success and solution.peak <= limit * (1 + 1e-7)
        errors.append(solution.work / work - 1)
    # measured 2.6 %, 0.77 %, 0.21 %: second order, from above
    assert 0 < errors[2] < errors[1] < errors[0] < 0.04
    assert errors[2] / errors[1] < 0.35 and errors[1] / errors[0] < 0.35


def test_one_link_min_work_approaches_the_infimum_from_above():
    infimum = ONE_LINK_INERTIA * D**2 / T**2
    assert work_lower_bound(ONE_LINK, ONE_LINK_TASK).bound == pytest.approx(infimum, rel=1e-9)
    excess = []
    for intervals in (8, 16, 32):
        solution = collocation.solve(ONE_LINK, ONE_LINK_TASK, "min_work", intervals,
                                     collocation.straight_guess(ONE_LINK_TASK))
        assert solution.success
        excess.append(solution.work / infimum - 1)
        # the motion itself, evaluated by the project: never below the infimum either
        checks = collocation.reevaluate(ONE_LINK, ONE_LINK_TASK, solution)
        assert checks["exact"]["work_J"] > infimum and checks["grid"]["work_J"] > infimum
        assert checks["exact"]["work_ratio"] == pytest.approx(1, abs=0.01)
    # measured 18 %, 8.5 %, 4.1 %: first order (the push takes one interval)
    assert 0 < excess[2] < excess[1] < excess[0] < 0.25
    assert 0.4 < excess[1] / excess[0] < 0.6 and 0.4 < excess[2] / excess[1] < 0.6


def test_the_arms_torque_limit_holds_in_min_work():
    """The arm's own limit bounds min W: the push at the limit, as min W at that peak limit."""
    limit = 8 * ONE_LINK_INERTIA * D / T**2
    limited = Arm(**{**{f: getattr(ONE_LINK, f) for f in ("masses", "lengths", "com_offsets",
                                                          "inertias", "payload_mass",
                                                          "payload_inertia")},
                     "torque_limits": (limit,)})
    guess = collocation.straight_guess(ONE_LINK_TASK)
    own = collocation.solve(limited, ONE_LINK_TASK, "min_work", 16, guess)
    given = collocation.solve(ONE_LINK, ONE_LINK_TASK, "min_work_at_peak", 16, guess,
                              peak_limit=limit)
    assert own.peak <= limit * (1 + 1e-7)
    assert own.work == pytest.approx(given.work, rel=1e-6)


def test_joint_limits_hold():
    """A 2-link arm whose low-work motion swings the elbow beyond its start and end: with the
    elbow held within them, the nodes stay inside and W rises."""
    arm = Arm(masses=(1.2, 0.8), lengths=(0.30, 0.25))
    task = Task(start=tuple(np.radians([-45, 110])), end=tuple(np.radians([60, 30])),
                duration=2.0, steps=400)
    guess = collocation.straight_guess(task)
    free = collocation.solve(arm, task, "min_work_at_peak", 12, guess, peak_limit=3.0)
    low, high = np.radians(30), np.radians(110)
    assert free.q[:, 1].max() > high + 0.05      # the elbow first bends further
    held = Arm(masses=(1.2, 0.8), lengths=(0.30, 0.25),
               joint_limits=((-np.pi, np.pi), (low, high)))
    bounded = collocation.solve(held, task, "min_work_at_peak", 12, guess, peak_limit=3.0)
    assert bounded.success
    # within IPOPT's relaxation of bounds (1e-8 relative)
    assert np.all(bounded.q[:, 1] <= high + 1e-7) and np.all(bounded.q[:, 1] >= low - 1e-7)
    assert bounded.work > free.work


def test_min_work_of_the_paper_arm_is_above_the_bound():
    arm, task = Arm.paper(), Task.paper()
    bound = 1.6975e-5      # search bound configs/paper_spline_cmaes.yaml: 1.69751e-5 J
    loose = collocation.solve(arm, task, "min_work_at_peak", 16,
                              collocation.straight_guess(task), peak_limit=5e-4)
    solution = collocation.solve(arm, task, "min_work", 16, collocation.motion_guess(loose.motion))
    assert solution.success
    assert bound < solution.work < 1.2 * bound       # measured 1.10 times
    checks = collocation.reevaluate(arm, task, solution)
    assert checks["exact"]["work_J"] > bound and checks["grid"]["work_J"] > bound


def test_the_command_on_a_tiny_mesh(capsys):
    """The whole reference of the 2-link example on 8 intervals: floor, min W, min peak and a
    front between them, W falling as the limit rises."""
    config = ROOT / "configs" / "two_link_front.yaml"
    assert collocation.main([str(config), "--intervals", "8", "--peaks", "2", "--json",
                             "--quiet", "--set", "task.end_deg=[50, 40]"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["task"]["end_deg"] == [50, 40] and result["method"]["intervals"] == 8
    floor = result["floor"]
    assert floor["kind"] == "geodesic" and floor["floor_J"] > 0
    work, peak, front = result["min_work"], result["min_peak"], result["front"]
    assert work["work_J"] > floor["floor_J"] and result["checks"]["all_succeeded"]
    low, high = result["method"]["front_span_Nm"]     # the coarse mesh's min peak and min W peak
    assert [point["peak_limit_Nm"] for point in front] == pytest.approx(
        low * (high / low) ** (np.arange(1, 3) / 3), rel=1e-12)
    assert low == pytest.approx(peak["coarse_peak_Nm"], rel=0.05)
    works = [peak["work_J"], *(point["work_J"] for point in front), work["work_J"]]
    assert works == sorted(works, reverse=True)
    assert all(point["peak_Nm"] <= point["peak_limit_Nm"] * (1 + 1e-6) for point in front)


def test_the_dense_peak_oracle_reaches_the_bang_bang_peak_on_one_link():
    """tests/dense_peak_oracle.py, IPOPT on a dense family's genes: on one link its least peak
    is the bang-bang P = 4 I d / T^2 within the family's fit (its accelerations are continuous,
    the bang-bang's jumps at T / 2), from the smooth start's 10 sqrt(3) / 3 I d / T^2."""
    import dense_peak_oracle
    from search.problem.problem import Problem
    from search.trajectories.dense import DenseSpline
    task = Task(start=(0.2,), end=(1.4,), duration=2.0, steps=400)
    problem = Problem(robot=ONE_LINK, task=task, family=DenseSpline())
    start = problem.initial_genome(smooth=True)
    genome, stats = dense_peak_oracle.least_peak(problem, start)
    peak = problem.evaluate(np.vstack([start, genome])).second
    exact = 4 * ONE_LINK_INERTIA * D / T**2
    assert stats["success"]
    assert peak[0] == pytest.approx(10 * np.sqrt(3) / 3 / 4 * exact, rel=0.02)
    assert exact * (1 - 1e-6) <= peak[1] <= 1.005 * exact


def test_min_peak_refinement_on_tiny_meshes(capsys):
    """`--refine-min-peak 4,8`: one JSON line a mesh, the finer solve from the coarser motion,
    the exact re-evaluation at least the mesh's value (it samples the motion between the mesh's
    points too), and the motion's speeds."""
    config = ROOT / "configs" / "two_link_front.yaml"
    assert collocation.main([str(config), "--refine-min-peak", "4,8", "--quiet"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["intervals"] for line in lines] == [4, 8]
    for line in lines:
        assert line["success"] and line["exact_peak_Nm"] >= line["peak_Nm"] * (1 - 1e-6)
        assert len(line["max_speed_rad_s"]) == 2 and min(line["max_speed_rad_s"]) > 0
    assert lines[1]["peak_Nm"] <= lines[0]["peak_Nm"] * 1.05
