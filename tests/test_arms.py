"""General planar arms end to end: robot files of 1 to 6 links, the paper's arm unchanged,
energy measures as objectives, joint and torque limits in every algorithm, the shipped
examples, and the bound with gravity (the net work). (The dynamics themselves: tests/test_rne.py.)"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import search
from search.dynamics import bound, rne
from search.trajectories import spline
from search.algorithms import ALGORITHMS
from search.dynamics.arm import Arm
from search.config.build import build_problem, work_bound
from search.cli import main
from search.config import ConfigError, load_config, load_robot
from search.figures.draw import draw
from search.problem.problem import Problem
from search.dynamics.task import Task

from conftest import ROOT

CONFIGS = ROOT / "configs"
RTOL = 1e-12


def write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def arm_config(n_joints: int, **robot) -> dict:
    """A search config for an arm of ``n_joints`` bars of 0.2 m and 0.5 kg, on a 1-s task."""
    return {"robot": {"masses": [0.5] * n_joints, "lengths": [0.2] * n_joints, **robot},
            "task": {"start_deg": [-20.0] * n_joints, "end_deg": [40.0] * n_joints,
                     "duration": 1.0, "steps": 100},
            "family": {"name": "multisegment", "via_points": 1, "blend_bounds": [0.1, 0.5]},
            "algorithm": {"name": "ga", "population": 10, "generations": 2,
                          "hypervolume_reference": [10.0, 10.0]},
            "table1": {"blend_duration": 0.2}}


def config_error(path: Path, overrides=()) -> ConfigError:
    with pytest.raises(ConfigError) as caught:
        load_config(path, overrides)
    return caught.value


# -- robot files: 1 to 6 links, and what is refused

@pytest.mark.parametrize("n_joints", range(1, 7))
def test_configs_of_one_to_six_links_load_and_evaluate(tmp_path, n_joints):
    path = write(tmp_path / "run.yaml", arm_config(n_joints, payload_mass=0.1, gravity=9.81))
    config, _ = load_config(path)
    robot = config.robot_model()
    assert robot.n_joints == n_joints and robot.payload_mass == 0.1 and robot.gravity == 9.81
    problem = build_problem(config)
    genomes = np.random.default_rng(n_joints).uniform(*problem.bounds(), (3, problem.n_genes))
    got = problem.evaluate(genomes).evaluation
    expected = rne.evaluate_rne(problem.trajectories(genomes), problem.task.dt,
                                robot)
    np.testing.assert_allclose(got.work, expected.work, rtol=RTOL)
    np.testing.assert_allclose(got.peak_torque, expected.peak_torque, rtol=RTOL)


@pytest.mark.parametrize("robot, key, words", [
    ({"masses": [], "lengths": []}, "robot.masses", "non-empty"),
    ({"masses": [0.5] * 7, "lengths": [0.2] * 7}, "robot.masses", "1 to 6 links"),
    ({"payload_mass": -0.1}, "robot.payload_mass", ">= 0"),
    ({"gravity": -9.81}, "robot.gravity", ">= 0"),
    ({"inertias": [0.01, -0.01]}, "robot.inertias", ">= 0"),
    ({"com_offsets": [0.1, 0.1, 0.1]}, "robot.com_offsets", "3 values for 2 links"),
    ({"torque_limits": [1.0, 0.0]}, "robot.torque_limits", "positive"),
    ({"joint_limits_deg": [[-90, 90], [45, -45]]}, "robot.joint_limits_deg[1]", "below high"),
    ({"joint_limits_deg": [[-90, 90]]}, "robot.joint_limits_deg", "1 values for 2 links"),
    ({"gravity": "down"}, "robot.gravity", "expected a number"),
])
def test_robot_files_refuse_bad_values_in_one_line_naming_file_key_and_line(
        tmp_path, capsys, robot, key, words):
    """The error comes from the robot file, names it, the robot.* key and its line."""
    data = {"name": "bad", "masses": [0.5, 0.5], "lengths": [0.2, 0.2], **robot}
    robot_path = tmp_path / "arm.yaml"   # one key a line, values in flow style
    robot_path.write_text("".join(f"{key}: {json.dumps(value)}\n" for key, value in data.items()))
    config = arm_config(2)
    config["robot"] = "arm.yaml"
    run = write(tmp_path / "run.yaml", config)
    assert main(["run", str(run), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    (message,) = capsys.readouterr().err.strip().splitlines()
    field = key.removeprefix("robot.").partition("[")[0]
    line = next(i for i, text in enumerate(robot_path.read_text().splitlines(), 1)
                if text.startswith(field))
    assert f"{robot_path}:" in message and f": {key}: " in message, message
    assert f"{robot_path}:{line}:" in message and words in message, message
    with pytest.raises(ConfigError):
        load_robot(robot_path)


def test_a_task_for_another_number_of_links_is_refused(tmp_path):
    data = arm_config(2)
    data["task"]["end_deg"] = [1.0, 2.0, 3.0]
    error = config_error(write(tmp_path / "run.yaml", data))
    assert error.key == "task.end_deg" and "needs 2 angles" in str(error)
    del data["task"]["start_deg"], data["task"]["end_deg"]   # the paper's default task
    error = config_error(write(tmp_path / "run.yaml", data))
    assert error.key == "robot.masses" and "2-link arm" in str(error)


def test_robot_file_keys_reach_the_model(tmp_path):
    path = write(tmp_path / "arm.yaml", {
        "name": "full", "masses": [1.0, 0.5], "lengths": [0.3, 0.2], "com_offsets": [0.1, 0.05],
        "inertias": [0.01, 0.002], "payload_mass": 0.2, "payload_inertia": 1e-4,
        "gravity": 9.81, "joint_limits_deg": [[-90, 90], [0, 180]], "torque_limits": [5, 2]})
    robot = load_robot(path)
    assert robot == Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), name="full",
                          com_offsets=(0.1, 0.05), inertias=(0.01, 0.002), payload_mass=0.2,
                          payload_inertia=1e-4, gravity=9.81,
                          joint_limits=((-np.pi / 2, np.pi / 2), (0.0, np.pi)),
                          torque_limits=(5.0, 2.0))
    assert not robot.is_paper_model


# -- the paper's arm: the closed form, unchanged

def test_paper_robot_file_takes_the_closed_form_and_equals_rne():
    """configs/robots/paper.yaml is the paper's model: the problem evaluates it by the closed
    form (the knots kernel), and recursive Newton-Euler gives the same objectives to 1e-12."""
    robot = load_robot(CONFIGS / "robots" / "paper.yaml")
    assert robot.is_paper_model and robot == Arm.paper()
    config, _ = load_config(CONFIGS / "paper_nsga2.yaml")
    problem = build_problem(config)
    genomes = np.random.default_rng(4).uniform(*problem.bounds(), (16, problem.n_genes))
    closed = problem.evaluate(genomes).evaluation
    q = problem.trajectories(genomes)
    general = rne.evaluate_rne(q, problem.task.dt, robot)
    np.testing.assert_allclose(general.work, closed.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(general.peak_torque, closed.peak_torque, rtol=RTOL, atol=0)
    # Inertias 1e-9 larger leave the paper's model: the problem then goes through RNE, and its
    # objectives move by about that much.
    other = Arm(masses=robot.masses, lengths=robot.lengths,
                  inertias=tuple(i * (1 + 1e-9) for i in robot.inertias))
    assert not other.is_paper_model
    near = Problem(robot=other, task=problem.task, family=problem.family).evaluate(genomes)
    np.testing.assert_allclose(near.evaluation.work, closed.work, rtol=1e-8)


# -- energy measures as objectives

def test_objectives_select_the_measures(tmp_path):
    data = arm_config(2, gravity=9.81)
    data["objectives"] = ["positive_work", "squared_torque"]
    config, _ = load_config(write(tmp_path / "run.yaml", data))
    problem = build_problem(config)
    genomes = np.random.default_rng(5).uniform(*problem.bounds(), (6, problem.n_genes))
    got = problem.evaluate(genomes)
    expected = rne.measures_rne(problem.trajectories(genomes), problem.task.dt,
                                problem.robot)
    feasible = got.feasible
    assert feasible.all()
    np.testing.assert_allclose(got.total("positive_work"), expected.positive_work.sum(1),
                               rtol=RTOL)
    np.testing.assert_allclose(got.total("squared_torque"), expected.squared_torque.sum(1),
                               rtol=RTOL)
    np.testing.assert_allclose(got.evaluation.work, expected.work, rtol=RTOL)  # W still there
    assert (got.first < got.evaluation.total_work).all()      # W+ < W when a drive brakes


def test_objectives_on_an_analytic_family_use_its_quadrature():
    """Absolute work through the measures path equals the family's own evaluation."""
    task = Task(start=(0.0, 1.0), end=(1.0, 0.2), duration=1.0, steps=100)
    family = spline.ViaSpline(via_points=2)
    robot = Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), gravity=9.81)
    plain = Problem(robot=robot, task=task, family=family)
    measured = Problem(robot=robot, task=task, family=family,
                       objectives=("absolute_work", "positive_work"))
    genomes = np.random.default_rng(6).uniform(*plain.bounds(), (5, plain.n_genes))
    for refine in (1, 3):
        expected = plain.evaluate(genomes, refine=refine).evaluation
        got = measured.evaluate(genomes, refine=refine)
        np.testing.assert_allclose(got.evaluation.work, expected.work, rtol=RTOL)
        np.testing.assert_allclose(got.evaluation.peak_torque, expected.peak_torque, rtol=RTOL)
        assert (got.second <= got.first).all()               # W+ <= W


