"""The figure registry is open: a figure registered from this module (after import) is drawn by
``search plot``, listed in report.md with its caption and counted as ours by ``--force``; it is
unregistered after its test."""
from pathlib import Path

import pytest

from search import run
from search.cli import main
from search.figures import Figure, register, registry, unregister
from search.figures.batch import batch_convergence_figure, batch_pareto_figure
from search.figures.explorer import explorer_data
from search.figures.run import convergence_figure, pareto_figure
from search.figures.style import new_figure, save
from search.results.files import is_figure_file
from search.results.reader import Group

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_nsga2.yaml"
SMALL = {"task.steps": 2000, "algorithm.population": 8, "algorithm.generations": 2,
         "plots": False}
CAPTION = "The first objective of every point of the front, as bars."


def draw_front_bars(run, out, formats):
    """A bar chart of the first objective of the run's front."""
    fig = new_figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.bar(range(run.front.shape[0]), run.front[:, 0])
    ax.set_ylabel(run.config.objectives[0])
    return save(fig, out, "front_bars", formats)


@pytest.fixture
def front_bars():
    """The toy figure, registered for one test only."""
    yield register(Figure("front_bars", ("run",), draw_front_bars, CAPTION))
    unregister("front_bars")


def test_a_figure_registered_at_run_time_is_drawn_reported_and_ours(tmp_path, front_bars):
    out = tmp_path / "run"
    run(CONFIG, out, progress=False, overrides=SMALL)
    assert main(["plot", str(out), "--no-animation", "--quiet"]) == 0
    bars = out / "plots" / "front_bars.png"
    assert bars.stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert f"![front_bars](plots/front_bars.png)\n\n*{CAPTION}*" in report
    # The shipped figures keep their place before it.
    assert report.index("plots/pareto.png") < report.index("plots/front_bars.png")
    assert is_figure_file("front_bars.png") and not is_figure_file("front_bars.gif")
    # --force counts it as ours: the folder is cleared, not refused.
    run(CONFIG, out, progress=False, force=True, overrides=SMALL)
    assert not bars.exists()


def test_a_registered_figure_refuses_a_clash_and_leaves_nothing_behind():
    """The previous test's figure is gone (its files are the user's again); kinds and file
    names another figure holds are refused."""
    assert "front_bars" not in registry.FIGURES and not is_figure_file("front_bars.png")
    with pytest.raises(ValueError, match="registered already"):
        register(Figure("pareto", ("run",), draw_front_bars, CAPTION))
    with pytest.raises(ValueError, match="name of its own"):
        register(Figure("history_knee", ("run",), draw_front_bars, CAPTION))
    with pytest.raises(ValueError, match="folders"):
        Figure("front_bars", ("runs",), draw_front_bars, CAPTION)
    assert "history_knee" in registry.FIGURES["history"].stems()


def test_the_axes_name_the_chosen_objectives(tmp_path):
    """A run of positive work against peak torque: its front and convergence figures, a batch
    of it and its explorer label their axes with positive work, not the paper's W."""
    result = run(CONFIG, tmp_path / "positive", progress=False,
                 overrides={**SMALL, "objectives": ["positive_work", "peak_torque"]})
    groups = [Group("positive", [result])]
    front = batch_pareto_figure(groups, "batch").axes[0]
    assert front.get_xlabel() == "total positive work W+ (J), log scale"
    assert front.get_ylabel() == "peak torque max$_i$ max$_t$ |Γ$_i$| (Nm), log scale"
    assert pareto_figure(result).axes[0].get_xlabel() == front.get_xlabel()
    assert convergence_figure(result).axes[0].get_ylabel() == "total positive work W+ (J)"
    convergence = batch_convergence_figure(groups, "batch").axes
    assert convergence[0].get_ylabel() == "best total positive work W+ (J)"
    assert convergence[1].get_ylabel() == "hypervolume (J Nm)"
    assert explorer_data(result)["axes"] == {
        "x": "total positive work W+ (J)", "y": "peak torque maxᵢ maxₜ |Γᵢ| (Nm)",
        "convergence": "best total positive work W+ (J)"}
