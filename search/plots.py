"""Figures of results directories, re-drawn from the saved files alone.

``draw_run``, ``draw_table1`` and ``draw_batch`` draw the figures of a results folder, as
``search.rundir`` loaded it, into ``DIR/plots/`` (``search.outputs.draw`` loads the folder once,
draws them, then writes the reports). Nothing is searched again: trajectories are rebuilt from
``config.yaml`` and the saved genes (``best.json``, ``pareto.csv``), and the paper's techniques
from the config, each a single cheap evaluation.

Figures (file stems; each in every requested format):

* run: ``convergence``, ``pareto``, ``history_best_work``, ``stick_best_work``,
  ``motion_best_work.gif`` (the lowest-work solution), ``history_knee`` and
  ``history_lowest_peak`` (front points, when distinct from the lowest-work one), and
  ``compare_techniques`` (the lowest-work solution beside the paper's techniques);
* Table 1 run: ``table1_bars``, ``history_<technique>`` for the four techniques,
  ``compare_techniques``, ``stick_linear`` (the paper's Fig. 12);
* batch: ``batch_convergence``, ``batch_final``, ``batch_pareto``, and ``history_best_work``,
  ``stick_best_work``, ``motion_best_work.gif`` of the batch's lowest-work run.

What the figures promise, so that none misleads:

* every Pareto axis is logarithmic in both objectives, whatever the algorithm, and shows the
  physical lower bound on W (``best.json``'s ``work_lower_bound``, else
  :func:`search.build.work_bound`) as a vertical line;
* the paper's techniques and the bound, drawn as horizontal lines in convergence plots, are each
  labelled beside their line, the labels pushed apart where lines nearly coincide (linear and
  bilinear differ by 0.5%);
* torques are drawn one panel per joint, each on its own scale (joint 3's torque is ten times
  smaller than the others'), with a zoomed twin panel when the blends' spikes dwarf the rest;
* a batch's hypervolumes are drawn only when all its runs measure them from the same reference
  point (else the panel is replaced by a note naming the references).

Long phases (the figures of a folder, a GIF) announce themselves in one line through ``say``
(by default :func:`say_stderr`; ``None`` for silence). Colours are fixed per technique,
algorithm, solution and joint (``TECHNIQUE_COLORS`` and the others below), so one technique or
algorithm has one colour in every figure. Drawing uses the non-interactive Agg backend, so no
screen is needed.
"""
from __future__ import annotations

import io
import os
import sys
import tempfile
import textwrap
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation, ticker  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

import numpy as np  # noqa: E402

from . import paper  # noqa: E402
from .config import RunConfig  # noqa: E402
from .dynamics import torque_history  # noqa: E402
from .pareto import non_dominated_2d  # noqa: E402
from .report import slug  # noqa: E402
from .results import FIGURE_SUFFIXES, FILE_MODE, atomic_write_bytes  # noqa: E402
from .robot import Robot  # noqa: E402
from .rundir import (SOLUTION_LABELS, Batch, Group, Motion, ResultsDirError, Run,  # noqa: E402
                     Table1Run, knee_index, torque_limits)

__all__ = ["draw_run", "draw_table1", "draw_batch", "draw_solution", "check_formats",
           "FORMATS", "Solution", "plot_history", "say_stderr", "written_summary",
           "MixedReferencesError"]

FORMATS = ("png", "pdf", "svg")

#: One colour per paper technique, in every figure.
TECHNIQUE_COLORS = {"a+a-": "#d62728", "cos_var": "#1f77b4", "linear": "#2ca02c",
                    "bilinear": "#9467bd"}
TECHNIQUE_MARKERS = {"a+a-": "s", "cos_var": "D", "linear": "^", "bilinear": "v"}
#: One colour per search algorithm, in every figure.
ALGORITHM_COLORS = {"random": "#7f7f7f", "ga": "#ff7f0e", "nsga2": "#17becf"}
#: The highlighted solutions of a front.
SOLUTION_COLORS = {"best_work": "#000000", "knee": "#e6ab02", "lowest_peak": "#e377c2"}
SOLUTION_MARKERS = {"best_work": "*", "knee": "P", "lowest_peak": "X"}
#: Joints in time histories (a palette shared with no technique or algorithm).
#: One colour per joint, for arms of up to 6 links (the first three are the paper's joints').
JOINT_COLORS = ("#1b4f72", "#b9770e", "#7b241c", "#1e8449", "#6c3483", "#5d6d7e")
LINESTYLES = ("-", "--", ":", "-.")

DPI = 110
#: The animation: frames, resolution (6 in x GIF_DPI = 540 px square) and speed.
GIF_FRAMES, GIF_DPI, GIF_FPS, GIF_INCHES = 40, 90, 10, 6.0
STICK_INSTANTS = 15
#: Characters per line of a wrapped figure title (long batch and run names).
TITLE_WIDTH = 64

_STYLE = {"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
          "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
          "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI,
          "savefig.dpi": DPI, "axes.formatter.use_mathtext": True,
          "axes.formatter.limits": (-3, 4)}


Say = Callable[[str], None]


def say_stderr(text: str) -> None:
    """One progress line on stderr, as the ``search`` command writes them."""
    print(f"search: {text}", file=sys.stderr, flush=True)


def _tell(say: Say | None, text: str) -> None:
    if say is not None:
        say(text)


class MixedReferencesError(ResultsDirError):
    """A batch whose runs measure hypervolume from different reference points."""


def _wrap(title: str, width: int = TITLE_WIDTH) -> str:
    """A title broken into lines of at most ``width`` characters (explicit newlines kept)."""
    return "\n".join(textwrap.fill(line, width, break_on_hyphens=False)
                     for line in title.split("\n"))


def _num(value: float, digits: int = 3) -> str:
    """A number for a label: ``digits`` significant digits, as 1.23e-5 when small or large."""
    value = float(value)
    if value == 0 or not np.isfinite(value) or 1e-2 <= abs(value) < 1e4:
        return f"{value:.{digits}g}"
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def technique_color(name: str) -> str:
    return TECHNIQUE_COLORS.get(name, "#8c564b")