@pytest.mark.parametrize("objectives, extra, words", [
    (["absolute_work", "absolute_work"], {}, "twice"),
    (["peak_torque", "absolute_work"], {}, "first objective"),
    (["joules", "peak_torque"], {}, "unknown objective"),
    (["squared_torque", "peak_torque"], {"hypervolume_reference": None}, "hypervolume_reference"),
    (["absolute_work", "positive_work"], {"name": "cmaes", "evaluations": 100,
                                          "peak_limits": [1.0]}, "peak_limits"),
])
def test_bad_objectives_are_refused(tmp_path, objectives, extra, words):
    data = arm_config(2)
    data["objectives"] = objectives
    if extra.get("name") == "cmaes":
        data["algorithm"] = {"name": "cmaes", "hypervolume_reference": [10.0, 10.0]}
    data["algorithm"].update({k: v for k, v in extra.items() if k != "name"})
    assert words in str(config_error(write(tmp_path / "run.yaml", data)))


# -- joint and torque limits, in every algorithm

LIMITED = {"masses": [1.0, 0.5], "lengths": [0.3, 0.2], "name": "limited",
           "joint_limits_deg": [[-60, 80], [-10, 130]], "torque_limits": [4.0, 10.0]}
BUDGET = [("algorithm.population", 16), ("algorithm.generations", 6),
          ("algorithm.evaluations", 200), ("algorithm.batch_size", 40)]


