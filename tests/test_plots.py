"""Figures and reports: drawn from the saved files alone, for runs, Table 1 runs and batches."""
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from search import figures as plots
from search.results import reader as rundir
from search.problem.problem import Problem
from search.figures.draw import draw, plot_solution
from search.runs.batch import run_batch
from search.config import load_config, load_experiment
from search.runs.runner import run as run_config

from conftest import ROOT


#: Tiny budgets on the configs' own 2000-step grid (their blend bounds are valid on it).
TINY = [("plots", False), ("algorithm.population", 12), ("algorithm.generations", 2)]
SAVED = ("config.yaml", "manifest.json", "convergence.csv", "pareto.csv", "best.json")
PNG = b"\x89PNG\r\n\x1a\n"


def _search(config_name, out, overrides=()):
    config, _ = load_config(ROOT / "configs" / config_name, TINY + list(overrides))
    run_config(config, out, progress=False)
    return out


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A small NSGA-II run, a Table 1 run and a 2-config x 2-seed batch, without figures."""
    root = tmp_path_factory.mktemp("results")
    nsga2 = _search("paper_nsga2.yaml", root / "nsga2")
    config, _ = load_config(ROOT / "configs" / "paper_table1.yaml",
                            [("task.steps", 400), ("plots", False)])
    run_config(config, root / "table1", progress=False)
    experiment_file = root / "tiny.yaml"
    experiment_file.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs" / "paper_random_bilinear.yaml"),
                    str(ROOT / "configs" / "paper_nsga2.yaml")],
        "seeds": [1, 2],
        "overrides": {"plots": [False], "algorithm.population": [12],
                      "algorithm.generations": [2], "algorithm.evaluations": [40]}}))
    run_batch(load_experiment(experiment_file), root / "batch", jobs=1, progress=False)
    return {"run": nsga2, "table1": root / "table1", "batch": root / "batch"}


def _check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG, path
    assert len(data) > 1024, path


def _stems(paths):
    return {p.stem for p in paths if p.parent.name == "plots"}


def _check_report(directory: Path) -> str:
    text = (directory / "report.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert links, "the report embeds its figures"
    for link in links:
        assert not Path(link).is_absolute()
        assert (directory / link).is_file(), link
    for figure in (directory / "plots").glob("*.png"):
        assert f"plots/{figure.name}" in text, figure.name
    return text


def test_drawing_a_run_writes_every_figure_and_a_report(results):
    """A search run: convergence, front, histories, stick figure, comparison and a small GIF."""
    paths = draw(results["run"], say=None)
    stems = _stems(paths)
    assert {"convergence", "pareto", "history_best_work", "stick_best_work",
            "compare_techniques", "motion_best_work"} <= stems
    for path in paths:
        assert path.exists()
        if path.suffix == ".png":
            _check_png(path)
    gif = results["run"] / "plots" / "motion_best_work.gif"
    assert gif.read_bytes()[:6] == b"GIF89a" and 1024 < gif.stat().st_size < 1_000_000
    assert paths[-2:] == [results["run"] / "report.md", results["run"] / "report.html"]
    text = _check_report(results["run"])
    assert "Best solution" in text and "W / W(linear)" in text


def test_draw_detects_table1_and_batch_directories(results):
    """draw finds the Table 1 figures and the batch's figures, each with its report."""
    assert rundir.kind_of(results["table1"]) == rundir.TABLE1
    assert rundir.kind_of(results["batch"]) == rundir.BATCH
    assert rundir.kind_of(results["run"]) == rundir.RUN
    table1 = _stems(draw(results["table1"], say=None))
    assert {"table1_bars", "compare_techniques", "stick_linear"} <= table1
    assert {f"history_{plots.slug(t)}" for t in ("a+a-", "cos_var", "linear", "bilinear")} <= table1
    batch = _stems(draw(results["batch"], animate=False, say=None))
    assert {"batch_convergence", "batch_final", "batch_pareto", "history_best_work",
            "stick_best_work"} <= batch
    for kind in ("table1", "batch"):
        for png in (results[kind] / "plots").glob("*.png"):
            _check_png(png)
    assert "misprint" in _check_report(results["table1"])
    text = _check_report(results["batch"])
    assert "paper_nsga2" in text and "seed" in text


