"""Figures of a batch: convergence, final works and fronts per group (config), and the motion of
its lowest-work run.

``draw_batch`` writes ``batch_convergence``, ``batch_final``, ``batch_pareto``, and
``history_best_work``, ``stick_best_work``, ``motion_best_work.gif`` of the batch's lowest-work
run. A batch's hypervolumes are drawn only when all its runs measure them from the same
reference point (else the panel is replaced by a note naming the references).

Each group has a colour of its own (``style.GROUP_COLORS``) in every batch figure; evaluations
are on a log axis; a group's front is its median front across seeds, drawn over its seeds'
points.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.lines import Line2D

from search.dynamics.measures import OBJECTIVES
from search.problem.pareto import non_dominated_2d
from search.results.reader import Group, ResultsDirError, knee_index
from search.figures.marks import (draw_levels, hypervolume_unit, label_levels, level_handles, mark_bound, mark_choice, mark_techniques, pareto_axes, ratio_text, reference_levels)
from search.results.files import figure_name
from search.figures.style import (BOUND_COLOR, GROUP_COLORS, STYLE, TECHNIQUE_DASHES, Say, group_style, log_axis, log_if_spans, new_figure, num, plt, save, sci, technique_color, tell, wrap)
from search.figures.trajectory import technique_objectives

__all__ = ["MixedReferencesError", "batch_references", "check_references", "median_front",
           "batch_convergence_figure", "plot_batch_convergence", "batch_final_figure",
           "plot_batch_final",
           "batch_pareto_figure", "plot_batch_pareto"]


class MixedReferencesError(ResultsDirError):
    """A batch whose runs measure hypervolume from different reference points."""


def _group_styles(groups: list[Group]) -> dict[str, tuple[str, str]]:
    """(colour, line style) per group: its own colour (``GROUP_COLORS`` in turn), the line
    style changing only once the colours repeat."""
    return {group.name: group_style(i) for i, group in enumerate(groups)}


def _step_values(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Value of the last logged row at or before each grid point (NaN before the first)."""
    index = np.searchsorted(x, grid, side="right") - 1
    values = np.where(index >= 0, y[np.clip(index, 0, None)], np.nan)
    return values


def _band(group: Group, column: str):
    series = [(r.convergence["evaluations"], r.convergence[column]) for r in group.runs
              if r.convergence and column in r.convergence]
    if not series:
        return None
    start = max(x[0] for x, _ in series)
    end = min(x[-1] for x, _ in series)
    grid = np.unique(np.concatenate([x for x, _ in series]))
    grid = grid[(grid >= start) & (grid <= end)]
    if grid.size == 0:
        return None
    stacked = np.array([_step_values(x, y, grid) for x, y in series])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # columns where no run has a value
        q1, median, q3 = np.nanpercentile(stacked, [25, 50, 75], axis=0)
    return grid, median, q1, q3, len(series)


def _techniques_of(groups: list[Group]) -> tuple[dict[str, tuple[float, float]], str]:
    """The techniques' objectives on the first group's task, and a note when tasks differ."""
    first = groups[0].runs[0].config
    key = lambda c: (c.robot, c.task, c.table1)  # noqa: E731
    differ = any(key(r.config) != key(first) for g in groups for r in g.runs)
    techniques = technique_objectives(groups[0].runs[0])
    return techniques, (f" (techniques on {groups[0].name}'s task)" if differ else "")


def batch_references(groups: list[Group]) -> dict[tuple[float, float], list[str]]:
    """The hypervolume reference points of a batch's runs: point -> the runs (``group/seed-s``)
    that measured from it. One key: the batch's hypervolumes compare."""
    out: dict[tuple[float, float], list[str]] = {}
    for group in groups:
        for run in group.runs:
            out.setdefault(run.reference, []).append(f"{group.name}/{run.path.name}")
    return out


def _references_text(references: dict[tuple[float, float], list[str]]) -> str:
    parts = []
    for point, runs in references.items():
        groups = sorted({name.rpartition("/")[0] for name in runs})
        parts.append(f"({num(point[0])} J, {num(point[1])} Nm) for {', '.join(groups)}")
    return "; ".join(parts)


def check_references(groups: list[Group]) -> None:
    """Refuse a batch whose runs measure hypervolume from different reference points.

    Raises:
        MixedReferencesError: naming the points and the groups using each.
    """
    references = batch_references(groups)
    if len(references) > 1:
        raise MixedReferencesError(
            f"the runs measure hypervolume from {len(references)} reference points "
            f"({_references_text(references)}): their hypervolumes do not compare; set one "
            f"algorithm.hypervolume_reference for all configs")


def _objectives(groups: list[Group]) -> tuple[str, ...]:
    """The objectives (names of ``OBJECTIVES``) of the first group's config, whose labels the
    batch figures' axes take."""
    return tuple(groups[0].runs[0].config.objectives)


