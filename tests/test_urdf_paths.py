"""Issue 21, item 4: a URDF arm (the UR5 of configs/robots, to tool0, with gravity and the file's
limits) through every path of the project: every registered family and every algorithm by
`search run`, whose files re-evaluate; checkpoints; batches with 1 and 2 joblib workers and on
Dask; `search evaluate` of a 6-joint CSV and `search bound`, against pinocchio; the run's time
histories against pinocchio's rnea.

One arm throughout (each distinct SpatialArm compiles its kernel; arms that differ only in
limits or name share the generated module and numba's disk cache), tasks of 2 s on 200 steps,
budgets of a few generations.
"""
from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pin = pytest.importorskip("pinocchio")

from search.algorithms import ALGORITHMS  # noqa: E402
from search.cli import main  # noqa: E402
from search.config import load_config, load_experiment  # noqa: E402
from search.config.build import build_problem, technique_objectives  # noqa: E402
from search.dynamics import spatial_kernels  # noqa: E402
from search.dynamics.spatial import SpatialArm  # noqa: E402
from search.dynamics.task import Task  # noqa: E402
from search.results.files import read_csv  # noqa: E402
from search.runs import runner  # noqa: E402
from search.runs.batch import run_batch  # noqa: E402
from search.trajectories import techniques  # noqa: E402
from search.trajectories.registry import FAMILIES  # noqa: E402
from search.trajectories.via_points import MultiSegment  # noqa: E402

from conftest import cli, read_history_csv, rows_without_time  # noqa: E402
from spatial_robots import UR5, pinocchio_model  # noqa: E402

ROBOT = {"urdf": "robots/ur5.urdf", "tip_link": "tool0", "gravity": [0.0, 0.0, -9.81]}
#: Shoulder and elbow move against gravity, the wrist turns, in 2 s.
TASK = {"start_deg": [0, -90, 90, -90, -90, 0], "end_deg": [60, -70, 70, -80, -90, 30],
        "duration": 2.0, "steps": 200}
FAMILY_SECTIONS = {
    "multisegment": {"name": "multisegment", "via_points": 1, "blend_fractions": [0.1, 0.5]},
    "bilinear": {"name": "bilinear"},
    "spline": {"name": "spline", "via_points": 2},
    "dense": {"name": "dense", "knots": 6},
}
ALGORITHM_SECTIONS = {
    "ga": {"name": "ga", "population": 8, "generations": 3},
    "nsga2": {"name": "nsga2", "population": 8, "generations": 3},
    "de": {"name": "de", "population": 8, "generations": 3},
    "random": {"name": "random", "evaluations": 24, "batch_size": 8},
    "cmaes": {"name": "cmaes", "evaluations": 48, "population": 8},
    "cmaes_peak_limits": {"name": "cmaes", "evaluations": 64, "population": 8,
                          "peak_limits": [0.9, 0.7]},
    "slp": {"name": "slp", "evaluations": 120, "front_points": 1, "stage_steps": 2},
}
#: slp over every family would cost a minute: the via-point and the dense family stand for the
#: two kinds (sampled paths, exact states).
CASES = [(family, algorithm) for family in FAMILY_SECTIONS for algorithm in ALGORITHM_SECTIONS
         if algorithm != "slp" or family in ("bilinear", "dense")]
RTOL = 1e-12


def write_config(folder: Path, family_case: str, algorithm_case: str, **sections) -> Path:
    """A UR5 run config in ``folder`` (the URDF named relative to it, in robots/): the cases'
    family and algorithm sections, ``sections`` replacing any."""
    robot = dict(ROBOT)
    if algorithm_case == "slp":   # slp does not model velocity limits (the loader says so)
        robot["velocity_limits"] = False
    data = {"name": f"ur5_{family_case}_{algorithm_case}", "robot": robot, "task": dict(TASK),
            "family": FAMILY_SECTIONS[family_case],
            "algorithm": ALGORITHM_SECTIONS[algorithm_case], "plots": False, **sections}
    path = folder / f"{family_case}_{algorithm_case}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A folder with robots/ur5.urdf (a copy of configs/robots'), its arm's kernel ready."""
    root = tmp_path_factory.mktemp("urdf_paths")
    (root / "robots").mkdir()
    (root / "robots" / "ur5.urdf").write_bytes(UR5.read_bytes())
    config, _ = load_config(write_config(root, "multisegment", "ga"))
    spatial_kernels.prepare(config.robot_model())
    return root