def test_replotting_needs_only_the_saved_files(results, tmp_path, monkeypatch):
    """With only config, manifest, convergence, front and best left, no search is re-run: the
    only genomes evaluated are the saved ones (for their per-joint objectives)."""
    def refuse(*args, **kwargs):
        raise AssertionError("a figure must not re-run the search")

    run = tmp_path / "run"
    shutil.copytree(results["run"], run)
    for path in run.iterdir():
        if path.name not in SAVED:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    batch = tmp_path / "batch"
    shutil.copytree(results["batch"], batch)
    for path in batch.glob("*/seed-*/*"):
        if path.name not in SAVED:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    shutil.rmtree(batch / "plots", ignore_errors=True)
    (batch / "summary.csv").unlink()     # still a batch: its <group>/seed-<s>/ runs say so
    saved = set()
    for saved_run in [rundir.load_run(run), *rundir.load_batch(batch).runs]:
        saved |= {tuple(genome) for genome in saved_run.front_genes}
        saved.add(tuple(saved_run.best_genome))
    evaluate = Problem.evaluate

    def saved_only(self, genomes, refine=1):
        if not {tuple(genome) for genome in np.atleast_2d(genomes)} <= saved:
            raise AssertionError("a figure must not evaluate other genomes than the saved ones")
        return evaluate(self, genomes, refine)

    monkeypatch.setattr("search.runs.runner.run_search", refuse)
    monkeypatch.setattr(Problem, "evaluate", saved_only)
    paths = draw(run, animate=False, say=None)
    assert {"convergence", "pareto", "history_best_work"} <= _stems(paths)
    for path in paths:
        if path.suffix == ".png":
            _check_png(path)
    _check_report(run)
    assert "batch_pareto" in _stems(draw(batch, animate=False, say=None))


def test_other_formats_and_chosen_solutions(results, tmp_path):
    """PDF and SVG on request; any front point or paper technique can be drawn; bad input fails."""
    paths = plot_solution(results["run"], "linear", formats=("pdf", "svg"), stick=False)
    assert sorted(p.name for p in paths) == ["history_linear.pdf", "history_linear.svg",
                                             "report.md"]
    assert "plots/history_linear.svg" in (results["run"] / "report.md").read_text()
    for path in paths[:-1]:
        head = path.read_bytes()[:200]
        assert head.startswith(b"%PDF") or b"<svg" in head or b"<?xml" in head
    run = rundir.load_run(results["run"])
    lowest = plots.run_solution(run, "lowest_peak")
    assert lowest.peak == pytest.approx(run.front[:, 1].min(), rel=1e-9)
    assert plots.run_solution(run, "best_work").work == pytest.approx(run.best["total_work"],
                                                                       rel=1e-9)
    with pytest.raises(rundir.ResultsDirError, match="format"):
        draw(results["run"], formats=("jpg",))
    with pytest.raises(rundir.ResultsDirError, match="solution"):
        plot_solution(results["run"], "fastest")
    with pytest.raises(rundir.ResultsDirError, match="not a results directory"):
        draw(tmp_path)


def test_a_run_without_feasible_solutions_still_plots(tmp_path):
    """Under an unreachable torque limit: convergence and techniques only, and a report saying so."""
    run = _search("paper_ga_multisegment.yaml", tmp_path / "limited",
                  [("algorithm.torque_limit", [1e-9, 1e-9, 1e-9])])
    stems = _stems(draw(run, animate=False, say=None))
    assert "pareto" in stems and "history_best_work" not in stems
    assert "no feasible genome" in _check_report(run).lower()


def test_knee_is_the_point_farthest_from_the_extremes_line():
    front = [[0.0, 1.0], [0.2, 0.2], [0.5, 0.1], [1.0, 0.0]]
    assert rundir.knee_index(front) == 1
    assert rundir.knee_index(front[:2]) is None


def test_plot_command_draws_a_chosen_solution(results, tmp_path, capsys):
    """`search plot RUN --solution lowest_peak` writes that solution's figures; bad input exits 2."""
    from search import cli

    run = tmp_path / "run"
    shutil.copytree(results["run"], run)
    assert cli.main(["plot", str(run), "--solution", "lowest_peak", "--no-animation"]) == 0
    _check_png(run / "plots" / "history_lowest_peak.png")
    _check_png(run / "plots" / "stick_lowest_peak.png")
    assert cli.main(["plot", str(run), "--solution", "nonsense"]) == 2
    assert "unknown solution" in capsys.readouterr().err


@pytest.mark.parametrize("config_name", ["paper_spline_cmaes.yaml", "paper_cmaes_spline.yaml"])
def test_runs_of_the_analytic_families_draw_their_figures_and_reports(tmp_path, config_name):
    """The dense and spline families have no blend windows nor via knots of the blended kind:
    their figures, report.md (reached angles) and report.html are drawn all the same."""
    from search.cli import main
    out = tmp_path / "run"
    assert main(["run", str(ROOT / "configs" / config_name), "--out", str(out), "--set",
                 "algorithm.evaluations=64", "--no-plots", "--quiet"]) == 0
    assert main(["plot", str(out), "--no-animation", "--quiet"]) == 0
    assert {"convergence", "pareto", "history_best_work"} <= {p.stem for p in (out / "plots").iterdir()}
    assert "lowest reached" in (out / "report.md").read_text()
    assert (out / "report.html").stat().st_size > 0