def algorithm_color(name: str) -> str:
    return ALGORITHM_COLORS.get(name, "#8c564b")


# ------------------------------------------------------------------------------ files


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """The figure formats asked for, lower case, each once.

    Raises:
        ResultsDirError: for an unknown format, or none.
    """
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(dict.fromkeys(f.lower().lstrip(".") for f in formats))
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise ResultsDirError(f"unknown figure format(s) {', '.join(unknown) or '(none)'}; "
                              f"choose from {', '.join(FORMATS)}")
    return formats


_METADATA = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None},
             "svg": {"Date": None}}


def _save(fig, out: Path, stem: str, formats: Sequence[str]) -> list[Path]:
    """Save ``fig`` as ``out/stem.<format>`` for each format, atomically; close it."""
    paths = []
    try:
        for fmt in formats:
            buffer = io.BytesIO()
            with plt.rc_context(_STYLE):
                fig.savefig(buffer, format=fmt, metadata=_METADATA.get(fmt))
            path = out / f"{stem}.{fmt}"
            atomic_write_bytes(path, buffer.getvalue())
            paths.append(path)
    finally:
        plt.close(fig)
    return paths


def _figure(*args, **kwargs):
    return plt.figure(*args, layout="constrained", **kwargs)


def _log_if_spans(ax, values, axis: str = "y", ratio: float = 20.0) -> bool:
    """Log scale on ``axis`` when the positive finite values span more than ``ratio``."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and v.max() / v.min() > ratio:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
        return True
    return False


def _sci(ax, axis: str = "y") -> None:
    formatter = ticker.ScalarFormatter(useMathText=True)
    formatter.set_powerlimits((-3, 4))
    (ax.yaxis if axis == "y" else ax.xaxis).set_major_formatter(formatter)


# ------------------------------------------------------------------------------ loading


@dataclass
class Solution:
    """One trajectory to draw: its joint angles, objectives and blend windows."""

    key: str
    label: str
    q: np.ndarray                      # (N + 1, J) rad
    work: float
    peak: float
    color: str
    blends: list[tuple[float, float]] = field(default_factory=list)


def solution_of(motion: Motion, color: str | None = None) -> Solution:
    """A motion of a results folder as a solution to draw, in its fixed colour."""
    if color is None:
        color = (technique_color(motion.key) if motion.key in TECHNIQUE_COLORS
                 else SOLUTION_COLORS.get(motion.key, "#000000"))
    return Solution(motion.key, motion.label, motion.q, motion.total_work, motion.max_peak,
                    color, list(motion.blends))


def technique_solutions(folder: Run | Table1Run) -> dict[str, Solution]:
    """The paper's four techniques on a folder's task, as solutions to draw."""
    return {name: solution_of(motion) for name, motion in folder.techniques.items()}


def _technique_objectives(folder: Run | Table1Run) -> dict[str, tuple[float, float]]:
    return {name: (m.total_work, m.max_peak) for name, m in folder.techniques.items()}


def run_solution(run: Run, which: str) -> Solution:
    """A solution of a run: ``best_work``, ``knee``, ``lowest_peak``, or a paper technique.

    Raises:
        ResultsDirError: if the run does not hold it.
    """
    return solution_of(run.motion(which))


# ------------------------------------------------------------------------------ figures


#: Blends covering more of the motion than this are marked by their knots, not shaded: shading
#: that covers (nearly) the whole plot says nothing.
SHADE_COVERAGE = 0.5


def blend_coverage(blends: Sequence[tuple[float, float]], duration: float) -> float:
    """The fraction of [0, duration] inside at least one blend window."""
    covered, reach = 0.0, 0.0
    for start, end in sorted(blends):
        start, end = max(start, reach, 0.0), min(end, duration)
        if end > start:
            covered += end - start
        reach = max(reach, end)
    return covered / duration if duration > 0 else 0.0


def _shade_blends(ax, blends, duration: float, label: bool) -> None:
    """Shade the blend windows; when they overlap or cover most of the motion, mark their
    centres (the knots) instead."""
    if not blends:
        return
    width = blends[0][1] - blends[0][0]
    coverage = blend_coverage(blends, duration)
    if coverage > SHADE_COVERAGE:
        for i, (start, end) in enumerate(blends):
            ax.axvline(0.5 * (start + end), color="#777777", lw=0.9, ls=":",
                       label=f"knot (blends of {width:.3g} s\ncover {coverage:.0%} of the "
                             f"motion)" if (label and i == 0) else None)
        return
    for i, (start, end) in enumerate(blends):
        ax.axvspan(start, end, color="#999999", alpha=0.18, lw=0,
                   label=f"blend ({width:.3g} s)" if (label and i == 0) else None)


#: A joint's torque is zoomed on when its peak passes 5 times its 75th percentile in brief spikes:
#: above the zoomed limit for less than this fraction of the motion.
SPIKE_FRACTION = 0.1


def zoom_limit(torque: np.ndarray) -> float | None:
    """A y limit (Nm) showing one joint's regular torque when brief blend spikes dwarf it, else
    None: 1.6 times the 75th percentile of abs(torque), when the peak is over 5 times that
    percentile and the torque exceeds the limit for less than ``SPIKE_FRACTION`` of the samples.

    Args:
        torque: one joint's torque history in Nm, shape (n,).
    """
    magnitude = np.abs(np.asarray(torque, dtype=float))
    typical = float(np.percentile(magnitude, 75))
    if typical > 0 and magnitude.max() > 5 * typical:
        limit = 1.6 * typical
        if np.mean(magnitude > limit) < SPIKE_FRACTION:
            return limit
    return None


def history_figure(solution: Solution, robot: Robot, dt: float, title: str,
                   torque_limit: Sequence[float] | None = None):
    """The figure of :func:`plot_history` (not saved): angles and speeds of all joints, then
    one torque panel per joint on its own scale, and below it a zoomed twin for a joint whose
    blend spikes dwarf its regular torque (as the paper's Figs. 11 and 16).

    Args:
        torque_limit: per-joint limits on abs(Gamma_i) in Nm, drawn as dashed lines, or None.
    """
    h = torque_history(solution.q[None], dt, robot)
    t, q, qd, torque = h["t"], np.degrees(h["q"][0]), np.degrees(h["qd"][0]), h["torque"][0]
    n_joints = torque.shape[1]
    duration = dt * (solution.q.shape[0] - 1)
    zooms = [zoom_limit(torque[:, j]) for j in range(n_joints)]
    # One column, so every panel has the same time axis; a zoomed twin right below its joint.
    mosaic, heights = [["angle"], ["speed"]], [1.3, 1.3]
    for j in range(n_joints):
        mosaic.append([f"torque{j}"])
        heights.append(1.0)
        if zooms[j] is not None:
            mosaic.append([f"zoom{j}"])
            heights.append(0.8)
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(7.5, 1.0 + 1.45 * sum(heights)))
        axes = fig.subplot_mosaic(mosaic, sharex=True, height_ratios=heights)
        for key, values, symbol, ylabel in (("angle", q, r"$\theta_{%d}$", "joint angle (deg)"),
                                            ("speed", qd, r"$\omega_{%d}$",
                                             "joint speed (deg/s)")):
            ax = axes[key]
            _shade_blends(ax, solution.blends, duration, label=key == "angle")
            for j in range(n_joints):
                ax.plot(t, values[:, j], color=JOINT_COLORS[j % len(JOINT_COLORS)], lw=1.3,
                        label=symbol % (j + 1))
            ax.axhline(0, color="k", lw=0.5, alpha=0.5)
            ax.set_ylabel(ylabel)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
                      borderaxespad=0)
        for j in range(n_joints):
            color = JOINT_COLORS[j % len(JOINT_COLORS)]
            peak = float(np.abs(torque[:, j]).max())
            keys = [f"torque{j}"] + ([f"zoom{j}"] if zooms[j] is not None else [])
            for key in keys:
                ax = axes[key]
                _shade_blends(ax, solution.blends, duration, label=False)
                ax.plot(t, torque[:, j], color=color, lw=1.3)
                ax.axhline(0, color="k", lw=0.5, alpha=0.5)
                if torque_limit is not None:
                    for sign in (1, -1):
                        ax.axhline(sign * torque_limit[j], color="#d62728", ls="--", lw=1.0,
                                   label="limit" if sign == 1 else None)
                _sci(ax)
            main = axes[keys[0]]
            main.set_ylabel(f"$\\Gamma_{{{j + 1}}}$ (Nm)")
            note = f"max |Γ{j + 1}| = {_num(peak)} Nm"
            if torque_limit is not None:
                note += f" (limit {_num(torque_limit[j])})"
            main.text(0.99, 0.95, note, transform=main.transAxes, ha="right", va="top",
                      fontsize=8, bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})
            if zooms[j] is not None:
                zoom = axes[keys[1]]
                zoom.set_ylim(-zooms[j], zooms[j])
                zoom.set_ylabel(f"$\\Gamma_{{{j + 1}}}$, zoomed")
                zoom.text(0.99, 0.95, "zoomed: the blends' spikes are off scale",
                          transform=zoom.transAxes, ha="right", va="top", fontsize=8,
                          bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})
        axes[mosaic[-1][0]].set_xlabel("time (s)")
        axes["angle"].set_xlim(0, duration)
        fig.suptitle(f"{_wrap(title)}\nW = {_num(solution.work, 4)} J, peak torque = "
                     f"{_num(solution.peak, 4)} Nm")
    return fig


def plot_history(solution: Solution, robot: Robot, dt: float, out: Path, stem: str,
                 formats: Sequence[str], title: str,
                 torque_limit: Sequence[float] | None = None) -> list[Path]:
    """Joint angles (deg) and speeds (deg/s), then torque (Nm) one panel per joint, against
    time (see :func:`history_figure`); saved as ``out/stem.<format>``."""
    return _save(history_figure(solution, robot, dt, title, torque_limit), out, stem, formats)


def _arm_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    return robot.joint_positions(q) * 100.0     # cm


def stick_figure(solution: Solution, robot: Robot, dt: float, title: str):
    """The figure of :func:`plot_stick` (not saved)."""
    points = _arm_points(robot, solution.q)                      # (N + 1, J + 1, 2)
    samples = points.shape[0]
    duration = dt * (samples - 1)
    indices = np.linspace(0, samples - 1, STICK_INSTANTS).round().astype(int)
    cmap = plt.get_cmap("viridis_r")
    norm = Normalize(0.0, duration)
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(6.4, 5.9))
        ax = fig.add_subplot()
        ax.plot(points[:, -1, 0], points[:, -1, 1], color="#555555", lw=1.0, ls="--",
                label="tip path", zorder=1)
        for rank, k in enumerate(indices):
            ends = rank in (0, len(indices) - 1)
            ax.plot(points[k, :, 0], points[k, :, 1], "-o", color=cmap(norm(k * dt)),
                    lw=2.6 if ends else 1.5, ms=3.5 if ends else 2.5,
                    alpha=1.0 if ends else 0.35 + 0.55 * rank / (len(indices) - 1), zorder=2)
        for k, text, marker in ((0, "start", "o"), (samples - 1, "end", "s")):
            tip = points[k, -1]
            ax.plot(*tip, ls="none", marker=marker, ms=9, mfc="none", mec="k", mew=1.2,
                    zorder=4, label=f"tip at the {text} (t = {_num(k * dt)} s)")
        ax.plot([0], [0], "ks", ms=7, label="base", zorder=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.legend(loc="best")
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8)
        bar.set_label("time (s)")
        # A figure-wide title, wrapped: an axes title of a long batch name ran off the figure.
        fig.suptitle(_wrap(f"{title}: the arm at {STICK_INSTANTS} instants"))
    return fig


def plot_stick(solution: Solution, robot: Robot, dt: float, out: Path, stem: str,
               formats: Sequence[str], title: str) -> list[Path]:
    """The arm at evenly spaced instants, lighter earlier, and the tip's path (paper Fig. 12)."""
    return _save(stick_figure(solution, robot, dt, title), out, stem, formats)


#: Font sizes of the animation (points at GIF_DPI: 12 pt is 15 px of a 540 px frame).
_GIF_STYLE = {**_STYLE, "font.size": 12, "axes.titlesize": 13, "axes.labelsize": 12,
              "xtick.labelsize": 11, "ytick.labelsize": 11, "figure.dpi": GIF_DPI,
              "savefig.dpi": GIF_DPI}


def animation_figure(solution: Solution, robot: Robot, dt: float, title: str):
    """The animation's figure and its frame function ``draw(k)`` (sample index k).

    The layout is fixed (no layout engine), so nothing is re-laid per frame; the wrapped title
    sits above the axes, inside the figure.
    """
    points = _arm_points(robot, solution.q)
    # A square window around everything the arm sweeps (and the base), so that it fills the frame.
    low, high = points.reshape(-1, 2).min(axis=0), points.reshape(-1, 2).max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * float(np.max(high - low)) * 1.1
    lines = _wrap(title, 48).count("\n") + 1
    top = 0.92 - 0.045 * lines
    with plt.rc_context(_GIF_STYLE):
        fig = plt.figure(figsize=(GIF_INCHES, GIF_INCHES))
        ax = fig.add_axes((0.15, 0.1, 0.8, top - 0.1))
        ax.plot(points[:, -1, 0], points[:, -1, 1], color="#bbbbbb", lw=1.2, ls="--")
        ax.plot([0], [0], "ks", ms=8)
        trace, = ax.plot([], [], color="#555555", lw=1.6)
        arm, = ax.plot([], [], "-o", color=JOINT_COLORS[0], lw=4, ms=7)
        # Above the axes, where the arm never is.
        clock = fig.text(0.95, top + 0.012, "", ha="right", va="bottom")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        fig.text(0.5, 0.975, _wrap(title, 48), ha="center", va="top",
                 fontsize=_GIF_STYLE["axes.titlesize"])

    def draw(k):
        arm.set_data(points[k, :, 0], points[k, :, 1])
        trace.set_data(points[:k + 1, -1, 0], points[:k + 1, -1, 1])
        clock.set_text(f"t = {k * dt:5.2f} s")
        return arm, trace, clock

    return fig, draw


def plot_animation(solution: Solution, robot: Robot, dt: float, out: Path, stem: str,
                   title: str) -> Path:
    """An animated GIF of the arm's motion (Pillow, no ffmpeg): GIF_FRAMES frames of
    GIF_INCHES x GIF_DPI pixels, with the file mode of every other output."""
    samples = solution.q.shape[0]
    frames = np.linspace(0, samples - 1, GIF_FRAMES).round().astype(int)
    fig, draw = animation_figure(solution, robot, dt, title)
    path = out / f"{stem}.gif"
    out.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=out, prefix=f".{stem}.", suffix=".gif")
    os.close(handle)
    try:
        with plt.rc_context(_GIF_STYLE):
            movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
            movie.save(temporary, writer=animation.PillowWriter(fps=GIF_FPS), dpi=GIF_DPI)
        os.chmod(temporary, FILE_MODE)      # mkstemp's 0o600 otherwise
        os.replace(temporary, path)
    finally:
        Path(temporary).unlink(missing_ok=True)
        plt.close(fig)
    return path