@pytest.fixture(scope="module")
def oracle():
    """pinocchio's UR5 (gravity (0, 0, -9.81), as the config's) and its data."""
    model = pinocchio_model(UR5)
    model.gravity.linear = np.array(ROBOT["gravity"])
    return model, model.createData()


def rnea(oracle, q, qd, qdd) -> np.ndarray:
    """pinocchio's torques (S, J) of states (S, J)."""
    model, data = oracle
    return np.array([pin.rnea(model, data, *state) for state in zip(q, qd, qdd)])


def crba(oracle, q) -> np.ndarray:
    """pinocchio's mass matrix (J, J) at q (J,) (its upper triangle, mirrored)."""
    matrix = pin.crba(*oracle, q)
    return np.triu(matrix) + np.triu(matrix, 1).T


def test_every_family_and_algorithm_is_covered():
    """A family or algorithm registered later fails here until it is added to the cases."""
    assert set(FAMILY_SECTIONS) == set(FAMILIES)
    assert {section["name"] for section in ALGORITHM_SECTIONS.values()} == set(ALGORITHMS)
    assert {family for family, _ in CASES} == set(FAMILIES)
    assert {ALGORITHM_SECTIONS[name]["name"] for _, name in CASES} == set(ALGORITHMS)


def reevaluate(out: Path):
    """The problem of the run's saved config.yaml (its URDF path absolute) and its files."""
    config, _ = load_config(out / "config.yaml")
    assert Path(config.robot.urdf).is_absolute() and Path(config.robot.urdf).exists()
    problem = build_problem(config, threads=1)
    assert isinstance(problem.robot, SpatialArm) and problem.robot.n_joints == 6
    return config, problem


@pytest.mark.parametrize("family, algorithm", CASES)
def test_search_run_writes_files_that_reevaluate(folder, oracle, family, algorithm):
    """`search run` of the UR5: every front point of pareto.csv and best.json's genome give
    back their W and peak through search.problem (from the saved config), best.json's fine grid
    is the problem's 10x finer evaluation and within 2% of it, the log ends at the best, and
    (GA) the time histories have 6 joints' columns whose torques are pinocchio's."""
    out = folder / "runs" / f"{family}_{algorithm}"
    status = main(["run", str(write_config(folder, family, algorithm)), "--out", str(out),
                   "--quiet", "--no-plots"])
    assert status == 0
    config, problem = reevaluate(out)
    names = problem.gene_names
    pareto = read_csv(out / "pareto.csv")
    assert pareto and list(pareto[0])[2:] == list(names)
    genomes = np.array([[float(row[name]) for name in names] for row in pareto])
    objectives = problem.evaluate(genomes)
    assert objectives.feasible.all()
    np.testing.assert_allclose(objectives.evaluation.total_work,
                               [float(row["work"]) for row in pareto], rtol=RTOL)
    np.testing.assert_allclose(objectives.evaluation.max_peak_torque,
                               [float(row["peak_torque"]) for row in pareto], rtol=RTOL)
    works = genomes[np.argsort(objectives.evaluation.total_work)]
    assert all(np.diff([float(row["work"]) for row in pareto]) >= 0), "by increasing work"

    best = json.loads((out / "best.json").read_text())
    genome = np.array([best["genes"][name] for name in names])
    np.testing.assert_array_equal(genome, works[0])
    again = problem.evaluate(genome[None])
    assert len(best["work"]) == len(best["peak_torque"]) == 6
    np.testing.assert_allclose(again.evaluation.work[0], best["work"], rtol=RTOL)
    np.testing.assert_allclose(again.evaluation.peak_torque[0], best["peak_torque"], rtol=RTOL)
    assert best["total_work"] == pytest.approx(float(again.evaluation.total_work[0]), rel=RTOL)
    fine = problem.evaluate(genome[None], refine=10).evaluation
    assert best["fine_grid"]["steps"] == 10 * TASK["steps"]
    assert best["fine_grid"]["total_work"] == pytest.approx(float(fine.total_work[0]), rel=RTOL)
    assert abs(best["fine_grid"]["relative_difference"]) < 0.02

    log = read_csv(out / "convergence.csv")
    assert float(log[-1]["best_work"]) == pytest.approx(best["total_work"], rel=RTOL)
    assert float(log[-1]["lowest_peak_torque"]) == pytest.approx(
        min(float(row["peak_torque"]) for row in pareto), rel=RTOL)
    assert int(log[-1]["evaluations"]) == best["evaluations"]
    # Gravity: no motion does less than the net work |V(end) - V(start)|.
    model, data = oracle
    start, end = np.radians(TASK["start_deg"]), np.radians(TASK["end_deg"])
    net = abs(pin.computePotentialEnergy(model, data, end)
              - pin.computePotentialEnergy(model, data, start))
    assert float(objectives.evaluation.total_work.min()) >= net

    if algorithm == "ga":
        check_history(out / "history_best_work.csv", oracle, best, problem)