def test_robot_and_run_torque_limits_combine_to_the_tighter():
    problem = Problem(robot=Arm(masses=(1.0, 1.0), lengths=(1.0, 1.0), torque_limits=(4, 10)),
                      task=Task(start=(0, 0), end=(1, 1), duration=1.0, steps=10),
                      family=None, torque_limit=(10.0, 1.0))
    np.testing.assert_array_equal(problem.torque_limits, [4.0, 1.0])


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_every_algorithm_reports_only_what_respects_the_limits(tmp_path, name):
    """The best and every front point stay within the joint limits at every sample and within
    the tighter of the robot's and the run's torque limits, re-evaluated independently; the
    run met infeasible genomes on the way (so the limits did bite)."""
    data = arm_config(2)
    data["robot"] = LIMITED
    data["task"].update(start_deg=[-30.0, 100.0], end_deg=[60.0, 20.0])
    data["family"]["via_points"] = 2
    data["algorithm"] = {"name": name, "torque_limit": [10.0, 1.0],
                         "hypervolume_reference": [10.0, 10.0]}
    path = write(tmp_path / "run.yaml", data)
    config, _ = load_config(path, shared=BUDGET)
    result = search.run(config, tmp_path / name, progress=False, plots=False)
    # slp steps within its linearised limits (elastic rows): it need not ever evaluate an
    # infeasible genome, and what it reports is checked below like every other algorithm's.
    assert result.convergence["infeasible"].sum() > 0 or ALGORITHMS[name].needs_nodes
    assert result.best_genome is not None and len(result.front_genomes)
    problem = build_problem(config)
    genomes = np.vstack([result.best_genome, result.front_genomes])
    q = problem.trajectories(genomes)
    low, high = np.radians(LIMITED["joint_limits_deg"]).T
    assert ((q >= low) & (q <= high)).all()
    peaks = rne.evaluate_rne(q, problem.task.dt, problem.robot).peak_torque
    assert (peaks <= np.array([4.0, 1.0])).all()
    np.testing.assert_allclose(result.front_objectives[:, 1], peaks[1:].max(axis=1), rtol=RTOL)