def plot_compare(solutions: Sequence[Solution], robot: Robot, dt: float, out: Path, stem: str,
                 formats: Sequence[str], title: str) -> list[Path]:
    """Angles, speeds and cumulative work per joint (columns), one line per solution."""
    histories = [torque_history(s.q[None], dt, robot) for s in solutions]
    n_joints = solutions[0].q.shape[1]
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(10.5, 7.2))
        axes = fig.subplots(3, n_joints, sharex=True)
        for s, h, style in zip(solutions, histories, _styles(solutions)):
            t = h["t"]
            cumulative = np.cumsum(np.abs(h["power"][0]), axis=0) * dt
            for j in range(n_joints):
                for row, values in enumerate((np.degrees(h["q"][0, :, j]),
                                              np.degrees(h["qd"][0, :, j]), cumulative[:, j])):
                    axes[row, j].plot(t, values, color=s.color, lw=style[1], ls=style[0])
        for j in range(n_joints):
            axes[0, j].set_title(f"joint {j + 1}")
            axes[-1, j].set_xlabel("time (s)")
            _sci(axes[2, j])
        axes[0, 0].set_ylabel("joint angle (deg)")
        axes[1, 0].set_ylabel("joint speed (deg/s)")
        axes[2, 0].set_ylabel(r"cumulative work $\int|\Gamma\,\omega|\,dt$ (J)")
        handles = [Line2D([], [], color=s.color, ls=style[0], lw=style[1],
                          label=f"{s.label}: W = {_num(s.work)} J, peak = {_num(s.peak)} Nm")
                   for s, style in zip(solutions, _styles(solutions))]
        fig.legend(handles=handles, loc="outside lower center", ncol=min(3, len(handles)),
                   frameon=False)
        fig.suptitle(title)
        return _save(fig, out, stem, formats)


