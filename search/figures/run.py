"""Figures of one search run: its convergence, its front, and its solutions' motions.

``draw_run`` writes them all into the run's ``plots/``: ``convergence``, ``pareto``,
``history_best_work``, ``stick_best_work``, ``motion_best_work.gif`` (the lowest-work
solution), ``history_knee`` and ``history_lowest_peak`` (front points, when distinct from the
lowest-work one), and ``compare_techniques`` (the lowest-work solution beside the paper's
techniques). ``draw_solution`` draws any one solution (``search plot --solution``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib import ticker

from search.dynamics.measures import OBJECTIVES
from search.results.reader import SOLUTION_LABELS, Run
from search.figures.marks import (draw_levels, hypervolume_unit, label_levels, level_handles, mark_bound, mark_choice, mark_techniques, pareto_axes, ratio_text, reference_levels)
from search.results.files import figure_name
from search.figures.style import (STYLE, TECHNIQUE_COLORS, Say, algorithm_color, check_formats, log_if_spans, new_figure, num, plt, save, say_stderr, sci, wrap)
from search.figures.trajectory import (Solution, solution_figures, solution_of, technique_objectives)

__all__ = ["convergence_figure", "plot_convergence", "pareto_figure", "plot_pareto",
           "run_solution", "draw_solution"]


def convergence_figure(run: Run):
    """The figure of :func:`plot_convergence` (not saved), or None without a log."""
    c = run.convergence
    if not c or "evaluations" not in c:
        return None
    techniques = technique_objectives(run)
    levels = reference_levels(techniques, run.bound)
    hv = c.get("hypervolume")
    show_hv = hv is not None and np.isfinite(hv).any() and np.nanmax(hv) > 0
    # Infeasible genomes are drawn where the config asks for constraints, never otherwise.
    infeasible = c.get("infeasible") if run.constrained else None
    color = algorithm_color(run.algorithm)
    with plt.rc_context(STYLE):
        if infeasible is None:
            fig = new_figure(figsize=(7.5, 6.4 if show_hv else 4.2))
            axes = fig.subplots(2 if show_hv else 1, 1, sharex=True, squeeze=False)[:, 0]
        else:
            heights = [1.0] + ([1.0] if show_hv else []) + [INFEASIBLE_HEIGHT]
            fig = new_figure(figsize=(7.5, (6.4 if show_hv else 4.2) + 1.6))
            axes = fig.subplots(len(heights), 1, sharex=True, squeeze=False,
                                height_ratios=heights)[:, 0]
        ax = axes[0]
        x = c["evaluations"]
        ax.plot(x, c["best_work"], color=color, lw=2, marker="o", ms=2.5, label="best so far")
        if "median_work" in c:
            ax.plot(x, c["median_work"], color=color, lw=1.2, ls=":",
                    label="median of the generation")
        draw_levels(ax, levels)
        reference_works = [level[1] for level in levels]
        log_if_spans(ax, np.concatenate([c["best_work"], c.get("median_work", []),
                                         reference_works]))
        finite_x = x[np.isfinite(x)]
        if finite_x.size:
            ax.set_xlim(0, 1.02 * finite_x.max())
        if not np.isfinite(c["best_work"]).any():
            ax.set_ylim(0.8 * min(reference_works), 1.2 * max(reference_works))
            ax.text(0.5, 0.5, "no feasible evaluation", transform=ax.transAxes, ha="center",
                    va="center", fontsize=12, color="#555555")
        label_levels(ax, levels)
        ax.set_ylabel(OBJECTIVES[run.config.objectives[0]].axis())
        ax.set_title(wrap(f"{run.config.name}: {run.algorithm}, seed {run.config.seed}", 70))
        ax.legend(handles=ax.get_legend_handles_labels()[0] + level_handles(levels),
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
        if show_hv:
            axes[1].plot(x, hv, color=color, lw=2, marker="o", ms=2.5)
            reference = run.reference
            axes[1].set_ylabel(f"hypervolume ({hypervolume_unit(run.config.objectives)})")
            axes[1].set_title(f"hypervolume of the front so far, reference point "
                              f"({num(reference[0])} J, {num(reference[1])} Nm)")
            sci(axes[1])
        if infeasible is not None:
            _draw_infeasible(axes[-1], x, infeasible, run)
        axes[-1].set_xlabel("evaluations")
    return fig


#: Height of the infeasible-genomes panel, relative to the work panel's.
INFEASIBLE_HEIGHT = 0.4
INFEASIBLE_COLOR = "#7b241c"
#: Characters per line of the infeasible panel's title.
INFEASIBLE_TITLE_WIDTH = 92


def _constraints_text(run: Run) -> str:
    """The constraints of a run, in words (torque limits in Nm)."""
    parts = []
    if run.torque_limits is not None:
        parts.append("torque limits " + ", ".join(f"{v:.3g}" for v in run.torque_limits) + " Nm")
    robot = run.config.robot
    if hasattr(robot, "urdf"):      # a URDF robot: the limits its file gives, if switched on
        arm = run.config.robot_model()
        joint, velocity = arm.joint_limits is not None, arm.velocity_limits
    else:
        joint = robot.joint_limits_deg is not None
        velocity = getattr(robot, "velocity_limits", None)
    if joint:
        parts.append("joint limits")
    if velocity is not None:
        parts.append("velocity limits " + ", ".join(f"{v:.3g}" for v in velocity) + " rad/s")
    return " and ".join(parts)


def _draw_infeasible(ax, x: np.ndarray, counts: np.ndarray, run: Run) -> None:
    """The number of infeasible genomes of each generation (``convergence.csv``'s
    ``infeasible``), against evaluations."""
    ax.plot(x, counts, color=INFEASIBLE_COLOR, lw=1.5, marker="o", ms=2.5)
    ax.fill_between(x, counts, color=INFEASIBLE_COLOR, alpha=0.15, lw=0)
    finite = counts[np.isfinite(counts)]
    # A top of at least 2: ticks 0, 1, 2 even when (nearly) no genome was infeasible.
    ax.set_ylim(0, 1.1 * max(2.0, float(finite.max()) if finite.size else 0.0))
    ax.yaxis.set_major_locator(ticker.MaxNLocator(nbins=3, integer=True))
    ax.set_ylabel("infeasible\ngenomes")
    # A title longer than INFEASIBLE_TITLE_WIDTH characters (a 6- or 7-joint arm's limits) ran
    # off the figure: it is wrapped; the planar examples' (at most 90) stay on one line.
    title = f"infeasible genomes of each generation ({_constraints_text(run)})"
    ax.set_title(wrap(title) if len(title) > INFEASIBLE_TITLE_WIDTH else title)


def plot_convergence(run: Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """Best and median total work against evaluations, with the paper's techniques and the
    lower bound on W labelled; the hypervolume below when logged; at the bottom, for a run
    with constraints only, the number of infeasible genomes of each generation."""
    fig = convergence_figure(run)
    return [] if fig is None else save(fig, out, figure_name("convergence"), formats)


def pareto_figure(run: Run):
    """The figure of :func:`plot_pareto` (not saved)."""
    techniques = technique_objectives(run)
    front = run.front
    bound = run.bound
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(9.0, 5.2))
        ax = fig.add_subplot()
        if front.shape[0]:
            ax.plot(front[:, 0], front[:, 1], color=algorithm_color(run.algorithm),
                    drawstyle="steps-post", lw=1.2, marker="o", ms=3.5, zorder=3,
                    label=f"{run.algorithm} front ({front.shape[0]} points)")
            choices = run.choices
            for key in ("best_work", "knee"):
                if key in choices:
                    point = front[choices[key]]
                    mark_choice(ax, key, point, f"{SOLUTION_LABELS[key]} ({num(point[0])} J, "
                                                f"{num(point[1])} Nm"
                                                f"{ratio_text(point[0], bound)})")
        mark_techniques(ax, techniques)
        mark_bound(ax, bound)
        reference = run.reference
        ax.plot(*reference, ls="none", marker="x", color="#555555", ms=7,
                label="hypervolume reference")
        values = np.vstack([front.reshape(-1, 2), np.array(list(techniques.values())),
                            [reference]] + ([[[bound, reference[1]]]] if bound else []))
        pareto_axes(ax, values, run.config.objectives)
        ax.set_title(f"{run.config.name}: work against peak torque")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
    return fig


def plot_pareto(run: Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """The run's front, the paper's techniques, the lowest-work and knee points, the bound."""
    return save(pareto_figure(run), out, figure_name("pareto"), formats)


def run_solution(run: Run, which: str) -> Solution:
    """A solution of a run: ``best_work``, ``knee``, ``lowest_peak``, or a paper technique.

    Raises:
        ResultsDirError: if the run does not hold it.
    """
    return solution_of(run.motion(which))


def draw_solution(run: Run, which: str = "best_work", formats: Sequence[str] = ("png",),
                  stick: bool = True, animate: bool = False,
                  say: Say | None = say_stderr) -> list[Path]:
    """Time histories (and stick figure) of one solution of a run, into ``run.path/plots``.

    Args:
        which: ``best_work``, ``knee``, ``lowest_peak``, or a paper technique (``a+a-``,
            ``cos_var``, ``linear``, ``bilinear``) on the run's task.
        stick: also draw ``stick_<which>``.
        animate: also write ``motion_<which>.gif``.
        say: where the line announcing the GIF goes (None: nowhere).
    """
    formats = check_formats(formats)
    solution = run_solution(run, which)
    title = (f"{run.config.name}: {solution.label}" if which not in TECHNIQUE_COLORS
             else f"the paper's {which} technique")
    return solution_figures(solution, run.config, run.path / "plots", formats, title,
                            animate, stick, say)