def test_joint_limits_of_an_analytic_family():
    """Violation > 0 exactly where the spline leaves the limits on the task's grid."""
    task = Task(start=(0.0, 1.0), end=(1.0, 0.2), duration=1.0, steps=100)
    robot = Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), joint_limits=((-0.1, 1.1), (0.1, 1.2)))
    problem = Problem(robot=robot, task=task, family=spline.ViaSpline(via_points=2))
    genomes = np.random.default_rng(8).uniform(*problem.bounds(), (40, problem.n_genes))
    got = problem.evaluate(genomes)
    q = problem.trajectories(genomes)
    inside = ((q >= [-0.1, 0.1]) & (q <= [1.1, 1.2])).all(axis=(1, 2))
    assert 0 < inside.sum() < len(inside)
    np.testing.assert_array_equal(got.feasible, inside)
    assert (got.violation[~inside] > 0).all() and (got.violation[inside] == 0).all()


# -- the shipped examples

@pytest.mark.parametrize("name", ["two_link_front", "four_link_front", "paper_vertical_front"])
def test_examples_run_with_fronts_figures_and_reports(tmp_path, name):
    config, _ = load_config(CONFIGS / f"{name}.yaml",
                            [("algorithm.population", 20), ("algorithm.generations", 12)])
    out = tmp_path / name
    result = search.run(config, out, progress=False, plots=False)
    draw(out, animate=False, say=None)
    assert len(result.front_objectives) and result.best is not None
    for figure in ("pareto", "convergence", "history_best_work", "stick_best_work"):
        assert (out / "plots" / f"{figure}.png").stat().st_size > 0
    assert "## Front" in (out / "report.md").read_text()
    assert (out / "report.html").stat().st_size > 0
    robot, task = config.robot_model(), config.task_model()
    best = json.loads((out / "best.json").read_text())
    if robot.gravity:
        # No bound in the vertical plane (null, never a number), but W >= |V(end) - V(start)|.
        assert best["work_lower_bound"] is None and best["work_over_bound"] is None
        assert best["total_work"] >= bound.potential_energy_change(robot, task)
    else:
        assert best["total_work"] >= best["work_lower_bound"] > 0
    low_high = robot.joint_limits
    if low_high is not None:
        q = build_problem(config).trajectories(result.best_genome[None])
        assert ((q >= np.array(low_high)[:, 0]) & (q <= np.array(low_high)[:, 1])).all()
    if robot.torque_limits is not None:
        assert (np.array(best["peak_torque"]) <= robot.torque_limits).all()


