"""Issue 18, items 13 and 14: batch and run figures people read.

Built from small synthetic folders (the objects ``search.results.reader`` loads, with made-up values of
the shapes the paper's runs give), so each test draws a figure in well under a second.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_hex

from search import figures as plots
from search.results.reader import Group, front_choices

#: The paper's techniques on the vertical arm (configs/paper_vertical_front.yaml): three at the
#: same point, bilinear close by.
VERTICAL = {"a+a-": (0.3204, 0.1771), "cos_var": (0.3201, 0.1770), "linear": (0.3199, 0.1769),
            "bilinear": (0.3040, 0.1680)}
#: On the four-link arm (configs/four_link_front.yaml): linear and bilinear coincide.
FOUR_LINK = {"a+a-": (2.61, 1.10), "cos_var": (1.70, 1.09), "linear": (1.24, 1.38),
             "bilinear": (1.24, 1.38)}
#: On the paper's horizontal arm.
PAPER = {"a+a-": (1.11e-4, 5.67e-5), "cos_var": (7.40e-5, 5.98e-5), "linear": (4.40e-5, 3.91e-4),
         "bilinear": (4.42e-5, 3.77e-4)}


@dataclass(eq=False)
class FakeRun:
    """What the figures read of a ``search.results.reader.Run``."""

    name: str
    algorithm: str
    front: np.ndarray
    convergence: dict
    techniques_at: dict
    bound: float | None
    reference: tuple = (1.25e-4, 4.5e-4)
    seed: int = 1
    constrained: bool = False
    torque_limits: tuple | None = None
    path: Path = field(default=Path("seed-1"))

    @property
    def config(self):
        return SimpleNamespace(name=self.name, seed=self.seed, task="paper", table1=None,
                               objectives=("absolute_work", "peak_torque"),
                               robot=SimpleNamespace(name="paper", joint_limits_deg=None),
                               robot_model=lambda: SimpleNamespace(joint_limits=None,
                                                                   velocity_limits=None))

    @property
    def techniques(self):
        return {n: SimpleNamespace(total_work=w, max_peak=p)
                for n, (w, p) in self.techniques_at.items()}

    @property
    def choices(self):
        return front_choices(self.front)

    @property
    def best(self):
        return {"total_work": float(self.front[:, 0].min())} if self.front.size else {}


def _front(w0: float, w1: float, p0: float, p1: float, n: int, rng) -> np.ndarray:
    """A non-dominated front of n points from (w0, p0) to (w1, p1), jittered, by work."""
    t = np.sort(rng.uniform(0, 1, n))
    work = w0 * (w1 / w0) ** t
    peak = p0 * (p1 / p0) ** (t ** 0.5)
    return np.column_stack([work, peak])


def _convergence(evaluations: float, start: float, end: float, n: int = 30) -> dict:
    x = np.geomspace(16, evaluations, n)
    work = start * (end / start) ** np.linspace(0, 1, n) ** 0.3
    return {"evaluations": x, "best_work": work, "median_work": work * 1.5,
            "hypervolume": 4e-8 * np.linspace(0, 1, n)}


#: The groups of experiments/paper_families.yaml: four CMA-ES configs, one GA, one NSGA-II, with
#: budgets from 1.5e4 to 4e5 evaluations.
FAMILIES = (("paper_cmaes_multisegment", "cmaes", 2e4), ("paper_cmaes_spline", "cmaes", 2e5),
            ("paper_ga_multisegment", "ga", 1.5e4), ("paper_nsga2", "nsga2", 1.5e4),
            ("paper_spline_cmaes", "cmaes", 2e5), ("paper_spline_front", "cmaes", 4e5))


def _families(seeds: int = 3, points: int = 400) -> list[Group]:
    rng = np.random.default_rng(18)
    groups = []
    for i, (name, algorithm, budget) in enumerate(FAMILIES):
        runs = []
        for seed in range(1, seeds + 1):
            w0 = 1.8e-5 * (1 + 0.1 * i) * (1 + 0.02 * seed)
            runs.append(FakeRun(name, algorithm, _front(w0, 6e-5, 2e-3, 3e-5, points, rng),
                                _convergence(budget, 1e-3, w0), PAPER, 1.70e-5, seed=seed,
                                path=Path(f"seed-{seed}")))
        groups.append(Group(name, runs))
    return groups


def _vertical_run() -> FakeRun:
    rng = np.random.default_rng(1)
    return FakeRun("paper_vertical_front", "nsga2", _front(0.295, 0.62, 0.138, 0.133, 150, rng),
                   _convergence(4900, 0.31, 0.295), VERTICAL, None, reference=(0.352, 0.194))


def _four_link_run() -> FakeRun:
    rng = np.random.default_rng(4)
    return FakeRun("four_link_front", "nsga2", _front(1.16, 1.49, 0.998, 0.81, 120, rng),
                   _convergence(3700, 1.42, 1.16), FOUR_LINK, 0.276, reference=(2.87, 1.51))


def _close(fig) -> None:
    plots.plt.close(fig)


def _group_lines(ax, groups) -> dict[str, object]:
    """The labelled line of each group (its legend entry), by group name."""
    out = {}
    for line in ax.get_lines():
        label = str(line.get_label())
        for group in groups:
            if label.startswith(group.name + " "):
                out[group.name] = line
    return out


# ------------------------------------------------------------------------------ item 13


@pytest.mark.parametrize("figure", ["pareto", "convergence", "final"])
def test_every_group_of_a_batch_has_a_colour_of_its_own(figure):
    """Four CMA-ES groups no longer share the algorithm's colour: each group is told apart by
    its colour alone, the same in every batch figure, and the legend names each group."""
    groups = _families(seeds=2, points=40)
    if figure == "final":
        fig = plots.batch_final_figure(groups, "families")
        ax = fig.axes[0]
        colours = {}
        for i, group in enumerate(groups):
            dots = [line for line in ax.get_lines() if np.allclose(
                np.round(np.asarray(line.get_ydata(), dtype=float)), i) and
                line.get_marker() == "o"]
            colours[group.name] = to_hex(dots[0].get_color())
        names = [t.get_text() for t in ax.get_yticklabels()]
    else:
        draw = {"pareto": plots.batch_pareto_figure, "convergence": plots.batch_convergence_figure}
        fig = draw[figure](groups, "families")
        ax = fig.axes[0]
        lines = _group_lines(ax, groups)
        assert set(lines) == {g.name for g in groups}
        colours = {name: to_hex(line.get_color()) for name, line in lines.items()}
        names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(set(colours.values())) == len(groups), colours
    for group in groups:
        assert any(name.startswith(group.name) for name in names), group.name
    # the same colour for a group in each of the batch figures
    reference = {name: to_hex(line.get_color()) for name, line in _group_lines(
        plots.batch_pareto_figure(groups, "families").axes[0], groups).items()}
    assert colours == reference
    plots.plt.close("all")


def test_more_groups_than_colours_still_differ_in_colour_or_line_style():
    groups = _families(seeds=1, points=20) * 2
    groups = [Group(f"{g.name}_{i}", g.runs) for i, g in enumerate(groups)]
    fig = plots.batch_convergence_figure(groups, "twelve")
    lines = _group_lines(fig.axes[0], groups)
    styles = {(to_hex(line.get_color()), str(line.get_linestyle())) for line in lines.values()}
    assert len(lines) == len(styles) == 12
    _close(fig)


def test_batch_convergence_has_a_log_evaluations_axis():
    """Budgets of 1.5e4 and 4e5 evaluations: on a log axis the short runs spread over most of
    the width instead of its leftmost 4%."""
    groups = _families(seeds=2, points=20)
    fig = plots.batch_convergence_figure(groups, "families")
    work, hypervolume = fig.axes[0], fig.axes[1]
    assert work.get_xscale() == hypervolume.get_xscale() == "log"
    assert "log" in hypervolume.get_xlabel()
    fig.canvas.draw()
    low, high = work.get_xlim()
    ga = _group_lines(work, groups)["paper_ga_multisegment"]
    end = np.nanmax(ga.get_xdata())
    assert (np.log(end) - np.log(low)) / (np.log(high) - np.log(low)) > 0.5
    _close(fig)


def test_each_seeds_points_are_small_faint_dots_and_the_groups_median_front_a_line():
    groups = _families(seeds=3, points=400)
    fig = plots.batch_pareto_figure(groups, "families")
    ax = fig.axes[0]
    lines = _group_lines(ax, groups)
    labelled = set(lines.values())
    for group in groups:
        colour = to_hex(lines[group.name].get_color())
        dots = [line for line in ax.get_lines() if line not in labelled
                and to_hex(line.get_color()) == colour
                and line.get_marker() not in ("None", "", None)]
        assert dots, group.name
        count = sum(len(line.get_xdata()) for line in dots)
        assert count == sum(r.front.shape[0] for r in group.runs)
        for line in dots:
            assert line.get_linestyle() == "None", "seed points are joined by a line"
            assert line.get_markersize() <= 3.0
            assert line.get_alpha() is not None and line.get_alpha() <= 0.5
        # the group's own line carries no markers: it is a staircase, not more points
        front = lines[group.name]
        assert front.get_marker() in ("None", "", None)
        assert front.get_linestyle() not in ("None", "")
        from search.figures.batch import median_front
        expected = median_front([r.front for r in group.runs])
        assert np.column_stack([front.get_xdata(), front.get_ydata()]) == pytest.approx(expected)
    _close(fig)


def test_the_median_front_is_what_at_least_half_of_the_fronts_reach():
    from search.figures.batch import median_front
    a = np.array([[1.0, 5.0], [3.0, 2.0]])
    b = np.array([[2.0, 4.0], [4.0, 1.0]])
    c = np.array([[1.5, 6.0], [5.0, 0.5]])
    assert median_front([a, b, c]) == pytest.approx(
        np.array([[1.5, 6.0], [2.0, 5.0], [3.0, 4.0], [4.0, 2.0], [5.0, 1.0]]))
    # one front: its non-dominated points; an empty front is left out
    d = np.array([[1.0, 3.0], [2.0, 4.0], [3.0, 1.0]])
    assert median_front([d, np.empty((0, 2))]) == pytest.approx(np.array([[1.0, 3.0],
                                                                           [3.0, 1.0]]))
    assert median_front([]).shape == (0, 2)


# ------------------------------------------------------------------------------ item 14


def _texts_apart(fig, ax) -> None:
    fig.canvas.draw()
    texts = [t for t in ax.texts if t.get_visible() and t.get_text().strip()]
    boxes = [t.get_window_extent() for t in texts]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (texts[i].get_text(), texts[j].get_text())


@pytest.mark.parametrize("kind", ["run", "batch"])
def test_technique_names_never_print_over_each_other(kind):
    """On the vertical arm three techniques share a point: no two texts of the axes overlap,
    and the legend names each technique once, with its values."""
    if kind == "run":
        fig = plots.pareto_figure(_vertical_run())
    else:
        groups = _families(seeds=1, points=30)
        for group in groups:
            for run in group.runs:
                run.techniques_at = VERTICAL
        fig = plots.batch_pareto_figure(groups, "vertical")
    ax = fig.axes[0]
    _texts_apart(fig, ax)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for name, (work, peak) in VERTICAL.items():
        entries = [text for text in legend if text.split(" ")[0] == name]
        assert len(entries) == 1, (name, legend)
        assert f"{work:.3g}" in entries[0] and f"{peak:.3g}" in entries[0]
    _close(fig)


def _tick_labels(axis) -> list[str]:
    """The non-empty major tick labels shown within the axis limits (of a drawn figure)."""
    low, high = sorted(axis.get_view_interval())
    span = high - low
    return [tick.label1.get_text() for tick in axis.get_major_ticks()
            if tick.label1.get_visible() and tick.label1.get_text().strip()
            and low - 1e-9 * span <= tick.get_loc() <= high + 1e-9 * span]


def _assert_readable_ticks(ax, name) -> None:
    """Each axis of ``ax`` (for a shared axis: the panel that labels it) shows 3 labels."""
    for axis, shared in ((ax.xaxis, ax.get_shared_x_axes()), (ax.yaxis, ax.get_shared_y_axes())):
        siblings = [a for a in shared.get_siblings(ax) if a.axison]
        labels = max((_tick_labels(getattr(a, f"{axis.axis_name}axis")) for a in siblings),
                     key=len)
        assert len(labels) >= 3, (name, axis.axis_name, labels)
        assert len(set(labels)) == len(labels), (name, axis.axis_name, labels)


def _limited_run() -> FakeRun:
    run = _four_link_run()
    run.constrained = True
    run.torque_limits = (1.0, 0.6, 0.3, 0.1)
    run.convergence["infeasible"] = np.zeros(run.convergence["evaluations"].size)
    return run


def _log_work_run() -> FakeRun:
    rng = np.random.default_rng(2)
    return FakeRun("paper_cmaes_spline", "cmaes", _front(1.9e-5, 5e-5, 2e-3, 4e-5, 50, rng),
                   _convergence(2e5, 2.2e-3, 1.9e-5), PAPER, 1.70e-5)


FIGURES = {
    "four-link pareto": lambda: plots.pareto_figure(_four_link_run()),
    "vertical pareto": lambda: plots.pareto_figure(_vertical_run()),
    "log-work convergence": lambda: plots.convergence_figure(_log_work_run()),
    "constrained convergence": lambda: plots.convergence_figure(_limited_run()),
    "batch pareto": lambda: plots.batch_pareto_figure(_families(2, 40), "families"),
    "batch convergence": lambda: plots.batch_convergence_figure(_families(2, 20), "families"),
}


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_every_numeric_axis_shows_at_least_three_tick_labels(name):
    """A steep short front (the four-link arm's peak torques span 0.8-1.0 Nm) or a log axis of
    two decades showed one or two labels; every numeric axis of a run or batch figure now shows
    at least three, each different."""
    fig = FIGURES[name]()
    fig.canvas.draw()
    for ax in fig.axes:
        if ax.axison:
            _assert_readable_ticks(ax, name)
    _close(fig)


def test_the_final_works_axis_shows_at_least_three_tick_labels():
    groups = _families(seeds=2, points=10)
    for group in groups:                             # final works within a factor of 1.3
        for run in group.runs:
            run.techniques_at = {n: (4.5e-5, p) for n, (_, p) in PAPER.items()}
            run.bound = 3.8e-5
    fig = plots.batch_final_figure(groups, "families")
    fig.canvas.draw()
    labels = _tick_labels(fig.axes[0].xaxis)
    assert len(labels) >= 3 and len(set(labels)) == len(labels), labels
    _close(fig)


def test_log_tick_labels_share_one_style_on_an_axis():
    """Evaluations from 16 to 4e5: 1e2, 1e3, 1e4, 1e5, never 1000 beside 1e4."""
    fig = plots.batch_convergence_figure(_families(2, 20), "families")
    fig.canvas.draw()
    labels = _tick_labels(fig.axes[1].xaxis)
    assert {"1e2", "1e3", "1e4", "1e5"} <= set(labels), labels
    assert all(re.fullmatch(r"[1-9]e-?[0-9]+", label) for label in labels), labels
    _close(fig)