def _styles(solutions: Sequence[Solution]) -> list[tuple[str, float]]:
    """Thick solid lines for a run's solutions; the techniques dashed beside them, else solid."""
    if not any(s.key in SOLUTION_COLORS for s in solutions):
        return [("-", 1.5)] * len(solutions)
    return [("-", 2.2) if s.key in SOLUTION_COLORS else ("--", 1.2) for s in solutions]


#: Dash patterns of the techniques' reference lines: linear and bilinear (0.5% apart) dash in
#: turns, so where they coincide both colours still show.
TECHNIQUE_DASHES = {"linear": (0, (5, 5)), "bilinear": (5, (5, 5))}
BOUND_COLOR = "#000000"


def _levels(techniques: dict[str, tuple[float, float]], bound: float | None
            ) -> list[tuple[str, float, str, object]]:
    """(label, W in J, colour, line style) of each horizontal reference line of a work axis."""
    levels = [(f"{name} {_num(values[0])} J", values[0], technique_color(name),
               TECHNIQUE_DASHES.get(name, (0, (5, 3)))) for name, values in techniques.items()]
    if bound is not None:
        levels.append((f"lower bound {_num(bound)} J", bound, BOUND_COLOR, ":"))
    return levels


def _level_handles(levels) -> list:
    """Legend entries explaining the labelled reference lines."""
    handles = [Line2D([], [], color="#777777", ls=(0, (5, 3)), lw=1.1,
                      label="the paper's techniques\n(labelled lines)")]
    if any(color == BOUND_COLOR for _, _, color, _ in levels):
        handles.append(Line2D([], [], color=BOUND_COLOR, ls=":", lw=1.1,
                              label="lower bound on W, d²/T²"))
    return handles