def _batch_bound(groups: list[Group]) -> float | None:
    """The lower bound on W of the first group's task (the one the techniques are drawn on)."""
    return groups[0].runs[0].bound


def batch_convergence_figure(groups: list[Group], title: str, say: Say | None = None):
    """The figure of :func:`plot_batch_convergence` (not saved).

    The hypervolume panel is drawn only when every run measured from one reference point;
    otherwise a note replaces it (and ``say`` is told).
    """
    styles = _group_styles(groups)
    techniques, note = _techniques_of(groups)
    levels = reference_levels(techniques, _batch_bound(groups))
    try:
        check_references(groups)
        mixed = None
    except MixedReferencesError as error:
        mixed = str(error)
        tell(say, f"warning: batch_convergence without its hypervolume panel: {mixed}")
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(8.5, 5.4 if mixed else 7.0))
        axes = fig.subplots(2, 1, sharex=True, height_ratios=(4, 1) if mixed else (1, 1))
        all_work = [level[1] for level in levels]
        columns = ("best_work",) if mixed else ("best_work", "hypervolume")
        for group in groups:
            color, ls = styles[group.name]
            for ax, column in zip(axes, columns):
                band = _band(group, column)
                if band is None:
                    continue
                grid, median, q1, q3, n = band
                ax.fill_between(grid, q1, q3, color=color, alpha=0.18, lw=0, step="post")
                ax.plot(grid, median, color=color, ls=ls, lw=1.8, drawstyle="steps-post",
                        label=f"{group.name} ({n} seed{'s' if n > 1 else ''})")
                if column == "best_work":
                    all_work += list(q1) + list(q3)
        draw_levels(axes[0], levels)
        log_if_spans(axes[0], all_work)
        # Budgets differ by orders of magnitude (GA 1.5e4, a CMA-ES sweep 4e5 evaluations):
        # on a linear axis the short runs would sit in the leftmost few percent.
        log_axis(axes[0], "x")
        label_levels(axes[0], levels)
        axes[0].set_ylabel(f"best {OBJECTIVES[_objectives(groups)[0]].axis()}")
        axes[0].set_title(wrap(f"{title}: median across seeds, interquartile band{note}",
                               80))
        if mixed:
            axes[1].set_axis_off()
            axes[1].text(0.5, 0.5, wrap("Hypervolume not shown: " + mixed, 90),
                         transform=axes[1].transAxes, ha="center", va="center", fontsize=9,
                         color="#7b241c")
            axes[0].set_xlabel("evaluations, log scale")
            axes[0].xaxis.set_tick_params(labelbottom=True)
        else:
            reference = next(iter(batch_references(groups)))
            axes[1].set_ylabel(f"hypervolume ({hypervolume_unit(_objectives(groups))})")
            axes[1].set_title(f"hypervolume, reference point ({num(reference[0])} J, "
                              f"{num(reference[1])} Nm) for every run")
            sci(axes[1])
        axes[1].set_xlabel("evaluations, log scale")
        axes[0].legend(handles=axes[0].get_legend_handles_labels()[0] + level_handles(levels),
                       loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
                       borderaxespad=0)
    return fig


def plot_batch_convergence(groups: list[Group], out: Path, formats: Sequence[str],
                           title: str, say: Say | None = None) -> list[Path]:
    return save(batch_convergence_figure(groups, title, say), out,
                figure_name("batch_convergence"), formats)


def plot_batch_final(groups: list[Group], out: Path, formats: Sequence[str],
                     title: str) -> list[Path]:
    return save(batch_final_figure(groups, title), out, figure_name("batch_final"), formats)


def batch_final_figure(groups: list[Group], title: str):
    """The figure of :func:`plot_batch_final` (not saved): each run's final best W, per group."""
    styles = _group_styles(groups)
    techniques, note = _techniques_of(groups)
    bound = _batch_bound(groups)
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(8.5, 1.8 + 0.5 * len(groups)))
        ax = fig.add_subplot()
        values = [v[0] for v in techniques.values()] + ([bound] if bound else [])
        for i, group in enumerate(groups):
            works = np.array([r.best.get("total_work") for r in group.runs
                              if r.best.get("total_work") is not None], dtype=float)
            if works.size == 0:
                continue
            values += list(works)
            color = styles[group.name][0]
            jitter = np.linspace(-0.15, 0.15, works.size) if works.size > 1 else np.zeros(1)
            ax.plot(works, i + jitter, "o", color=color, ms=5, mec="k", mew=0.4)
            ax.plot([np.median(works)] * 2, [i - 0.3, i + 0.3], color=color, lw=3)
        for name, (work, _) in techniques.items():
            ax.axvline(work, color=technique_color(name), ls=TECHNIQUE_DASHES.get(
                name, (0, (5, 3))), lw=1.0, label=f"{name} ({num(work)} J)")
        if bound is not None:
            ax.axvline(bound, color=BOUND_COLOR, ls=":", lw=1.3,
                       label=f"lower bound ({num(bound)} J)")
        ax.set_yticks(range(len(groups)), [g.name for g in groups])
        ax.invert_yaxis()
        log_axis(ax, "x")
        ax.set_xlabel("final best total work W (J), log scale")
        ax.set_title(f"{title}: final best work per run{note}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0,
                  title="paper's techniques")
    return fig