def check_history(path: Path, oracle, best: dict, problem) -> None:
    """The best solution's history: 6 joints' columns from t = 0 to T, torques = pinocchio's
    rnea of its own angles, speeds and accelerations, power = torque x speed, and W the sum of
    |power| dt (via-point families: all rows but the two at rest after the differences end)."""
    history = read_history_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert len(header) == 1 + 5 * 6 and header[0] == "t [s]"
    assert {key: value.shape[1] for key, value in history.items() if key != "t"} == dict.fromkeys(
        ("q", "qd", "qdd", "torque", "power"), 6)
    t = history["t"]
    assert t[0] == 0 and t[-1] == pytest.approx(TASK["duration"])
    rows = np.linspace(0, t.size - 1, 7).round().astype(int)
    got = history["torque"][rows]
    expected = rnea(oracle, history["q"][rows], history["qd"][rows], history["qdd"][rows])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_allclose(history["power"], history["torque"] * history["qd"], rtol=1e-12,
                               atol=1e-12)
    dt = TASK["duration"] / TASK["steps"]
    if isinstance(problem.family, MultiSegment):
        work = np.abs(history["power"][:-2]).sum(axis=0) * dt
        np.testing.assert_allclose(work, best["work"], rtol=1e-9, atol=1e-12)
    else:   # exact states on the task's grid against the family's quadrature
        work = np.abs(history["power"]).sum() * dt
        assert work == pytest.approx(best["total_work"], rel=0.02)


def test_paper_techniques_on_the_ur5(folder, oracle):
    """The four techniques (the default hypervolume reference and the reports' marks) take the
    UR5's 6 joints: their W and peak are pinocchio's with the paper's forward differences; the
    table1 job, which prints the paper's 3-joint columns, is refused in one line."""
    config, _ = load_config(write_config(folder, "multisegment", "ga"))
    task = Task(start=tuple(np.radians(TASK["start_deg"])), end=tuple(np.radians(TASK["end_deg"])),
                duration=TASK["duration"], steps=TASK["steps"])
    got = technique_objectives(config)
    blend = config.table1.blend_duration
    midpoint = np.radians(config.table1.bilinear_midpoint_deg)
    paths = {"a+a-": techniques.accel_decel(task), "cos_var": techniques.cos_var(task),
             "linear": techniques.linear(task, blend),
             "bilinear": techniques.bilinear(task, midpoint, blend)}
    assert set(got) == set(paths)
    for name, q in paths.items():
        work, peak = forward_difference_objectives(oracle, q[0], task.dt)
        assert got[name][0] == pytest.approx(work.sum(), rel=1e-10), name
        assert got[name][1] == pytest.approx(peak.max(), rel=1e-10), name
    path = write_config(folder, "multisegment", "ga", job="table1")
    data = yaml.safe_load(path.read_text())
    for key in ("family", "algorithm"):
        del data[key]
    path.write_text(yaml.safe_dump(data))
    assert main(["run", str(path), "--out", str(folder / "table1"), "--quiet"]) == 2
    assert not (folder / "table1").exists()