def _draw_levels(ax, levels) -> None:
    for _, value, color, style in levels:
        ax.axhline(value, color=color, ls=style, lw=1.1, zorder=1)


#: Height (points) kept between the labels of two reference lines.
LEVEL_LABEL_GAP = 12.0


def _label_levels(ax, levels) -> None:
    """Label each reference line at the right end of the axes, pushing labels apart where lines
    nearly coincide. Call once the y scale and limits are final."""
    if not levels:
        return
    ax.get_ylim()                                    # settles the autoscaled limits
    to_axes = ax.transScale + ax.transLimits         # data to axes fraction, layout-free
    height = ax.get_position().height * ax.figure.get_figheight() * 72.0
    gap = LEVEL_LABEL_GAP / max(height, 1.0)
    x0 = ax.get_xlim()[0]
    rows = sorted(((to_axes.transform((x0, value))[1], label, color)
                   for label, value, color, _ in levels), key=lambda row: row[0])
    heights = []
    for y, _, _ in rows:
        heights.append(max(y + 0.004, heights[-1] + gap) if heights else y + 0.004)
    overflow = heights[-1] - (1.0 - gap)
    if overflow > 0:                                 # shift down, keeping the gaps
        for i in range(len(heights) - 1, -1, -1):
            limit = (1.0 - gap) if i == len(heights) - 1 else heights[i + 1] - gap
            heights[i] = min(heights[i], limit)
    for (_, label, color), y in zip(rows, heights):
        ax.text(0.995, y, label, transform=ax.transAxes, ha="right", va="bottom", fontsize=7.5,
                color=color, zorder=8, gid="level-label",
                bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.6})


