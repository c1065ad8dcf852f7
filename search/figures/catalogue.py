"""The figures the package ships, registered in the order report.md shows them, and
``draw_run``, ``draw_table1`` and ``draw_batch``, which draw every registered figure of their
folder's kind (``search.figures.registry``) into its ``plots/``.

A run gets ``convergence``, ``pareto``, ``compare_techniques`` (the lowest-work solution beside
the paper's techniques), ``history_best_work``, ``history_knee`` and ``history_lowest_peak``
(front points, when distinct from the lowest-work one), ``stick_best_work`` and
``motion_best_work.gif``; a Table 1 run ``table1_bars``, ``compare_techniques``,
``history_<technique>`` of the four techniques and ``stick_linear`` (the paper's Fig. 12); a
batch ``batch_convergence``, ``batch_final``, ``batch_pareto`` and the ``history``, ``stick``
and ``motion`` of its lowest-work run's best solution.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Sequence

import numpy as np

from search.figures.batch import plot_batch_convergence, plot_batch_final, plot_batch_pareto
from search.figures.registry import Figure, draw_figures, register
from search.figures.run import plot_convergence, plot_pareto, run_solution
from search.figures.style import Say, check_formats, say_stderr, tell
from search.figures.table1 import plot_table1_bars
from search.figures.trajectory import (Solution, plot_compare, plot_history, plot_stick,
                                       technique_solutions, write_animation)
from search.results.files import ANIMATED_SUFFIXES, figure_name
from search.results.reader import (BATCH, RUN, SOLUTION_LABELS, TABLE1, Batch, Run, Table1Run,
                                   torque_limits)

__all__ = ["draw_run", "draw_table1", "draw_batch"]


def _has_solutions(run: Run) -> bool:
    return run.has_best or bool(run.front.shape[0])


def _run_solutions(run: Run, kind: str) -> list[tuple[Solution, str]]:
    """(solution, title) of each solution of a run a per-solution figure of ``kind`` is drawn
    for: the lowest-work one, and for the time histories the knee and the lowest-peak point
    where they differ from it."""
    if not _has_solutions(run):
        return []
    name = run.config.name
    out = [(run_solution(run, "best_work"), f"{name}: lowest-work solution")]
    if kind == "history":
        choices = run.choices
        best = run.front[choices.get("best_work")]
        for key in ("knee", "lowest_peak"):
            if key in choices and not np.allclose(run.front[choices[key]], best):
                out.append((run_solution(run, key), f"{name}: {SOLUTION_LABELS[key]}"))
    return out


def _batch_solutions(batch: Batch) -> list[tuple[Solution, str, Run]]:
    """(solution, title, run) of the lowest-work solution of the batch's lowest-work run."""
    finished = [r for r in batch.runs if r.has_best]
    if not finished:
        return []
    best = min(finished, key=lambda r: r.best["total_work"])
    label = f"{best.path.parent.name}, {best.path.name}"
    return [(run_solution(best, "best_work"), f"lowest-work run of the batch ({label})", best)]


def _table1_solutions(table1: Table1Run, kind: str) -> list[tuple[Solution, str]]:
    """The four techniques (time histories) or the linear one (stick figure)."""
    techniques = technique_solutions(table1)
    names = list(techniques) if kind == "history" else ["linear"]
    return [(techniques[name], f"the paper's {name} technique") for name in names]


def _solutions(folder, kind: str) -> list[tuple[Solution, str, Run | Table1Run]]:
    """(solution, title, folder whose config it is a motion of) of each solution a
    per-solution figure of ``kind`` is drawn for in ``folder``."""
    if folder.kind == BATCH:
        return _batch_solutions(folder)
    if folder.kind == TABLE1:
        return [(s, t, folder) for s, t in _table1_solutions(folder, kind)]
    return [(s, t, folder) for s, t in _run_solutions(folder, kind)]


def draw_histories(folder, out: Path, formats: Sequence[str]) -> list[Path]:
    """``history_<name>`` of each solution the folder shows (torque limits drawn)."""
    paths = []
    for solution, title, owner in _solutions(folder, "history"):
        config = owner.config
        limits = torque_limits(config) if owner.kind == RUN else None
        paths += plot_history(solution, config.robot_model(), config.task_model().dt, out,
                              figure_name("history", solution.key), formats, title, limits)
    return paths


def draw_sticks(folder, out: Path, formats: Sequence[str]) -> list[Path]:
    """``stick_<name>``: the lowest-work solution's (a Table 1 run: the linear technique's)."""
    paths = []
    for solution, title, owner in _solutions(folder, "stick"):
        config = owner.config
        paths += plot_stick(solution, config.robot_model(), config.task_model().dt, out,
                            figure_name("stick", solution.key), formats, title)
    return paths


def draw_motions(folder, out: Path, formats: Sequence[str], say: Say | None = None
                 ) -> list[Path]:
    """``motion_best_work.gif``: the lowest-work solution's animation."""
    paths = []
    for solution, title, owner in _solutions(folder, "motion"):
        if owner is folder:
            solution = replace(solution, label="lowest-work solution")
        config = owner.config
        paths.append(write_animation(solution, config.robot_model(), config.task_model().dt,
                                     out, figure_name("motion", solution.key), title, say))
    return paths


