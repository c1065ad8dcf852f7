"""Search algorithms: quality thresholds on the paper's task, reproducibility, containment."""
import json
import random
import subprocess
import sys

import numpy as np
import pytest

from search.runs.batch import run_batch
from search.config import load_config, load_experiment
from search.config.build import technique_objectives
from search.results.files import read_csv
from search.runs.runner import run as run_config

from conftest import ROOT


# A coarse grid for speed; the blend gene then starts at 10 of its steps (0.4 s).
FAST = [("task.steps", 500), ("plots", False)]
SEARCHED_BLEND = [("family.blend_bounds", [0.4, 10.0])]


def run(config_name, tmp_path, overrides=(), seed=None):
    config, resolved = load_config(ROOT / "configs" / config_name, FAST + list(overrides),
                                   seed=seed)
    result = run_config(config, tmp_path / config.name, progress=False)
    return config, result.path, result.summary


def test_ga_finds_less_work_than_every_paper_technique(tmp_path):
    """A short GA over 3 via points beats the paper's best (linear, 4.40e-5 J here) by over 10%."""
    config, out, summary = run("paper_ga_multisegment.yaml", tmp_path,
                               [("algorithm.generations", 40)] + SEARCHED_BLEND)
    best_paper = min(w for w, _ in technique_objectives(config).values())
    assert summary["best_work"] < 0.9 * best_paper
    best = json.loads((out / "best.json").read_text())
    assert abs(best["fine_grid"]["relative_difference"]) < 0.01
    rows = read_csv(out / "convergence.csv")
    assert len(rows) == 41
    works = [float(r["best_work"]) for r in rows]
    assert all(b <= a for a, b in zip(works, works[1:])), "elitism keeps the best"


def test_nsga2_front_weakly_dominates_the_four_techniques(tmp_path):
    """Each Table 1 technique has a front point with no more work and no higher peak torque."""
    config, out, _ = run("paper_nsga2.yaml", tmp_path,
                         [("algorithm.generations", 60)] + SEARCHED_BLEND)
    front = np.array([[float(r["work"]), float(r["peak_torque"])]
                      for r in read_csv(out / "pareto.csv")])
    for name, (work, peak) in technique_objectives(config).items():
        assert ((front[:, 0] <= work) & (front[:, 1] <= peak)).any(), name


def test_random_search_logs_batches_and_stays_in_bounds(tmp_path):
    """Random bilinear draws in [0, 1] (the paper's eq. 9): 20 per row, genes within bounds."""
    _, out, summary = run("paper_random_bilinear.yaml", tmp_path,
                          [("algorithm.evaluations", 200)])
    rows = read_csv(out / "convergence.csv")
    assert [int(r["evaluations"]) for r in rows] == list(range(20, 201, 20))
    pareto = read_csv(out / "pareto.csv")
    genes = np.array([[float(r[k]) for k in r if k.startswith("via")] for r in pareto])
    assert genes.min() >= 0 and genes.max() <= 1
    assert summary["evaluations"] == 200


def test_best_json_agrees_with_search_evaluate(tmp_path):
    """`search evaluate` on best_trajectory.csv gives back best.json's figures."""
    _, out, _ = run("paper_ga_multisegment.yaml", tmp_path,
                    [("algorithm.generations", 3)] + SEARCHED_BLEND)
    result = subprocess.run([sys.executable, "-m", "search", "evaluate",
                             str(out / "best_trajectory.csv")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    printed = json.loads(result.stdout)
    best = json.loads((out / "best.json").read_text())
    assert printed["W"] == pytest.approx(best["total_work"], rel=1e-9)
    assert printed["max_G1"] == pytest.approx(best["peak_torque"][0], rel=1e-9)


def test_same_seed_same_files_and_global_random_untouched(tmp_path):
    """Two runs of one seed write identical files (timing aside); Python's random is not used."""
    random.seed(12345)
    before = random.getstate()
    outputs = []
    for attempt in ("a", "b"):
        _, out, _ = run("paper_nsga2.yaml", tmp_path / attempt,
                        [("algorithm.generations", 3)] + SEARCHED_BLEND)
        outputs.append(out)
    assert random.getstate() == before
    for name in ("pareto.csv", "best.json"):
        assert (outputs[0] / name).read_text() == (outputs[1] / name).read_text()
    assert _without_time(outputs[0]) == _without_time(outputs[1])
    _, other, _ = run("paper_nsga2.yaml", tmp_path / "c",
                      [("algorithm.generations", 3)] + SEARCHED_BLEND, seed=7)
    assert (other / "pareto.csv").read_text() != (outputs[0] / "pareto.csv").read_text()


def _without_time(run_dir):
    return [{k: v for k, v in row.items() if k != "wall_time"}
            for row in read_csv(run_dir / "convergence.csv")]


def test_batch_results_do_not_depend_on_the_number_of_jobs(tmp_path):
    """The smoke experiment run with 1 and with 2 workers writes the same files."""
    experiment = load_experiment(ROOT / "experiments" / "smoke.yaml")
    one = run_batch(experiment, tmp_path / "one", jobs=1, progress=False)
    two = run_batch(experiment, tmp_path / "two", jobs=2, progress=False)
    assert len(one) == len(two) == 6
    for run_one in (tmp_path / "one").glob("*/seed-*"):
        run_two = tmp_path / "two" / run_one.relative_to(tmp_path / "one")
        for name in ("pareto.csv", "best.json"):
            assert (run_one / name).read_text() == (run_two / name).read_text()
        assert _without_time(run_one) == _without_time(run_two)
    summary = read_csv(tmp_path / "one" / "summary.csv")
    assert {row["config"] for row in summary} == {
        "paper_random_bilinear", "paper_ga_multisegment", "paper_nsga2"}