def convergence_figure(run: Run):
    """The figure of :func:`plot_convergence` (not saved), or None without a log."""
    c = run.convergence
    if not c or "evaluations" not in c:
        return None
    techniques = _technique_objectives(run)
    levels = _levels(techniques, run.bound)
    hv = c.get("hypervolume")
    show_hv = hv is not None and np.isfinite(hv).any() and np.nanmax(hv) > 0
    color = algorithm_color(run.algorithm)
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(7.5, 6.4 if show_hv else 4.2))
        axes = fig.subplots(2 if show_hv else 1, 1, sharex=True, squeeze=False)[:, 0]
        ax = axes[0]
        x = c["evaluations"]
        ax.plot(x, c["best_work"], color=color, lw=2, marker="o", ms=2.5, label="best so far")
        if "median_work" in c:
            ax.plot(x, c["median_work"], color=color, lw=1.2, ls=":",
                    label="median of the generation")
        _draw_levels(ax, levels)
        reference_works = [level[1] for level in levels]
        _log_if_spans(ax, np.concatenate([c["best_work"], c.get("median_work", []),
                                          reference_works]))
        finite_x = x[np.isfinite(x)]
        if finite_x.size:
            ax.set_xlim(0, 1.02 * finite_x.max())
        if not np.isfinite(c["best_work"]).any():
            ax.set_ylim(0.8 * min(reference_works), 1.2 * max(reference_works))
            ax.text(0.5, 0.5, "no feasible evaluation", transform=ax.transAxes, ha="center",
                    va="center", fontsize=12, color="#555555")
        _label_levels(ax, levels)
        ax.set_ylabel("total work W (J)")
        ax.set_title(_wrap(f"{run.config.name}: {run.algorithm}, seed {run.config.seed}", 70))
        ax.legend(handles=ax.get_legend_handles_labels()[0] + _level_handles(levels),
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
        if show_hv:
            axes[1].plot(x, hv, color=color, lw=2, marker="o", ms=2.5)
            reference = run.reference
            axes[1].set_ylabel("hypervolume (J Nm)")
            axes[1].set_title(f"hypervolume of the front so far, reference point "
                              f"({_num(reference[0])} J, {_num(reference[1])} Nm)")
            _sci(axes[1])
        axes[-1].set_xlabel("evaluations")
    return fig


def plot_convergence(run: Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """Best and median total work against evaluations, with the paper's techniques and the
    lower bound on W labelled; the hypervolume below when logged."""
    fig = convergence_figure(run)
    return [] if fig is None else _save(fig, out, "convergence", formats)


_LABEL_OFFSETS = {"a+a-": (7, 3), "cos_var": (7, 3), "linear": (7, 3), "bilinear": (-7, -11)}


def _mark_techniques(ax, techniques: dict[str, tuple[float, float]]) -> None:
    for name, (work, peak) in techniques.items():
        ax.plot(work, peak, ls="none", marker=TECHNIQUE_MARKERS.get(name, "o"), ms=8,
                mfc=technique_color(name), mec="k", mew=0.6, zorder=5, label=name)
        dx, dy = _LABEL_OFFSETS.get(name, (7, 3))
        ax.annotate(name, (work, peak), xytext=(dx, dy), textcoords="offset points",
                    fontsize=8, color=technique_color(name), ha="left" if dx > 0 else "right",
                    zorder=6)


def _mark_choice(ax, key: str, point, label: str) -> None:
    ax.plot(point[0], point[1], ls="none", marker=SOLUTION_MARKERS[key], ms=13 if key ==
            "best_work" else 11, mfc=SOLUTION_COLORS[key], mec="white" if key == "best_work"
            else "k", mew=0.8, zorder=7, label=label)


def _tick_text(value: float, _position=None) -> str:
    """A log-axis tick label: 2e-5, 0.05, 300 (one significant digit, as the ticks are)."""
    if value <= 0 or not np.isfinite(value):
        return ""
    if 1e-2 <= value < 1e4:
        return f"{value:.3g}"
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _log_axis(ax, axis: str) -> None:
    """A log axis with ticks at 1, 2, 3 and 5 per decade, labelled compactly (the default
    10^x labels of a sub-decade span collide)."""
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
    target.set_major_formatter(ticker.FuncFormatter(_tick_text))
    target.set_minor_locator(ticker.LogLocator(base=10, subs=np.arange(1.0, 10.0)))
    target.set_minor_formatter(ticker.NullFormatter())


def _pareto_axes(ax, values: np.ndarray) -> None:
    """Log scales on both objectives, for every algorithm alike (as the explorer's)."""
    _log_axis(ax, "x")
    _log_axis(ax, "y")
    finite = values[np.all(np.isfinite(values) & (values > 0), axis=1)]
    if finite.size:
        low, high = finite.min(axis=0), finite.max(axis=0)
        ax.set_xlim(low[0] / 1.15, high[0] * 1.15)
        ax.set_ylim(low[1] / 1.2, high[1] * 1.2)
    ax.set_xlabel("total work W (J), log scale")
    ax.set_ylabel("peak torque max$_i$ max$_t$ |Γ$_i$| (Nm), log scale")


def _mark_bound(ax, bound: float | None, note: str = "") -> None:
    if bound is not None:
        ax.axvline(bound, color=BOUND_COLOR, ls=":", lw=1.3, zorder=1,
                   label=f"lower bound on W ({_num(bound)} J){note}")


def _ratio_text(work: float, bound: float | None) -> str:
    return f", W / bound {work / bound:.2f}" if bound else ""


def pareto_figure(run: Run):
    """The figure of :func:`plot_pareto` (not saved)."""
    techniques = _technique_objectives(run)
    front = run.front
    bound = run.bound
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(9.0, 5.2))
        ax = fig.add_subplot()
        if front.shape[0]:
            ax.plot(front[:, 0], front[:, 1], color=algorithm_color(run.algorithm),
                    drawstyle="steps-post", lw=1.2, marker="o", ms=3.5, zorder=3,
                    label=f"{run.algorithm} front ({front.shape[0]} points)")
            choices = run.choices
            for key in ("best_work", "knee"):
                if key in choices:
                    point = front[choices[key]]
                    _mark_choice(ax, key, point, f"{SOLUTION_LABELS[key]} ({_num(point[0])} J, "
                                                 f"{_num(point[1])} Nm"
                                                 f"{_ratio_text(point[0], bound)})")
        _mark_techniques(ax, techniques)
        _mark_bound(ax, bound)
        reference = run.reference
        ax.plot(*reference, ls="none", marker="x", color="#555555", ms=7,
                label="hypervolume reference")
        values = np.vstack([front.reshape(-1, 2), np.array(list(techniques.values())),
                            [reference]] + ([[[bound, reference[1]]]] if bound else []))
        _pareto_axes(ax, values)
        ax.set_title(f"{run.config.name}: work against peak torque")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
    return fig


def plot_pareto(run: Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """The run's front, the paper's techniques, the lowest-work and knee points, the bound."""
    return _save(pareto_figure(run), out, "pareto", formats)


# ------------------------------------------------------------------------------ entry points


def _solution_figures(solution: Solution, config: RunConfig, out: Path,
                      formats: Sequence[str], title: str, animate: bool,
                      stick: bool = True, say: Say | None = None) -> list[Path]:
    robot, dt = config.robot_model(), config.task_model().dt
    name = slug(solution.key)
    paths = plot_history(solution, robot, dt, out, f"history_{name}", formats, title,
                         torque_limits(config))
    if stick:
        paths += plot_stick(solution, robot, dt, out, f"stick_{name}", formats, title)
    if animate:
        _tell(say, f"writing the animation {out / f'motion_{name}.gif'} "
                   f"({GIF_FRAMES} frames)...")
        paths.append(plot_animation(solution, robot, dt, out, f"motion_{name}", title))
    return paths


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
    return _solution_figures(solution, run.config, run.path / "plots", formats, title,
                             animate, stick, say)


def draw_run(run: Run, formats: Sequence[str] = ("png",), animate: bool = True,
             say: Say | None = say_stderr) -> list[Path]:
    """Every figure of one search run, into ``run.path/plots``.

    Args:
        formats: any of png, pdf, svg.
        animate: write the GIF of the lowest-work motion (a few seconds).
        say: where the lines announcing the long phases go (None: nowhere).

    Returns:
        The figure files written.
    """
    formats = check_formats(formats)
    out = run.path / "plots"
    _tell(say, f"drawing the figures of {run.path} (convergence, front, time histories, "
               f"stick figure)...")
    paths = plot_convergence(run, out, formats)
    paths += plot_pareto(run, out, formats)
    if run.has_best or run.front.shape[0]:
        best = run_solution(run, "best_work")
        name = run.config.name
        paths += _solution_figures(best, run.config, out, formats,
                                   f"{name}: lowest-work solution", animate=False)
        choices = run.choices
        best_row = choices.get("best_work")
        for key in ("knee", "lowest_peak"):
            if key in choices and not np.allclose(run.front[choices[key]], run.front[best_row]):
                solution = run_solution(run, key)
                paths += _solution_figures(solution, run.config, out, formats,
                                           f"{name}: {SOLUTION_LABELS[key]}", animate=False,
                                           stick=False)
        techniques = technique_solutions(run)
        best = replace(best, label="lowest-work solution")
        paths += plot_compare([best, *techniques.values()], run.config.robot_model(),
                              run.config.task_model().dt, out, "compare_techniques", formats,
                              f"{name}: lowest-work solution beside the paper's techniques")
        if animate:
            _tell(say, f"writing the animation {out / 'motion_best_work.gif'} "
                       f"({GIF_FRAMES} frames)...")
            paths.append(plot_animation(best, run.config.robot_model(),
                                        run.config.task_model().dt, out, "motion_best_work",
                                        f"{name}: lowest-work solution"))
    return paths


def plot_table1_bars(table1: Table1Run, out: Path, formats: Sequence[str]) -> list[Path]:
    """Ours against the paper's Table 1, one panel per column; the lower bound on W of the
    task, where one holds, as a line on the total-work panel."""
    rows, bound = table1.rows, table1.bound
    columns = paper.TABLE1_COLUMNS
    names = [r["technique"] for r in rows]
    ours = np.array([[float(r[c]) for c in columns] for r in rows])
    published = np.array([paper.TABLE1.get(n, (np.nan,) * len(columns)) for n in names])
    titles = {"W1": "$W_1$ (J)", "W2": "$W_2$ (J)", "W3": "$W_3$ (J)", "W": "$W$ total (J)",
              "max_G1": r"max $|\Gamma_1|$ (Nm)", "max_G2": r"max $|\Gamma_2|$ (Nm)",
              "max_G3": r"max $|\Gamma_3|$ (Nm)"}
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(11, 5.8))
        axes = fig.subplots(2, 4).ravel()
        x = np.arange(len(names))
        for c, column in enumerate(columns):
            ax = axes[c]
            colors = [technique_color(n) for n in names]
            ax.bar(x - 0.2, ours[:, c], 0.4, color=colors, edgecolor="k", lw=0.5)
            ax.bar(x + 0.2, published[:, c], 0.4, color=colors, alpha=0.35, hatch="///",
                   edgecolor="k", lw=0.5)
            for i in range(len(names)):
                if np.isfinite(published[i, c]) and published[i, c] > 0:
                    deviation = (ours[i, c] - published[i, c]) / published[i, c]
                    text = f"{deviation:+.1%}"
                    ax.annotate("0.0%" if text in ("+0.0%", "-0.0%") else text, (x[i], max(ours[i, c], published[i, c])),
                                xytext=(0, 2), textcoords="offset points", ha="center",
                                fontsize=7)
            if column == "W" and bound is not None:
                ax.axhline(bound, color=BOUND_COLOR, ls=":", lw=1.3)
            ax.set_xticks(x, names, rotation=30)
            ax.set_title(titles.get(column, column))
            ax.margins(y=0.15)
            ax.grid(axis="x", visible=False)
            _sci(ax)
        legend = axes[-1]
        legend.axis("off")
        legend.legend(handles=[Patch(facecolor="#cccccc", edgecolor="k", label="ours"),
                               Patch(facecolor="#cccccc", alpha=0.35, hatch="///", edgecolor="k",
                                     label="paper (Table 1)")]
                      + [Patch(color=technique_color(n), label=n) for n in names]
                      + ([Line2D([], [], color=BOUND_COLOR, ls=":", lw=1.3,
                                 label=f"lower bound on W\n({_num(bound)} J, d²/T²)")]
                         if bound is not None else []),
                      loc="center", frameon=False)
        fig.suptitle("Table 1 of Dumitriu et al. (2018): ours beside the paper's")
        return _save(fig, out, "table1_bars", formats)


def draw_table1(table1: Table1Run, formats: Sequence[str] = ("png",),
                say: Say | None = say_stderr) -> list[Path]:
    """Figures of a Table 1 run: the comparison bars, the four techniques, the linear motion."""
    formats = check_formats(formats)
    config = table1.config
    out = table1.path / "plots"
    paths = plot_table1_bars(table1, out, formats)
    _tell(say, f"drawing the Table 1 figures of {table1.path} (the four techniques' time "
               f"histories, the linear motion)...")
    robot, dt = config.robot_model(), config.task_model().dt
    techniques = technique_solutions(table1)
    for name, solution in techniques.items():
        paths += plot_history(solution, robot, dt, out, f"history_{slug(name)}", formats,
                              f"the paper's {name} technique")
    paths += plot_compare(list(techniques.values()), robot, dt, out, "compare_techniques",
                          formats, "the paper's four techniques")
    paths += plot_stick(techniques["linear"], robot, dt, out, "stick_linear", formats,
                        "the paper's linear technique")
    return paths


# ------------------------------------------------------------------------------ batches


def _group_styles(groups: list[Group]) -> dict[str, tuple[str, str]]:
    """(colour of the algorithm, line style) per group, styles cycling within an algorithm."""
    seen: dict[str, int] = {}
    styles = {}
    for group in groups:
        n = seen.get(group.algorithm, 0)
        seen[group.algorithm] = n + 1
        styles[group.name] = (algorithm_color(group.algorithm), LINESTYLES[n % len(LINESTYLES)])
    return styles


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
    techniques = _technique_objectives(groups[0].runs[0])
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
        parts.append(f"({_num(point[0])} J, {_num(point[1])} Nm) for {', '.join(groups)}")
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
    levels = _levels(techniques, _batch_bound(groups))
    try:
        check_references(groups)
        mixed = None
    except MixedReferencesError as error:
        mixed = str(error)
        _tell(say, f"warning: batch_convergence without its hypervolume panel: {mixed}")
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(8.5, 5.4 if mixed else 7.0))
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
        _draw_levels(axes[0], levels)
        _log_if_spans(axes[0], all_work)
        _label_levels(axes[0], levels)
        axes[0].set_ylabel("best total work W (J)")
        axes[0].set_title(_wrap(f"{title}: median across seeds, interquartile band{note}",
                                80))
        if mixed:
            axes[1].set_axis_off()
            axes[1].text(0.5, 0.5, _wrap("Hypervolume not shown: " + mixed, 90),
                         transform=axes[1].transAxes, ha="center", va="center", fontsize=9,
                         color="#7b241c")
            axes[0].set_xlabel("evaluations")
            axes[0].xaxis.set_tick_params(labelbottom=True)
        else:
            reference = next(iter(batch_references(groups)))
            axes[1].set_ylabel("hypervolume (J Nm)")
            axes[1].set_title(f"hypervolume, reference point ({_num(reference[0])} J, "
                              f"{_num(reference[1])} Nm) for every run")
            _sci(axes[1])
        axes[1].set_xlabel("evaluations")
        axes[0].legend(handles=axes[0].get_legend_handles_labels()[0] + _level_handles(levels),
                       loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
                       borderaxespad=0)
    return fig