def draw_comparison(folder: Run | Table1Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """``compare_techniques``: a run's lowest-work solution beside the paper's techniques, or
    a Table 1 run's four techniques."""
    config = folder.config
    techniques = list(technique_solutions(folder).values())
    if folder.kind == TABLE1:
        motions, title = techniques, "the paper's four techniques"
    elif _has_solutions(folder):
        best = replace(run_solution(folder, "best_work"), label="lowest-work solution")
        motions = [best, *techniques]
        title = f"{config.name}: lowest-work solution beside the paper's techniques"
    else:
        return []
    return plot_compare(motions, config.robot_model(), config.task_model().dt, out,
                        figure_name("compare_techniques"), formats, title)


def _batch_figure(plot, says: bool = False):
    """A batch figure's drawing function from its ``plot_*`` (which takes the groups and the
    batch's name as title)."""
    if says:
        return lambda batch, out, formats, say=None: plot(batch.groups, out, formats,
                                                          batch.name, say)
    return lambda batch, out, formats: plot(batch.groups, out, formats, batch.name)


_HISTORY = ("Time histories of {solution}: joint angles, joint speeds, and the torque of each "
            "joint in a panel of its own scale (as the paper's Figs. 2-16; below it, zoomed, when "
            "the blends' spikes dwarf the rest). Shaded: the parabolic blends (when they overlap "
            "or cover most of the motion, dotted lines mark their centres instead).")

for _figure in (
    Figure("table1_bars", (TABLE1,), plot_table1_bars,
           "Table 1: our values (solid) beside the paper's (hatched), per technique; labels "
           "give our relative deviation."),
    Figure("batch_convergence", (BATCH,), _batch_figure(plot_batch_convergence, says=True),
           "Median across seeds of the best total work (top; the paper's techniques dashed, the "
           "lower bound on W dotted) and of the hypervolume (bottom, drawn only when every run "
           "has the same reference point) against evaluations (log scale: budgets differ by "
           "orders of magnitude), with interquartile bands, one line and colour per group.",
           says=True),
    Figure("batch_final", (BATCH,), _batch_figure(plot_batch_final),
           "Final best total work of every run (dots, log scale), per group, with the median "
           "(bar), the paper's techniques (dashed) and the lower bound on W (dotted)."),
    Figure("convergence", (RUN,), plot_convergence,
           "Convergence: best and median total work of each generation (or batch of draws) "
           "against evaluations, with the paper's four techniques on the same task (dashed) and "
           "the lower bound on W (dotted), each labelled; below, the hypervolume of the front "
           "found so far and its reference point.",
           constrained_note=" At the bottom, the number of infeasible genomes of each "
                            "generation (or batch of draws): the run has constraints (torque "
                            "or joint limits); the works above are those of feasible genomes "
                            "only."),
    Figure("batch_pareto", (BATCH,), _batch_figure(plot_batch_pareto),
           "Fronts of every group, one colour each, on log scales: each seed's front (small "
           "dots) and the group's median front (line: the staircase that at least half of its "
           "seeds reach or dominate), with the lowest-work point and the knee of all fronts, "
           "the paper's techniques (named in the legend with their values) and the lower bound "
           "on W (dotted)."),
    Figure("pareto", (RUN,), plot_pareto,
           "Front of every feasible evaluation: total work against peak torque, both on log "
           "scales. The paper's techniques (named in the legend with their values), the "
           "lowest-work point and the knee (with their W / bound), the lower bound on W "
           "(dotted) and the hypervolume reference are marked."),
    Figure("compare_techniques", (RUN, TABLE1), draw_comparison,
           "Joint angles, speeds and cumulative work per joint, against time, beside the "
           "paper's techniques on the same task.",
           folder_captions={TABLE1: "Joint angles, speeds and cumulative work per joint against "
                                    "time, for the paper's four techniques."}),
    Figure("history", (RUN, TABLE1, BATCH), draw_histories, _HISTORY, per_solution=True),
    Figure("stick", (RUN, TABLE1, BATCH), draw_sticks,
           "Arm motion of {solution} (as the paper's Fig. 12): the links at evenly spaced "
           "instants, darker later, and the path of the tip.", per_solution=True),
    Figure("motion", (RUN, BATCH), draw_motions,
           "Animation of the arm's motion for {solution}.", per_solution=True,
           suffixes=ANIMATED_SUFFIXES, says=True),
):
    register(_figure)


def draw_run(run: Run, formats: Sequence[str] = ("png",), animate: bool = True,
             say: Say | None = say_stderr) -> list[Path]:
    """Every registered figure of a search run, into ``run.path/plots``.

    Args:
        formats: any of png, pdf, svg.
        animate: write the GIF of the lowest-work motion (a few seconds).
        say: where the lines announcing the long phases go (None: nowhere).

    Returns:
        The figure files written.
    """
    formats = check_formats(formats)
    tell(say, f"drawing the figures of {run.path} (convergence, front, time histories, "
              f"stick figure)...")
    return draw_figures(run, run.path / "plots", formats, animate, say)


def draw_table1(table1: Table1Run, formats: Sequence[str] = ("png",),
                say: Say | None = say_stderr) -> list[Path]:
    """Figures of a Table 1 run: the comparison bars, the four techniques, the linear motion."""
    formats = check_formats(formats)
    tell(say, f"drawing the Table 1 figures of {table1.path} (the four techniques' time "
              f"histories, the linear motion)...")
    return draw_figures(table1, table1.path / "plots", formats, True, say)


def draw_batch(batch: Batch, formats: Sequence[str] = ("png",), animate: bool = True,
               say: Say | None = say_stderr) -> list[Path]:
    """The batch figures, into ``batch.path/plots`` (its runs' own: :func:`draw_run`).

    Args:
        animate: write the GIF of the batch's lowest-work motion.
        say: where the lines announcing the long phases (and a skipped hypervolume panel) go.
    """
    formats = check_formats(formats)
    tell(say, f"drawing the batch figures of {batch.path} (convergence, final works, fronts, "
              f"the best run's motion)...")
    return draw_figures(batch, batch.path / "plots", formats, animate, say)
