"""Numerical faults are contained; batches resume; results are never silently replaced."""
import json

import numpy as np
import pytest

from deap import creator
from search.algorithms import ALGORITHMS
from search.algorithms.deap_setup import make_individuals, set_fitness
from search.runs.batch import run_batch
from search.config import load_config, load_experiment
from search.trajectories.via_points import MultiSegment
from search.results.folder import ResultsExistError, RunDirectory
from search.results.files import read_csv
from search.problem.archive import Archive
from search.config.build import build_problem
from search.runs.runner import one_generation

from conftest import ROOT


@pytest.fixture(scope="module")
def nsga2_config():
    config, _ = load_config(ROOT / "configs/paper_nsga2.yaml",
                            [("task.steps", 400), ("family.blend_bounds", [0.5, 10.0])])
    return config


def test_non_finite_genomes_are_infeasible_and_lose(nsga2_config):
    """A genome giving NaN torques gets an infinite violation and objectives that lose every
    comparison (+inf, never NaN), and is counted, not raised."""
    problem = build_problem(nsga2_config)
    genomes = np.tile(problem.family.straight_line_genome(3), (3, 1))
    genomes[1, 0] = np.nan
    genomes[2, 2] = np.inf
    objectives = problem.evaluate(genomes)
    assert objectives.feasible.tolist() == [True, False, False]
    assert np.isinf(objectives.violation[1:]).all()
    assert np.isposinf(objectives.first[1:]).all() and np.isposinf(objectives.second[1:]).all()
    assert objectives.first[0] < 1e-3


def test_torque_limit_violation_orders_infeasible_genomes(nsga2_config):
    """Under a torque limit the objectives stay as computed, the violation is the excess, and
    Deb's rules (the GA's fitness) rank feasible genomes by W first, then the others by
    violation."""
    problem = build_problem(nsga2_config)
    low, high = problem.bounds()
    genomes = np.random.default_rng(0).uniform(low, high, size=(50, low.size))
    free = problem.evaluate(genomes).evaluation
    limit = tuple(np.median(free.peak_torque, axis=0))
    limited = type(problem)(problem.robot, problem.task, problem.family, limit).evaluate(genomes)
    excess = np.maximum(free.peak_torque - np.array(limit), 0).sum(axis=1)
    np.testing.assert_allclose(limited.violation, excess)
    np.testing.assert_array_equal(limited.first, free.total_work)   # nothing folded in
    infeasible = ~limited.feasible
    assert infeasible.any() and limited.feasible.any()
    individuals = make_individuals(genomes, creator.WorkIndividual)
    set_fitness(individuals, limited.first[:, None], limited.violation)
    ranked = sorted(range(len(individuals)), key=lambda i: individuals[i].fitness, reverse=True)
    feasible_first = np.flatnonzero(limited.feasible)
    expected = (feasible_first[np.argsort(limited.first[feasible_first])].tolist()
                + np.flatnonzero(infeasible)[np.argsort(excess[infeasible])].tolist())
    assert ranked == expected


def test_a_run_goes_on_when_some_genomes_fail(nsga2_config, monkeypatch):
    """Infeasible genomes in a generation are logged in the `infeasible` column; the run ends."""
    original = MultiSegment.knots

    def every_seventh_fails(self, genomes, task):
        times, values, blend = original(self, genomes, task)
        values = values.copy()
        values[::7, 1] = np.nan
        return times, values, blend

    monkeypatch.setattr(MultiSegment, "knots", every_seventh_fails)
    problem = build_problem(nsga2_config)
    algorithm = ALGORITHMS["nsga2"](*problem.bounds(), nsga2_config.algorithm, 1)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    for _ in range(4):
        one_generation(algorithm, problem, archive)
    assert archive.log_row(algorithm.generation, 0.0)["infeasible"] > 0
    assert np.isfinite(archive.best_work)


def test_existing_directory_is_refused_without_a_flag(tmp_path):
    """A non-empty directory is refused without --resume or --force; --force replaces only a
    results directory (one with a manifest), and then nothing of the old run is left."""
    other = tmp_path / "other"
    other.mkdir()
    (other / "thesis.tex").write_text("x\n")
    for force in (False, True):
        with pytest.raises(ResultsExistError):
            RunDirectory(other, force=force)
    assert (other / "thesis.tex").exists()
    run = tmp_path / "run"
    with RunDirectory(run) as run_dir:
        run_dir.start({"seed": 1}, 1)
    (run / "checkpoint.json").write_text("{}")
    with pytest.raises(ResultsExistError):
        RunDirectory(run)
    with RunDirectory(run, resume=True):
        pass
    assert (run / "checkpoint.json").exists()
    with RunDirectory(run, force=True):
        pass
    assert [p.name for p in run.iterdir()] == [".lock"]


def test_resume_with_another_config_is_refused(tmp_path):
    """--resume checks the config against the run's saved one: a changed key is named, exit 2."""
    from search import cli
    out = tmp_path / "run"
    base = ["run", str(ROOT / "configs/paper_ga_multisegment.yaml"), "--out", str(out),
            "--set", "algorithm.generations=3", "--no-plots", "--quiet"]
    assert cli.main(base) == 0
    assert cli.main(base + ["--resume", "--seed", "7"]) == 2
    assert cli.main(base + ["--resume", "--set", "algorithm.population=60"]) == 2
    assert cli.main(base + ["--resume"]) == 0   # the same config: complete already, fine