def forward_difference_objectives(oracle, q: np.ndarray, dt: float):
    """Per-joint W and peak torque (J,) of angles q (N + 1, J) by the paper's forward
    differences (torques at k = 0..N-2) and pinocchio's rnea."""
    qd = np.diff(q, axis=0) / dt
    qdd = np.diff(qd, axis=0) / dt
    torques = rnea(oracle, q[:-2], qd[:-1], qdd)
    return (np.abs(torques * qd[:-1]).sum(axis=0) * dt, np.abs(torques).max(axis=0))


def test_search_evaluate_of_a_six_joint_csv_against_pinocchio(folder, oracle, capsys):
    """`search evaluate` of a 6-joint trajectory CSV with --robot a robot YAML naming the URDF
    (relative to itself): W_i and max_G_i are pinocchio's by forward differences; --history
    writes 6 joints' columns whose torques are pinocchio's."""
    robots = folder / "robots"
    (robots / "ur5.yaml").write_text("urdf: ur5.urdf\ntip_link: tool0\n"
                                     "gravity: [0.0, 0.0, -9.81]\n")
    steps, duration = 150, 1.5
    t = np.linspace(0, duration, steps + 1)
    start, end = np.radians(TASK["start_deg"]), np.radians(TASK["end_deg"])
    shape = 0.5 - 0.5 * np.cos(np.pi * t / duration)
    q = start + shape[:, None] * (end - start) + 0.2 * np.sin(np.pi * t / duration)[:, None]
    trajectory = folder / "trajectory.csv"
    trajectory.write_text("t," + ",".join(f"theta{i + 1}" for i in range(6)) + "\n" + "".join(
        ",".join(repr(float(v)) for v in (time, *angles)) + "\n" for time, angles in zip(t, q)))
    history = folder / "evaluated_history.csv"
    status, out, err = cli(capsys, "evaluate", trajectory, "--robot", robots / "ur5.yaml",
                           "--history", history)
    assert status == 0, err
    printed = json.loads(out)
    dt = duration / steps
    work, peak = forward_difference_objectives(oracle, q, dt)
    np.testing.assert_allclose([printed[f"W{i + 1}"] for i in range(6)], work, rtol=1e-9)
    np.testing.assert_allclose([printed[f"max_G{i + 1}"] for i in range(6)], peak, rtol=1e-9)
    assert printed["W"] == pytest.approx(work.sum(), rel=1e-9) and printed["samples"] == steps + 1
    written = read_history_csv(history)
    assert written["torque"].shape == (steps + 1, 6)
    rows = [0, 40, 100, steps - 2]
    np.testing.assert_allclose(written["torque"][rows],
                               rnea(oracle, written["q"][rows], written["qd"][rows],
                                    written["qdd"][rows]), rtol=1e-9, atol=1e-9)


