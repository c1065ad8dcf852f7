"""Figures of motions: time histories, the stick figure, the animation, and motions compared.

A planar arm (:class:`Arm`) is drawn in its plane; a spatial one (:class:`SpatialArm`, from a
URDF) in 3-D: its links are the polyline of ``frame_origins`` (the base, each joint's origin,
the tip), in an orthographic view with equal scaling on the three axes, beside its top and
front views in the stick figure. Time histories are drawn alike for both, one column of
panels a joint (J up to 7).

A motion is a :class:`Solution` (joint angles, objectives, blend windows, colour, time
histories), made from a ``search.results.motions.Motion`` (a front point, the best genome or a paper
technique) by :func:`solution_of`, or by hand (``search evaluate --plot``). The curves drawn are
the solution's time histories, those its ``history_*.csv`` holds (``Problem.histories``: exact
states for the spline and dense families, forward differences for the others), and the numbers
printed are its objectives, those of ``best.json`` and ``pareto.csv``. Torques are drawn one
panel per joint, each on its own scale (joint 3's torque is ten times smaller than the
others'), with a zoomed twin panel when the blends' spikes dwarf the rest.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib import animation
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D

from search.config import RunConfig
from search.dynamics.inverse import sampled_history
from search.results.files import FILE_MODE
from search.dynamics.arm import Arm
from search.dynamics.spatial import SpatialArm
from search.results.motions import Motion
from search.results.reader import Run, Table1Run, torque_limits
from search.results.files import figure_name
from search.figures.style import (JOINT_COLORS, SOLUTION_COLORS, STYLE, TECHNIQUE_COLORS, Say, new_figure, num, plt, save, sci, technique_color, tell, wrap)

__all__ = ["Solution", "solution_of", "solution_history", "history_title", "technique_solutions",
           "history_figure", "plot_history", "stick_figure", "plot_stick", "animation_figure",
           "plot_animation", "plot_compare", "write_animation", "blend_coverage", "zoom_limit",
           "solution_figures", "GIF_FRAMES", "is_spatial", "arm_points_3d", "cube_limits"]


@dataclass
class Solution:
    """One trajectory to draw: its joint angles, objectives, blend windows and time histories.

    Attributes:
        q: joint angles in rad, (N + 1, J).
        work, peak: the objectives W (J) and max_i max_t |Gamma_i| (Nm) the figures print.
        history: the time histories drawn (``t`` (S,) in s; ``q``, ``qd``, ``qdd``, ``torque``,
            ``power`` (S, J) in SI units), the history CSV's; empty: those of
            ``search.dynamics.inverse.sampled_history`` of ``q``.
        peaks: per-joint peaks max_t |Gamma_i| (Nm, (J,)) printed in the torque panels; None:
            the drawn torques' maxima.
    """

    key: str
    label: str
    q: np.ndarray
    work: float
    peak: float
    color: str
    blends: list[tuple[float, float]] = field(default_factory=list)
    history: dict = field(default_factory=dict, repr=False)
    peaks: np.ndarray | None = None


def solution_of(motion: Motion, color: str | None = None) -> Solution:
    """A motion of a results folder as a solution to draw, in its fixed colour, with its
    objectives and time histories."""
    if color is None:
        color = (technique_color(motion.key) if motion.key in TECHNIQUE_COLORS
                 else SOLUTION_COLORS.get(motion.key, "#000000"))
    return Solution(motion.key, motion.label, motion.q, motion.total_work, motion.max_peak,
                    color, list(motion.blends), dict(motion.history), np.asarray(motion.peak))


def solution_history(solution: Solution, robot: Arm, dt: float) -> dict[str, np.ndarray]:
    """The time histories drawn of a solution: its own (``Solution.history``), else
    ``search.dynamics.inverse.sampled_history`` of its angles; ``t`` (S,), the others (S, J)."""
    history = solution.history or sampled_history(solution.q[None], dt, robot)
    return {name: np.asarray(values) if name == "t" or np.ndim(values) == 2
            else np.asarray(values)[0] for name, values in history.items()}


def history_title(solution: Solution, title: str) -> str:
    """The history figure's title: ``title`` and the solution's objectives (W in J, peak
    torque in Nm), as ``best.json`` and ``pareto.csv`` give them."""
    return (f"{wrap(title)}\nW = {num(solution.work, 4)} J, peak torque = "
            f"{num(solution.peak, 4)} Nm")


def technique_solutions(folder: Run | Table1Run) -> dict[str, Solution]:
    """The paper's four techniques on a folder's task, as solutions to draw."""
    return {name: solution_of(motion) for name, motion in folder.techniques.items()}


def technique_objectives(folder: Run | Table1Run) -> dict[str, tuple[float, float]]:
    return {name: (m.total_work, m.max_peak) for name, m in folder.techniques.items()}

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


def history_figure(solution: Solution, robot: Arm, dt: float, title: str,
                   torque_limit: Sequence[float] | None = None):
    """The figure of :func:`plot_history` (not saved): angles and speeds of all joints, then
    one torque panel per joint on its own scale, and below it a zoomed twin for a joint whose
    blend spikes dwarf its regular torque (as the paper's Figs. 11 and 16). The curves are
    :func:`solution_history`, over [0, T]; the title is :func:`history_title`.

    Args:
        torque_limit: per-joint limits on abs(Gamma_i) in Nm, drawn as dashed lines, or None.
    """
    h = solution_history(solution, robot, dt)
    t, q, qd, torque = h["t"], np.degrees(h["q"]), np.degrees(h["qd"]), h["torque"]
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
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(7.5, 1.0 + 1.45 * sum(heights)))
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
            peak = float(np.abs(torque[:, j]).max() if solution.peaks is None
                         else solution.peaks[j])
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
                sci(ax)
            main = axes[keys[0]]
            main.set_ylabel(f"$\\Gamma_{{{j + 1}}}$ (Nm)")
            note = f"max |Γ{j + 1}| = {num(peak)} Nm"
            if torque_limit is not None:
                note += f" (limit {num(torque_limit[j])})"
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
        fig.suptitle(history_title(solution, title))
    return fig


def plot_history(solution: Solution, robot: Arm, dt: float, out: Path, stem: str,
                 formats: Sequence[str], title: str,
                 torque_limit: Sequence[float] | None = None) -> list[Path]:
    """Joint angles (deg) and speeds (deg/s), then torque (Nm) one panel per joint, against
    time (see :func:`history_figure`); saved as ``out/stem.<format>``."""
    return save(history_figure(solution, robot, dt, title, torque_limit), out, stem, formats)


def _arm_points(robot: Arm, q: np.ndarray) -> np.ndarray:
    return robot.joint_positions(q) * 100.0     # cm


def is_spatial(robot) -> bool:
    """Whether ``robot`` is a spatial arm (:class:`SpatialArm`, drawn in 3-D) rather than a
    planar :class:`Arm` (drawn in its plane)."""
    return isinstance(robot, SpatialArm)


def arm_points_3d(robot: SpatialArm, q: np.ndarray) -> np.ndarray:
    """The polyline of a spatial arm in cm: the base, each joint's origin and the tip,
    ``robot.frame_origins(q) * 100``, shape (..., J + 2, 3) for angles q (..., J) in rad."""
    return robot.frame_origins(q) * 100.0


def cube_limits(points: np.ndarray, margin: float = 1.08) -> tuple[np.ndarray, float]:
    """The centre (3,) and half side of a cube holding ``points`` (..., 3), widened by
    ``margin``: equal ranges on the three axes, so that a 3-D view scales them equally."""
    flat = np.asarray(points, dtype=float).reshape(-1, 3)
    low, high = flat.min(axis=0), flat.max(axis=0)
    half = 0.5 * float(np.max(high - low)) * margin
    return 0.5 * (low + high), half if half > 0 else 1.0


def _cube_axes(ax, points: np.ndarray) -> None:
    """Equal scaling on the three axes of a 3-D axes around ``points`` (cm)."""
    centre, half = cube_limits(points)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_zlabel("z (cm)")

#: Viewing angles (deg) of the 3-D figures: matplotlib's elevation and azimuth.
VIEW_ELEVATION, VIEW_AZIMUTH = 24.0, -58.0

STICK_INSTANTS = 15
#: Instants of the 3-D stick figure: fewer than the planar one's, as links cross in projection.
STICK_INSTANTS_3D = 7


def _spatial_stick_figure(solution: Solution, robot: SpatialArm, dt: float, title: str):
    """The stick figure of a spatial arm: a 3-D view (orthographic, equal scaling on the three
    axes, cm) of its links (the polyline of the base, the joints' origins and the tip) at
    STICK_INSTANTS_3D instants coloured by time, with the tip's path; beside it the same seen
    from above (x-y) and from the front (x-z)."""
    points = arm_points_3d(robot, solution.q)                    # (N + 1, J + 2, 3)
    samples = points.shape[0]
    duration = dt * (samples - 1)
    indices = np.linspace(0, samples - 1, STICK_INSTANTS_3D).round().astype(int)
    cmap = plt.get_cmap("viridis_r")
    norm = Normalize(0.0, duration)
    centre, half = cube_limits(points)
    tip = points[:, -1]
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(10.0, 6.2))
        grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
        ax = fig.add_subplot(grid[:, 0], projection="3d")
        ax.set_proj_type("ortho")
        ax.view_init(elev=VIEW_ELEVATION, azim=VIEW_AZIMUTH)
        views = [(fig.add_subplot(grid[0, 1]), (0, 1), "seen from above"),
                 (fig.add_subplot(grid[1, 1]), (0, 2), "seen from the front (-y)")]
        for rank, k in enumerate(indices):
            ends = rank in (0, len(indices) - 1)
            style = dict(color=cmap(norm(k * dt)), lw=2.6 if ends else 1.4,
                         ms=3.5 if ends else 2.2,
                         alpha=1.0 if ends else 0.35 + 0.55 * rank / (len(indices) - 1))
            ax.plot(points[k, :, 0], points[k, :, 1], points[k, :, 2], "-o", **style)
            for view, (a, b), _ in views:
                view.plot(points[k, :, a], points[k, :, b], "-o", **style)
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="#555555", lw=1.2, ls="--",
                label="tip path")
        for k, text, marker in ((0, "start", "o"), (samples - 1, "end", "s")):
            ax.plot(*points[k, -1, :, None], ls="none", marker=marker, ms=9, mfc="none",
                    mec="k", mew=1.2, label=f"tip at the {text} (t = {num(k * dt)} s)")
        ax.plot([0], [0], [0], "ks", ms=7, label="base")
        _cube_axes(ax, points)
        for view, (a, b), name in views:
            view.plot(tip[:, a], tip[:, b], color="#555555", lw=1.0, ls="--")
            for k, marker in ((0, "o"), (samples - 1, "s")):
                view.plot(tip[k, a], tip[k, b], ls="none", marker=marker, ms=8, mfc="none",
                          mec="k", mew=1.1)
            view.plot([0], [0], "ks", ms=6)
            view.set_xlim(centre[a] - half, centre[a] + half)
            view.set_ylim(centre[b] - half, centre[b] + half)
            view.set_aspect("equal")
            view.set_xlabel("xyz"[a] + " (cm)")
            view.set_ylabel("xyz"[b] + " (cm)")
            view.set_title(name)
        ax.legend(loc="upper left", fontsize=7)
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=[v for v, _, _ in views],
                           shrink=0.7)
        bar.set_label("time (s)")
        fig.suptitle(wrap(f"{title}: the arm at {STICK_INSTANTS_3D} instants"))
    return fig


def stick_figure(solution: Solution, robot: Arm | SpatialArm, dt: float, title: str):
    """The figure of :func:`plot_stick` (not saved): in the arm's plane for a planar arm, in
    3-D for a spatial one."""
    if is_spatial(robot):
        return _spatial_stick_figure(solution, robot, dt, title)
    points = _arm_points(robot, solution.q)                      # (N + 1, J + 1, 2)
    samples = points.shape[0]
    duration = dt * (samples - 1)
    indices = np.linspace(0, samples - 1, STICK_INSTANTS).round().astype(int)
    cmap = plt.get_cmap("viridis_r")
    norm = Normalize(0.0, duration)
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(6.4, 5.9))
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
                    zorder=4, label=f"tip at the {text} (t = {num(k * dt)} s)")
        ax.plot([0], [0], "ks", ms=7, label="base", zorder=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.legend(loc="best")
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8)
        bar.set_label("time (s)")
        # A figure-wide title, wrapped: an axes title of a long batch name ran off the figure.
        fig.suptitle(wrap(f"{title}: the arm at {STICK_INSTANTS} instants"))
    return fig


def plot_stick(solution: Solution, robot: Arm, dt: float, out: Path, stem: str,
               formats: Sequence[str], title: str) -> list[Path]:
    """The arm at evenly spaced instants, lighter earlier, and the tip's path (paper Fig. 12)."""
    return save(stick_figure(solution, robot, dt, title), out, stem, formats)

#: The animation: frames, resolution (6 in x GIF_DPI = 540 px square) and speed.
GIF_FRAMES, GIF_DPI, GIF_FPS, GIF_INCHES = 40, 90, 10, 6.0

#: Font sizes of the animation (points at GIF_DPI: 12 pt is 15 px of a 540 px frame).
GIF_STYLE = {**STYLE, "font.size": 12, "axes.titlesize": 13, "axes.labelsize": 12,
             "xtick.labelsize": 11, "ytick.labelsize": 11, "figure.dpi": GIF_DPI,
             "savefig.dpi": GIF_DPI}


def _spatial_animation_figure(solution: Solution, robot: SpatialArm, dt: float, title: str):
    """:func:`animation_figure` of a spatial arm: the arm in a fixed 3-D view, equal scaling."""
    points = arm_points_3d(robot, solution.q)
    lines = wrap(title, 48).count("\n") + 1
    top = 0.92 - 0.045 * lines
    with plt.rc_context(GIF_STYLE):
        fig = plt.figure(figsize=(GIF_INCHES, GIF_INCHES))
        ax = fig.add_axes((0.02, 0.02, 0.93, top - 0.02), projection="3d")
        ax.set_proj_type("ortho")
        ax.view_init(elev=VIEW_ELEVATION, azim=VIEW_AZIMUTH)
        tip = points[:, -1]
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="#bbbbbb", lw=1.2, ls="--")
        ax.plot([0], [0], [0], "ks", ms=8)
        trace, = ax.plot([], [], [], color="#555555", lw=1.6)
        arm, = ax.plot([], [], [], "-o", color=JOINT_COLORS[0], lw=4, ms=6)
        clock = fig.text(0.95, top + 0.012, "", ha="right", va="bottom")
        _cube_axes(ax, points)
        fig.text(0.5, 0.975, wrap(title, 48), ha="center", va="top",
                 fontsize=GIF_STYLE["axes.titlesize"])

    def draw(k):
        arm.set_data_3d(points[k, :, 0], points[k, :, 1], points[k, :, 2])
        trace.set_data_3d(tip[:k + 1, 0], tip[:k + 1, 1], tip[:k + 1, 2])
        clock.set_text(f"t = {k * dt:5.2f} s")
        return arm, trace, clock

    return fig, draw


def animation_figure(solution: Solution, robot: Arm | SpatialArm, dt: float, title: str):
    """The animation's figure and its frame function ``draw(k)`` (sample index k); a spatial
    arm in 3-D.

    The layout is fixed (no layout engine), so nothing is re-laid per frame; the wrapped title
    sits above the axes, inside the figure.
    """
    if is_spatial(robot):
        return _spatial_animation_figure(solution, robot, dt, title)
    points = _arm_points(robot, solution.q)
    # A square window around everything the arm sweeps (and the base), so that it fills the frame.
    low, high = points.reshape(-1, 2).min(axis=0), points.reshape(-1, 2).max(axis=0)
    centre, half = 0.5 * (low + high), 0.5 * float(np.max(high - low)) * 1.1
    lines = wrap(title, 48).count("\n") + 1
    top = 0.92 - 0.045 * lines
    with plt.rc_context(GIF_STYLE):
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
        fig.text(0.5, 0.975, wrap(title, 48), ha="center", va="top",
                 fontsize=GIF_STYLE["axes.titlesize"])

    def draw(k):
        arm.set_data(points[k, :, 0], points[k, :, 1])
        trace.set_data(points[:k + 1, -1, 0], points[:k + 1, -1, 1])
        clock.set_text(f"t = {k * dt:5.2f} s")
        return arm, trace, clock

    return fig, draw


def plot_animation(solution: Solution, robot: Arm, dt: float, out: Path, stem: str,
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
        with plt.rc_context(GIF_STYLE):
            movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
            movie.save(temporary, writer=animation.PillowWriter(fps=GIF_FPS), dpi=GIF_DPI)
        os.chmod(temporary, FILE_MODE)      # mkstemp's 0o600 otherwise
        os.replace(temporary, path)
    finally:
        Path(temporary).unlink(missing_ok=True)
        plt.close(fig)
    return path


def write_animation(solution: Solution, robot: Arm, dt: float, out: Path, stem: str,
                    title: str, say: Say | None = None) -> Path:
    """:func:`plot_animation`, announced through ``say`` first (a GIF takes seconds)."""
    tell(say, f"writing the animation {out / f'{stem}.gif'} ({GIF_FRAMES} frames)...")
    return plot_animation(solution, robot, dt, out, stem, title)


def plot_compare(solutions: Sequence[Solution], robot: Arm, dt: float, out: Path, stem: str,
                 formats: Sequence[str], title: str) -> list[Path]:
    """Angles, speeds and cumulative work per joint (columns), one line per solution."""
    histories = [solution_history(s, robot, dt) for s in solutions]
    n_joints = solutions[0].q.shape[1]
    # A spatial arm's 6 or 7 columns get the width 3 planar joints have.
    width = max(10.5, 2.3 * n_joints) if is_spatial(robot) else 10.5
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(width, 7.2))
        axes = fig.subplots(3, n_joints, sharex=True)
        for s, h, style in zip(solutions, histories, _styles(solutions)):
            t = h["t"]
            cumulative = np.cumsum(np.abs(h["power"]), axis=0) * dt
            for j in range(n_joints):
                for row, values in enumerate((np.degrees(h["q"][:, j]),
                                              np.degrees(h["qd"][:, j]), cumulative[:, j])):
                    axes[row, j].plot(t, values, color=s.color, lw=style[1], ls=style[0])
        for j in range(n_joints):
            axes[0, j].set_title(f"joint {j + 1}")
            axes[-1, j].set_xlabel("time (s)")
            sci(axes[2, j])
        axes[0, 0].set_ylabel("joint angle (deg)")
        axes[1, 0].set_ylabel("joint speed (deg/s)")
        axes[2, 0].set_ylabel(r"cumulative work $\int|\Gamma\,\omega|\,dt$ (J)")
        handles = [Line2D([], [], color=s.color, ls=style[0], lw=style[1],
                          label=f"{s.label}: W = {num(s.work)} J, peak = {num(s.peak)} Nm")
                   for s, style in zip(solutions, _styles(solutions))]
        fig.legend(handles=handles, loc="outside lower center", ncol=min(3, len(handles)),
                   frameon=False)
        fig.suptitle(title)
        return save(fig, out, stem, formats)


def _styles(solutions: Sequence[Solution]) -> list[tuple[str, float]]:
    """Thick solid lines for a run's solutions; the techniques dashed beside them, else solid."""
    if not any(s.key in SOLUTION_COLORS for s in solutions):
        return [("-", 1.5)] * len(solutions)
    return [("-", 2.2) if s.key in SOLUTION_COLORS else ("--", 1.2) for s in solutions]


def solution_figures(solution: Solution, config: RunConfig, out: Path,
                     formats: Sequence[str], title: str, animate: bool,
                     stick: bool = True, say: Say | None = None) -> list[Path]:
    """``history_<name>``, and ``stick_<name>`` and ``motion_<name>.gif`` when asked, of one
    solution of a run of ``config`` (its torque limits drawn), into ``out``."""
    robot, dt = config.robot_model(), config.task_model().dt
    paths = plot_history(solution, robot, dt, out, figure_name("history", solution.key),
                         formats, title, torque_limits(config))
    if stick:
        paths += plot_stick(solution, robot, dt, out, figure_name("stick", solution.key),
                            formats, title)
    if animate:
        paths.append(write_animation(solution, robot, dt, out,
                                     figure_name("motion", solution.key), title, say))
    return paths
