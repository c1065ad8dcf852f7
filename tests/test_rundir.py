"""The results-folder model (search.results.reader): each file read once, techniques computed once, and
what the figures, report.md and report.html are drawn from."""
import builtins
import io
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from search.results import reader as rundir
from search.runs.batch import run_batch
from search.config import load_config, load_experiment
from search.figures.draw import draw
from search.runs.runner import run as run_config

from conftest import ROOT

TINY = [("plots", False), ("algorithm.population", 12), ("algorithm.generations", 2)]


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A tiny NSGA-II run, a Table 1 run and a batch of 2 runs, without figures."""
    root = tmp_path_factory.mktemp("rundir")
    config, _ = load_config(ROOT / "configs" / "paper_nsga2.yaml", TINY)
    run_config(config, root / "run", progress=False)
    config, _ = load_config(ROOT / "configs" / "paper_table1.yaml",
                            [("task.steps", 400), ("plots", False)])
    run_config(config, root / "table1", progress=False)
    experiment = root / "tiny.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs" / "paper_nsga2.yaml")], "seeds": [1, 2],
        "overrides": {"plots": [False], "algorithm.population": [12],
                      "algorithm.generations": [2]}}))
    run_batch(load_experiment(experiment), root / "batch", jobs=1, progress=False)
    return {"run": root / "run", "table1": root / "table1", "batch": root / "batch"}


def _reads_during(folder: Path, action) -> Counter:
    """How many times each file under ``folder`` is opened for reading while ``action`` runs."""
    reads: Counter = Counter()
    root = folder.resolve()
    real_open = io.open

    def counting_open(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, Path)) and not set(mode) & set("wax+"):
            path = Path(file).resolve()
            if root in path.parents:
                reads[path.relative_to(root).as_posix()] += 1
        return real_open(file, mode, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(io, "open", counting_open)        # what pathlib's read_text calls
        patch.setattr(builtins, "open", counting_open)
        action()
    return reads


@pytest.mark.parametrize("kind", ["run", "table1", "batch"])
def test_drawing_a_folder_reads_each_saved_file_once(folders, kind):
    """outputs.draw loads the folder once and hands the same object to the figures, report.md
    and report.html: none of them opens a file the model already read."""
    folder = folders[kind]
    reads = _reads_during(folder, lambda: draw(folder, animate=False, say=None))
    assert reads, "the folder's files are read"
    expected = {"run": {"convergence.csv", "pareto.csv", "best.json", "manifest.json"},
                "table1": {"table1.csv", "table1.md"},
                "batch": {"summary.md"} | {f"paper_nsga2/seed-{s}/{name}" for s in (1, 2)
                                           for name in ("convergence.csv", "pareto.csv",
                                                        "best.json", "manifest.json")}}[kind]
    assert expected <= set(reads)
    for name, count in reads.items():
        assert count == 1, f"{name} read {count} times"


def test_the_techniques_are_computed_once_per_folder(folders, monkeypatch):
    """The paper's four techniques: one computation for a run's figures, report and explorer,
    and one for a whole batch (its techniques are those of its first run's task)."""
    import search.results.motions
    calls = []
    real = search.trajectories.paper_table.reference_trajectories

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(search.results.motions, "reference_trajectories", counting)
    draw(folders["run"], animate=False, say=None)
    assert len(calls) == 1
    calls.clear()
    draw(folders["batch"], animate=False, say=None)
    assert len(calls) == 1


def test_a_run_reads_back_what_the_run_wrote(folders):
    """Front sorted by work, genes in the family's order, non-finite convergence cells NaN."""
    run = rundir.load_run(folders["run"])
    assert run.kind == rundir.RUN and run.algorithm == "nsga2"
    assert np.all(np.diff(run.front[:, 0]) >= 0)
    assert run.front_genes.shape == (run.front.shape[0], len(run.problem.gene_names))
    assert run.best_genome.tolist() == [run.best["genes"][n] for n in run.problem.gene_names]
    assert run.convergence["evaluations"].tolist() == [12.0, 24.0, 36.0]   # generation 0, 1, 2
    assert run.motion("best_work").total_work == pytest.approx(run.best["total_work"],
                                                              rel=1e-9)
    assert run.motion("best_work") is run.motion("best_work"), "computed once"
    rows = [{"best_work": "inf"}, {"best_work": ""}, {"best_work": "nan"}, {"best_work": "2.5"}]
    assert np.isnan(rundir._floats(rows, "best_work")[:3]).all()
    assert rundir._floats(rows, "best_work")[3] == 2.5


def test_the_techniques_blend_windows_are_the_papers(folders):
    """Linear: blends of b at both ends; bilinear: a third centred on T/2; none for a+a- and
    cos_var (decoded from the via-point family each technique is)."""
    table1 = rundir.load_table1(folders["table1"])
    b, duration = table1.config.table1.blend_duration, table1.config.task.duration
    blends = {name: motion.blends for name, motion in table1.techniques.items()}
    assert blends["a+a-"] == () and blends["cos_var"] == ()
    assert np.array(blends["linear"]) == pytest.approx(np.array(
        [(0.0, b), (duration - b, duration)]), abs=1e-12)
    assert np.array(blends["bilinear"]) == pytest.approx(np.array(
        [(0.0, b), (duration / 2 - b / 2, duration / 2 + b / 2), (duration - b, duration)]),
        abs=1e-12)


def test_constraints_are_what_the_config_asks_for():
    """A torque limit (the algorithm's or the robot's) or joint limits: constrained; else not.
    The tighter of two torque limits applies."""
    plain, _ = load_config(ROOT / "configs" / "paper_nsga2.yaml")
    limited, _ = load_config(ROOT / "configs" / "paper_nsga2_torque_limit.yaml")
    assert not rundir.constrained(plain) and rundir.torque_limits(plain) is None
    assert rundir.constrained(limited)
    assert rundir.torque_limits(limited) == (5.0e-5, 2.2e-5, 3.0e-6)
    both, _ = load_config(ROOT / "configs" / "paper_nsga2_torque_limit.yaml",
                          [("algorithm.torque_limit", [1.0e-5, 1.0, 1.0])])
    assert rundir.torque_limits(both) == (1.0e-5, 2.2e-5, 3.0e-6)
    joints, _ = load_config(ROOT / "configs" / "paper_nsga2.yaml",
                            [("robot.joint_limits_deg", [[-180, 180]] * 3)])
    assert rundir.constrained(joints) and rundir.torque_limits(joints) is None


# ------------------------------------------------------------------------------ the figure registry


def test_every_file_the_registry_can_produce_is_ours_for_results():
    """results.files.is_figure_file decides which files of a plots/ folder are ours (--force
    clears them, anything else is the user's): every figure file the registry can write is."""
    from search.figures import registry
    from search.results.files import FIGURE_SUFFIXES, is_figure_file
    names = registry.file_names(formats=[s.lstrip(".") for s in FIGURE_SUFFIXES])
    assert "history_accel_decel.svg" in names and "motion_knee.gif" in names
    assert "motion_knee.png" not in names and "convergence.gif" not in names
    for name in names:
        assert is_figure_file(name), name


def _candidate_names():
    """Names a plots/ folder might hold: the registry's, and near misses of them."""
    from search.figures import registry
    from search.results.files import FIGURE_SUFFIXES
    words = list(registry.FIGURES)
    names = list(registry.NAMES) + ["solution", "a+a-", "best", "trajectory"]
    return [f"{word}{tail}{suffix}" for word in words for suffix in sorted(FIGURE_SUFFIXES)
            for tail in ["", *(f"_{name}" for name in names)]]


def test_results_figure_name_matches_nothing_the_registry_cannot_produce():
    from search.figures import registry
    from search.results.files import is_figure_file
    wrong = [name for name in _candidate_names()
             if is_figure_file(name) != registry.known_file(name)]
    assert not wrong, wrong[:8]


def test_each_registered_figure_owns_its_drawing_and_the_folders_that_hold_it():
    from search.figures import registry
    assert list(registry.FIGURES)[:3] == ["table1_bars", "batch_convergence", "batch_final"]
    for figure in registry.FIGURES.values():
        assert callable(figure.draw)
        assert set(figure.folders) <= {rundir.RUN, rundir.TABLE1, rundir.BATCH}
    assert registry.stem("history", "a+a-") == "history_accel_decel"
    with pytest.raises(ValueError, match="registry"):
        registry.stem("history", "fastest")
    with pytest.raises(ValueError, match="registry"):
        registry.stem("scatter")


@pytest.mark.parametrize("kind", ["run", "table1", "batch"])
def test_every_file_drawn_into_plots_is_a_registered_figure_of_its_folder(folders, kind,
                                                                          tmp_path):
    """What draw writes into plots/ is what the registry lists for that kind of folder, and
    report.md captions each one with the registry's caption."""
    import shutil
    from search.figures import registry
    folder = tmp_path / kind
    shutil.copytree(folders[kind], folder)
    draw(folder, formats=("png", "svg"), say=None)
    files = sorted(p.name for p in (folder / "plots").iterdir())
    assert files
    text = (folder / "report.md").read_text()
    for name in files:
        assert registry.known_file(name), name
        figure, _ = registry.parse(Path(name).stem)
        assert kind in figure.folders, name
        assert registry.caption(Path(name).stem, kind) in text, name


# ------------------------------------------------------------------------------ infeasible genomes


@pytest.fixture(scope="module")
def limited(tmp_path_factory):
    """configs/paper_nsga2_torque_limit.yaml, cut short: most early genomes are infeasible."""
    out = tmp_path_factory.mktemp("limited") / "run"
    config, _ = load_config(ROOT / "configs" / "paper_nsga2_torque_limit.yaml", TINY)
    run_config(config, out, progress=False)
    return out


def _infeasible_axes(fig):
    return [ax for ax in fig.axes if ax.get_ylabel().startswith("infeasible")]


def test_the_convergence_figure_shows_infeasible_genomes_only_with_constraints(folders, limited):
    """A run with a torque limit: a panel of convergence.csv's infeasible counts, titled with
    the limits; a run without constraints: none, although its log has the column too."""
    import matplotlib.pyplot as plt
    from search.figures import convergence_figure
    run = rundir.load_run(limited)
    counts = run.convergence["infeasible"]
    assert counts.max() > 0, "the tiny run has infeasible genomes"
    fig = convergence_figure(run)
    panels = _infeasible_axes(fig)
    assert len(panels) == 1 and panels[0] is fig.axes[-1]
    line = panels[0].get_lines()[0]
    assert line.get_xdata().tolist() == run.convergence["evaluations"].tolist()
    assert line.get_ydata().tolist() == counts.tolist()
    assert "torque limits 5e-05, 2.2e-05, 3e-06 Nm" in panels[0].get_title()
    plt.close(fig)
    plain = rundir.load_run(folders["run"])
    assert "infeasible" in plain.convergence and not plain.constrained
    fig = convergence_figure(plain)
    assert not _infeasible_axes(fig)
    plt.close(fig)


def test_the_report_caption_says_when_infeasible_genomes_are_shown(folders, limited, tmp_path):
    import shutil
    from search.figures.report import write_report
    from search.figures import draw_run
    note = "the number of infeasible genomes of each generation"
    for source, constrained in ((limited, True), (folders["run"], False)):
        folder = tmp_path / ("limited" if constrained else "plain")
        shutil.copytree(source, folder)
        run = rundir.load_run(folder)
        draw_run(run, animate=False, say=None)
        caption = next(line for line in write_report(run).read_text().splitlines()
                       if line.startswith("*Convergence"))
        assert (note in caption) is constrained