def plot_batch_convergence(groups: list[Group], out: Path, formats: Sequence[str],
                           title: str, say: Say | None = None) -> list[Path]:
    return _save(batch_convergence_figure(groups, title, say), out, "batch_convergence",
                 formats)


def plot_batch_final(groups: list[Group], out: Path, formats: Sequence[str],
                     title: str) -> list[Path]:
    styles = _group_styles(groups)
    techniques, note = _techniques_of(groups)
    bound = _batch_bound(groups)
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(8.5, 1.8 + 0.5 * len(groups)))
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
                name, (0, (5, 3))), lw=1.0, label=f"{name} ({_num(work)} J)")
        if bound is not None:
            ax.axvline(bound, color=BOUND_COLOR, ls=":", lw=1.3,
                       label=f"lower bound ({_num(bound)} J)")
        ax.set_yticks(range(len(groups)), [g.name for g in groups])
        ax.invert_yaxis()
        _log_axis(ax, "x")
        ax.set_xlabel("final best total work W (J), log scale")
        ax.set_title(f"{title}: final best work per run{note}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0,
                  title="paper's techniques")
        return _save(fig, out, "batch_final", formats)


def batch_pareto_figure(groups: list[Group], title: str):
    """The figure of :func:`plot_batch_pareto` (not saved)."""
    styles = _group_styles(groups)
    techniques, note = _techniques_of(groups)
    bound = _batch_bound(groups)
    with plt.rc_context(_STYLE):
        fig = _figure(figsize=(9.5, 5.4))
        ax = fig.add_subplot()
        everything = [np.array(list(techniques.values()))]
        if bound is not None:
            everything.append(np.array([[bound, techniques["a+a-"][1]
                                         if "a+a-" in techniques else 1.0]]))
        fronts = []
        for group in groups:
            color, ls = styles[group.name]
            points = np.vstack([r.front.reshape(-1, 2) for r in group.runs])
            if points.shape[0] == 0:
                continue
            ax.plot(points[:, 0], points[:, 1], "o", color=color, ms=2.5, alpha=0.3, zorder=2)
            front = points[non_dominated_2d(points)]
            front = front[np.argsort(front[:, 0], kind="stable")]
            fronts.append(front)
            everything.append(points)
            ax.plot(front[:, 0], front[:, 1], color=color, ls=ls, lw=1.6, marker="o", ms=3.5,
                    drawstyle="steps-post", zorder=3, label=f"{group.name} ({front.shape[0]})")
        if fronts:
            union = np.vstack(fronts)
            union = union[non_dominated_2d(union)]
            union = union[np.argsort(union[:, 0], kind="stable")]
            best = union[np.argmin(union[:, 0])]
            _mark_choice(ax, "best_work", best, f"lowest work ({_num(best[0])} J, "
                                                f"{_num(best[1])} Nm"
                                                f"{_ratio_text(best[0], bound)})")
            knee = knee_index(union)
            if knee is not None:
                _mark_choice(ax, "knee", union[knee], f"knee of all fronts ({_num(union[knee, 0])} "
                                                      f"J, {_num(union[knee, 1])} Nm)")
        _mark_techniques(ax, techniques)
        _mark_bound(ax, bound)
        _pareto_axes(ax, np.vstack(everything))
        ax.set_title(f"{title}: fronts per group{note}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0)
    return fig


def plot_batch_pareto(groups: list[Group], out: Path, formats: Sequence[str],
                      title: str) -> list[Path]:
    return _save(batch_pareto_figure(groups, title), out, "batch_pareto", formats)


def draw_batch(batch: Batch, formats: Sequence[str] = ("png",), animate: bool = True,
               say: Say | None = say_stderr) -> list[Path]:
    """The batch figures, into ``batch.path/plots`` (its runs' own: :func:`draw_run`).

    Args:
        animate: write the GIF of the batch's lowest-work motion.
        say: where the lines announcing the long phases (and a skipped hypervolume panel) go.
    """
    formats = check_formats(formats)
    groups = batch.groups
    out = batch.path / "plots"
    title = batch.name
    _tell(say, f"drawing the batch figures of {batch.path} (convergence, final works, fronts, "
               f"the best run's motion)...")
    paths = plot_batch_convergence(groups, out, formats, title, say)
    paths += plot_batch_final(groups, out, formats, title)
    paths += plot_batch_pareto(groups, out, formats, title)
    finished = [r for r in batch.runs if r.has_best]
    if finished:
        best = min(finished, key=lambda r: r.best["total_work"])
        solution = run_solution(best, "best_work")
        label = f"{best.path.parent.name}, {best.path.name}"
        paths += _solution_figures(solution, best.config, out, formats,
                                   f"lowest-work run of the batch ({label})", animate=animate,
                                   say=say)
    return paths


def written_summary(directory: str | Path, paths: Sequence[Path]) -> str:
    """What ``search plot`` prints of the files a drawing wrote: the figures in
    ``directory/plots`` (counted there only), those written in other folders (a batch's runs),
    and the reports.

    Args:
        directory: the results directory drawn.
        paths: the files written (``plot_any``'s or ``draw``'s return value).
    """
    directory = Path(directory)
    plots_dir = (directory / "plots").resolve()
    paths = list(dict.fromkeys(Path(p).resolve() for p in paths))
    figures = [p for p in paths if p.suffix in FIGURE_SUFFIXES]
    here = [p for p in figures if p.parent == plots_dir]
    elsewhere = {p.parent for p in figures if p.parent != plots_dir}
    reports = [p for p in paths if p.name in ("report.md", "report.html")]
    lines = [f"{len(here)} figure file{'s' if len(here) != 1 else ''} in {directory / 'plots'}"]
    if elsewhere:
        count = len(figures) - len(here)
        lines.append(f"{count} more in {len(elsewhere)} other plots/ folder"
                     f"{'s' if len(elsewhere) != 1 else ''} (the runs')")
    own = [p for p in reports if p.parent == directory.resolve()]
    if own:
        lines.append("report: " + ", ".join(str(directory / p.name) for p in own))
    if len(reports) > len(own):
        lines.append(f"{len(reports) - len(own)} more reports in the runs' folders")
    return "\n".join(lines)