# -- the bound: d^2 / T^2 in the horizontal plane only, the net work with gravity

def test_the_bound_with_gravity_is_the_net_work(capsys):
    """With gravity d^2 / T^2 does not hold: `search bound` reports W >= |V(end) - V(start)|
    (exit 0), marked as the weaker net-work floor in its JSON and in a note on stderr; the
    d^2 / T^2 bound itself still refuses, and runs write null."""
    vertical = CONFIGS / "paper_vertical_front.yaml"
    assert main(["bound", str(vertical)]) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    # V = g sum_i m_i y_ci by hand: absolute link angles, centres at half of each bar
    masses, lengths, g = np.array([0.1, 0.1, 0.05]), np.array([0.08, 0.07, 0.03]), 9.81

    def potential(q_deg):
        phi = np.radians(np.cumsum(q_deg))
        joints = np.concatenate([[0.0], np.cumsum(lengths * np.sin(phi))[:-1]])
        return g * float(masses @ (joints + lengths / 2 * np.sin(phi)))

    lift = potential([75, 60, 20]) - potential([-60, 100, -20])
    assert lift == pytest.approx(0.2926, abs=1e-4)       # the README's figure
    assert summary["kind"] == bound.NET_WORK_FLOOR == "net_work"
    assert summary["bound_J"] == pytest.approx(lift, rel=1e-12)
    assert summary["potential_energy_change_J"] == pytest.approx(lift, rel=1e-12)
    assert "net work" in summary["note"] and "weaker" in summary["note"]
    assert "distance" not in summary and "path_deg" not in summary
    (note,) = err.strip().splitlines()
    assert "net work" in note and "weaker" in note and f"{lift:.4g} J" in note
    # lowering the arm: the floor is |dV|, positive
    config, _ = load_config(vertical, [("task.start_deg", [75, 60, 20]),
                                       ("task.end_deg", [-60, 100, -20])])
    down = bound.bound_summary(config.robot_model(), config.task_model())
    assert down["bound_J"] == pytest.approx(lift, rel=1e-12)
    assert down["potential_energy_change_J"] == pytest.approx(-lift, rel=1e-12)
    config, _ = load_config(vertical)
    with pytest.raises(bound.BoundNotApplicable):
        bound.work_lower_bound(config.robot_model(), config.task_model())
    assert np.isnan(work_bound(config))


def test_the_bound_command_in_the_horizontal_plane_is_the_geodesic(capsys):
    assert main(["bound", str(CONFIGS / "two_link_front.yaml")]) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    config, _ = load_config(CONFIGS / "two_link_front.yaml")
    assert summary["kind"] == bound.GEODESIC_BOUND == "geodesic" and err == ""
    assert summary["bound_J"] == pytest.approx(work_bound(config), rel=1e-12)
    assert summary["bound_J"] == pytest.approx(summary["distance"] ** 2 / 2.0**2, rel=1e-12)


def test_the_bound_of_one_link_with_a_payload_is_its_inertia_about_the_joint():
    """A constant metric: d = sqrt(I_joint) |dtheta|, I_joint = I_c + m c^2 + m_p l^2 + I_p."""
    robot = Arm(masses=(1.3,), lengths=(0.4,), com_offsets=(0.1,), inertias=(0.02,),
                  payload_mass=0.5, payload_inertia=1e-3)
    task = Task(start=(0.2,), end=(1.4,), duration=2.0, steps=10)
    inertia = 0.02 + 1.3 * 0.1**2 + 0.5 * 0.4**2 + 1e-3
    got = bound.work_lower_bound(robot, task).bound
    assert got == pytest.approx(inertia * 1.2**2 / 2.0**2, rel=1e-9)