def test_search_bound_with_and_without_gravity(folder, oracle, capsys):
    """With gravity `search bound` is the net work |V(end) - V(start)| (pinocchio's potential
    energies); without, d^2 / T^2 with d at most the straight line's length in pinocchio's mass
    matrix (crba), and the printed straight-line bound is that length's."""
    model, data = oracle
    start, end = np.radians(TASK["start_deg"]), np.radians(TASK["end_deg"])
    status, out, _ = cli(capsys, "bound", write_config(folder, "multisegment", "ga"))
    assert status == 0
    printed = json.loads(out)
    change = (pin.computePotentialEnergy(model, data, end)
              - pin.computePotentialEnergy(model, data, start))
    assert printed["kind"] == "net_work"
    assert printed["potential_energy_change_J"] == pytest.approx(change, rel=1e-10)
    assert printed["bound_J"] == pytest.approx(abs(change), rel=1e-10)
    # The geodesic's metric, by the compiled kernel, is pinocchio's mass matrix (gravity's
    # torques taken out).
    config, _ = load_config(write_config(folder, "multisegment", "ga"))
    postures = np.random.default_rng(5).uniform(-np.pi, np.pi, (4, 6))
    np.testing.assert_allclose(spatial_kernels.mass_matrix_fused(postures, config.robot_model()),
                               [crba(oracle, q) for q in postures], rtol=1e-9,
                               atol=1e-12)

    path = write_config(folder, "multisegment", "ga")
    data_yaml = yaml.safe_load(path.read_text())
    data_yaml["robot"]["gravity"] = [0.0, 0.0, 0.0]
    path = folder / "no_gravity.yaml"
    path.write_text(yaml.safe_dump(data_yaml))
    status, out, _ = cli(capsys, "bound", path)
    assert status == 0
    printed = json.loads(out)
    assert printed["kind"] == "geodesic" and printed["converged"]
    assert printed["bound_J"] == pytest.approx(printed["distance"] ** 2 / TASK["duration"] ** 2,
                                               rel=1e-12)
    segments = 2000
    s = (np.arange(segments) + 0.5) / segments
    step = (end - start) / segments
    length = sum(np.sqrt(step @ crba(oracle, start + x * (end - start)) @ step)
                 for x in s)
    assert printed["straight_line_bound_J"] == pytest.approx(
        length ** 2 / TASK["duration"] ** 2, rel=1e-3)
    assert printed["distance"] <= length * (1 + 1e-9)
    assert printed["distance"] > 0.5 * length


def stop_at_generation(monkeypatch, generation: int) -> None:
    """SIGTERM this process after the run's ``generation``-th generation: the run stops as a
    user's signal stops it (a checkpoint, exit 130)."""
    calls = {"n": 0}
    original = runner.one_generation

    def one_generation(*args):
        original(*args)
        calls["n"] += 1
        if calls["n"] == generation:
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(runner, "one_generation", one_generation)