def test_reproduce_force_refuses_a_folder_holding_foreign_files(tmp_path, monkeypatch):
    """`search reproduce --force` replaces only a reproduce folder of ours, and refuses one that
    holds a file it did not write (the file is kept)."""
    from search.runs import reproduce
    out = tmp_path / "paper"
    with RunDirectory(out, kind="reproduce") as folder:
        folder.start(None, None)
    (out / "table1").mkdir()
    (out / "mine.txt").write_text("keep me\n")
    with pytest.raises(ResultsExistError, match="mine.txt"):
        reproduce.reproduce(out, force=True, progress=False)
    with pytest.raises(ResultsExistError, match="results exist"):
        reproduce.reproduce(out, force=False, progress=False)
    assert (out / "mine.txt").read_text() == "keep me\n" and (out / "table1").is_dir()


def test_batch_resume_skips_finished_and_finishes_unfinished(tmp_path):
    """`search batch --resume` keeps finished runs as they are and completes the rest."""
    experiment = load_experiment(ROOT / "experiments/smoke.yaml")
    out = tmp_path / "batch"
    first = run_batch(experiment, out, jobs=1, progress=False)
    runs = sorted(out.glob("*/seed-*"))
    finished, unfinished = runs[0], runs[-1]
    stamp = (finished / "best.json").stat().st_mtime_ns
    manifest = json.loads((unfinished / "manifest.json").read_text())
    manifest["status"], manifest["completed"] = "running", False
    (unfinished / "manifest.json").write_text(json.dumps(manifest))
    (unfinished / "best.json").unlink()
    with pytest.raises(ResultsExistError):
        run_batch(experiment, out, jobs=1, progress=False)
    second = run_batch(experiment, out, jobs=1, resume=True, progress=False)
    assert (finished / "best.json").stat().st_mtime_ns == stamp
    assert (unfinished / "best.json").exists()
    assert json.loads((unfinished / "manifest.json").read_text())["completed"]
    assert [r["best_work"] for r in first] == [r["best_work"] for r in second]
    assert len(read_csv(out / "summary.csv")) == 3


def test_two_configs_with_one_name_are_refused_in_an_experiment(tmp_path):
    """Runs are grouped by config name: two configs named alike would share run directories."""
    from search.config import ConfigError
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        text = (ROOT / "configs/paper_random_bilinear.yaml").read_text()
        text = text.replace("robot: robots/paper.yaml",
                            f"robot: {ROOT / 'configs/robots/paper.yaml'}")
        (tmp_path / folder / "run.yaml").write_text(text)
    experiment = tmp_path / "exp.yaml"
    experiment.write_text("configs: [a/run.yaml, b/run.yaml]\nseeds: [1]\n")
    with pytest.raises(ConfigError, match="configs\\[1\\].*named 'run'"):
        load_experiment(experiment)


def test_an_operator_without_probability_keeps_its_default_rate(tmp_path):
    """`crossover: {name: sbx}` means SBX at the default rate (0.9), not a GA that never mates."""
    from search.algorithms.deap_setup import rates
    config, _ = load_config(ROOT / "configs/paper_ga_multisegment.yaml",
                            [("algorithm.crossover", {"name": "sbx"}),
                             ("algorithm.mutation", {"name": "polynomial"})])
    assert rates(config.algorithm) == (0.9, 1.0)
    problem = build_problem(config)
    algorithm = ALGORITHMS["ga"](*problem.bounds(), config.algorithm, 1)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    one_generation(algorithm, problem, archive)
    one_generation(algorithm, problem, archive)
    assert archive.evaluations > 1.5 * config.algorithm.population


@pytest.mark.parametrize("config, budget, small, large", [
    ("paper_ga_multisegment.yaml", "algorithm.generations", 6, 12),
    ("paper_random_bilinear.yaml", "algorithm.evaluations", 100, 220),
])
def test_a_finished_run_extended_equals_one_with_the_larger_budget(tmp_path, config, budget,
                                                                   small, large):
    """`--resume --set BUDGET=larger` continues a finished run from its last generation; the
    files equal those of a run given the larger budget from the start. A smaller budget, or any
    other key, is refused."""
    from search import cli
    base = ["run", str(ROOT / "configs" / config), "--set", "task.steps=400", "--no-plots",
            "--quiet"]
    if "ga" in config:
        base += ["--set", "family.blend_bounds=[0.5, 10.0]"]
    out, reference = tmp_path / "extended", tmp_path / "reference"
    assert cli.main(base + ["--out", str(out), "--set", f"{budget}={small}"]) == 0
    assert cli.main(base + ["--out", str(out), "--set", f"{budget}={large}", "--resume"]) == 0
    assert cli.main(base + ["--out", str(reference), "--set", f"{budget}={large}"]) == 0
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    without_time = [[row[c] for c in row if c != "wall_time"]
                    for row in read_csv(out / "convergence.csv")]
    assert without_time == [[row[c] for c in row if c != "wall_time"]
                            for row in read_csv(reference / "convergence.csv")]
    assert cli.main(base + ["--out", str(out), "--set", f"{budget}={small}", "--resume"]) == 2
    assert cli.main(base + ["--out", str(out), "--set", f"{budget}={large}", "--seed", "9",
                            "--resume"]) == 2