#: Markers of the seeds' points, changing (as the line style) only once the colours repeat.
SEED_MARKERS = ("o", "s", "^", "D")


def median_front(fronts: Sequence[np.ndarray]) -> np.ndarray:
    """The median attainment front of several fronts (each (F, 2), both objectives minimised):
    the corners of the staircase of points that at least half of the fronts reach or dominate,
    (M, 2) by increasing first objective. One front: its non-dominated points.

    At a first objective x, a front reaches the least second objective of its points with a
    first objective at most x; the median front gives, at each x, the k-th smallest of those
    over the fronts, k = ceil(n / 2).
    """
    fronts = [np.asarray(f, dtype=float).reshape(-1, 2) for f in fronts]
    fronts = [f[np.all(np.isfinite(f), axis=1)] for f in fronts]
    fronts = [f for f in fronts if f.shape[0]]
    if not fronts:
        return np.empty((0, 2))
    grid = np.unique(np.concatenate([f[:, 0] for f in fronts]))
    reached = np.full((len(fronts), grid.size), np.inf)
    for row, f in enumerate(fronts):
        order = np.argsort(f[:, 0], kind="stable")
        x, best = f[order, 0], np.minimum.accumulate(f[order, 1])
        index = np.searchsorted(x, grid, side="right") - 1
        reached[row] = np.where(index >= 0, best[np.clip(index, 0, None)], np.inf)
    k = -(-len(fronts) // 2)
    level = np.sort(reached, axis=0)[k - 1]
    keep = np.isfinite(level)
    keep[1:] &= level[1:] < level[:-1]               # corners only: where the level drops
    return np.column_stack([grid[keep], level[keep]])


def batch_pareto_figure(groups: list[Group], title: str):
    """The figure of :func:`plot_batch_pareto` (not saved)."""
    styles = _group_styles(groups)
    techniques, note = _techniques_of(groups)
    bound = _batch_bound(groups)
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(9.5, 5.4))
        ax = fig.add_subplot()
        everything = [np.array(list(techniques.values()))]
        if bound is not None:
            everything.append(np.array([[bound, techniques["a+a-"][1]
                                         if "a+a-" in techniques else 1.0]]))
        fronts = []
        for i, group in enumerate(groups):
            color, ls = styles[group.name]
            seeds = [r.front.reshape(-1, 2) for r in group.runs]
            points = np.vstack(seeds)
            if points.shape[0] == 0:
                continue
            # Each seed's points, small and faint: dense fronts of thousands of points must
            # read as clouds, not as lines beside the groups' own.
            ax.plot(points[:, 0], points[:, 1], ls="none", marker=SEED_MARKERS[
                        (i // len(GROUP_COLORS)) % len(SEED_MARKERS)], ms=2.5, mew=0,
                    color=color, alpha=0.4, zorder=2, gid="seed-points")
            front = points[non_dominated_2d(points)]
            fronts.append(front[np.argsort(front[:, 0], kind="stable")])
            everything.append(points)
            median = median_front(seeds)
            n = len(seeds)
            ax.plot(median[:, 0], median[:, 1], color=color, ls=ls, lw=2.0,
                    drawstyle="steps-post", zorder=4, gid="group-front",
                    label=f"{group.name} ({n} seeds, median front)" if n > 1 else
                    f"{group.name} (1 seed, its front)")
        if fronts:
            union = np.vstack(fronts)
            union = union[non_dominated_2d(union)]
            union = union[np.argsort(union[:, 0], kind="stable")]
            best = union[np.argmin(union[:, 0])]
            mark_choice(ax, "best_work", best, f"lowest work ({num(best[0])} J, "
                                               f"{num(best[1])} Nm"
                                               f"{ratio_text(best[0], bound)})")
            knee = knee_index(union)
            if knee is not None:
                mark_choice(ax, "knee", union[knee], f"knee of all fronts ({num(union[knee, 0])} "
                                                     f"J, {num(union[knee, 1])} Nm)")
        mark_techniques(ax, techniques)
        mark_bound(ax, bound)
        pareto_axes(ax, np.vstack(everything), _objectives(groups))
        ax.set_title(f"{title}: fronts per group{note}")
        seeds = Line2D([], [], ls="none", marker="o", ms=3.0, mew=0, color="#777777",
                       label="each seed's front (dots, in its group's colour)")
        ax.legend(handles=ax.get_legend_handles_labels()[0] + [seeds], loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
    return fig


def plot_batch_pareto(groups: list[Group], out: Path, formats: Sequence[str],
                      title: str) -> list[Path]:
    return save(batch_pareto_figure(groups, title), out, figure_name("batch_pareto"), formats)