@pytest.mark.parametrize("family, algorithm, sections", [
    ("multisegment", "ga", {"algorithm": {"name": "ga", "population": 8, "generations": 12,
                                          "checkpoint_every": 1000}}),
    ("dense", "cmaes", {"algorithm": {"name": "cmaes", "population": 8, "evaluations": 160,
                                      "restarts": 1}}),
])
def test_a_stopped_run_resumes_to_the_files_of_one_never_stopped(folder, monkeypatch, family,
                                                                  algorithm, sections):
    """Stopped after 5 generations and resumed, from another working folder and from the saved
    config.yaml (whose URDF path is absolute): the files of an uninterrupted run, bit for bit."""
    if sys.platform == "win32":
        pytest.skip("signals")
    path = write_config(folder, family, algorithm, **sections)
    reference, stopped = folder / "resume" / f"{family}_reference", folder / "resume" / family
    arguments = ["--quiet", "--no-plots"]
    assert main(["run", str(path), "--out", str(reference), *arguments]) == 0
    with monkeypatch.context() as patch:
        stop_at_generation(patch, 5)
        assert main(["run", str(path), "--out", str(stopped), *arguments]) == 130
    assert (stopped / "checkpoint.json").exists() and not (stopped / "best.json").exists()
    elsewhere = folder / "elsewhere"
    elsewhere.mkdir(exist_ok=True)
    monkeypatch.chdir(elsewhere)
    saved = stopped / "config.yaml"
    assert yaml.safe_load(saved.read_text())["robot"]["urdf"] == str(
        (folder / "robots" / "ur5.urdf").resolve())
    assert main(["run", str(saved), "--out", str(stopped), "--resume", *arguments]) == 0
    for name in ("pareto.csv", "best.json", "best_trajectory.csv", "history_best_work.csv"):
        assert (stopped / name).read_bytes() == (reference / name).read_bytes(), name
    assert rows_without_time(stopped / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")


def same_batch(one: Path, two: Path) -> None:
    """Every run's result files byte for byte, the logs but their wall times, the summaries."""
    runs = sorted(path.relative_to(one) for path in one.glob("*/seed-*"))
    assert len(runs) == 2 and runs == sorted(path.relative_to(two) for path in two.glob("*/seed-*"))
    for run in runs:
        for name in ("pareto.csv", "best.json", "best_trajectory.csv", "history_best_work.csv"):
            assert (one / run / name).read_bytes() == (two / run / name).read_bytes(), run / name
        assert rows_without_time(one / run / "convergence.csv") == rows_without_time(
            two / run / "convergence.csv")
    for name in ("summary.csv", "runs.csv"):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name


@pytest.fixture(scope="module")
def experiment(folder):
    """The UR5 GA config x seeds 1 and 2, and the batch of it with one joblib job."""
    config = write_config(folder, "multisegment", "ga")
    path = folder / "batch.yaml"
    path.write_text(yaml.safe_dump({"name": "ur5", "configs": [config.name], "seeds": [1, 2]}))
    experiment = load_experiment(path)
    one = folder / "batch_one"
    summaries = run_batch(experiment, one, jobs=1, progress=False)
    assert [s["status"] for s in summaries] == ["completed"] * 2
    assert (one / "ur5_multisegment_ga" / "seed-1" / "best.json").read_bytes() != (
        one / "ur5_multisegment_ga" / "seed-2" / "best.json").read_bytes()
    return experiment, one


def test_a_batch_with_two_workers_writes_the_files_of_one(experiment, folder):
    """Two joblib worker processes (each loads the arm's kernel from the disk cache)."""
    experiment, one = experiment
    two = folder / "batch_two"
    summaries = run_batch(experiment, two, jobs=2, progress=False)
    assert [s["status"] for s in summaries] == ["completed"] * 2
    same_batch(one, two)


def test_a_batch_on_dask_writes_the_files_of_a_local_one(experiment, folder):
    pytest.importorskip("distributed")
    experiment, one = experiment
    out = folder / "batch_dask"
    summaries = run_batch(experiment, out, jobs=2, progress=False, backend="dask")
    assert [s["status"] for s in summaries] == ["completed"] * 2
    same_batch(one, out)


def test_a_first_compile_is_announced_and_quiet_is_quiet(folder, tmp_path, monkeypatch):
    """The kernel is cached once compiled (in this process, or on disk for later ones) and not
    in a fresh cache folder; `search run` says it is compiling the arm's dynamics before a first
    compile (seconds otherwise silent), and says nothing with --quiet or once cached."""
    import dataclasses

    config, _ = load_config(write_config(folder, "multisegment", "ga"))
    arm = config.robot_model()
    assert spatial_kernels.kernel_cached(arm)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr("numba.config.CACHE_DIR", "")
    fresh = dataclasses.replace(arm, name="fresh")   # not compiled in this process yet
    assert not spatial_kernels.kernel_cached(fresh)
    assert list(tmp_path.glob("search/spatial_kernels/spatial_*.py")), "written, not compiled"
    spoken = []
    monkeypatch.setattr("search.figures.style.say_stderr", spoken.append)
    runner._prepare_dynamics(arm, progress=True)
    assert spoken == []
    monkeypatch.setattr(spatial_kernels, "kernel_cached", lambda arm: False)
    runner._prepare_dynamics(arm, progress=False)
    assert spoken == []
    runner._prepare_dynamics(arm, progress=True)
    assert spoken == ["compiling the dynamics of ur5 (first use, ~10 s)..."]
    # A batch compiles each arm once before its workers start (they load it from the cache):
    # two runs of one config, one message; none without progress.
    from search.runs.batch import BatchRun, _prepare_kernels
    path = str(write_config(folder, "multisegment", "ga"))
    runs = [BatchRun(path, (), seed, str(tmp_path / f"seed-{seed}"), f"seed {seed}", "ur5")
            for seed in (1, 2)]
    _prepare_kernels(runs, progress=False)
    _prepare_kernels(runs, progress=True)
    assert spoken == ["compiling the dynamics of ur5 (first use, ~10 s)..."] * 2
