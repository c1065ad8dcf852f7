"""What run and batch figures share: the labelled reference lines of a work axis (the paper's
techniques and the lower bound on W), the markers of techniques and chosen solutions, and the
log-log axes of a front.

The reference lines are each labelled beside their line, the labels pushed apart where lines
nearly coincide (linear and bilinear differ by 0.5%); the techniques' points are named in the
legend. Every Pareto axis is logarithmic in both objectives, whatever the algorithm, with at
least three labelled ticks on each, and shows the lower bound on W as a vertical line.
"""
from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from search.figures.style import (BOUND_COLOR, SOLUTION_COLORS, SOLUTION_MARKERS, TECHNIQUE_DASHES, TECHNIQUE_MARKERS, log_axis, num, technique_color)
from search.dynamics.measures import DEFAULT_OBJECTIVES, OBJECTIVES


def reference_levels(techniques: dict[str, tuple[float, float]], bound: float | None
            ) -> list[tuple[str, float, str, object]]:
    """(label, W in J, colour, line style) of each horizontal reference line of a work axis."""
    levels = [(f"{name} {num(values[0])} J", values[0], technique_color(name),
               TECHNIQUE_DASHES.get(name, (0, (5, 3)))) for name, values in techniques.items()]
    if bound is not None:
        levels.append((f"lower bound {num(bound)} J", bound, BOUND_COLOR, ":"))
    return levels


def level_handles(levels) -> list:
    """Legend entries explaining the labelled reference lines."""
    handles = [Line2D([], [], color="#777777", ls=(0, (5, 3)), lw=1.1,
                      label="the paper's techniques\n(labelled lines)")]
    if any(color == BOUND_COLOR for _, _, color, _ in levels):
        handles.append(Line2D([], [], color=BOUND_COLOR, ls=":", lw=1.1,
                              label="lower bound on W, d²/T²"))
    return handles


def draw_levels(ax, levels) -> None:
    for _, value, color, style in levels:
        ax.axhline(value, color=color, ls=style, lw=1.1, zorder=1)

#: Height (points) kept between the labels of two reference lines.
LEVEL_LABEL_GAP = 12.0


def label_levels(ax, levels) -> None:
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

#: Marker sizes (points) of the techniques, drawn largest first: where techniques nearly
#: coincide (the paper's four do on a vertical arm) each still shows, as a ring around the next.
TECHNIQUE_SIZES = {"a+a-": 10.0, "cos_var": 8.5, "linear": 7.0, "bilinear": 5.5}


def mark_techniques(ax, techniques: dict[str, tuple[float, float]]) -> None:
    """The techniques' (W, peak) points, named in the legend with their values (never as text
    beside the points, which would print over each other where the points nearly coincide)."""
    order = sorted(techniques, key=lambda name: -TECHNIQUE_SIZES.get(name, 8.0))
    for rank, name in enumerate(order):
        work, peak = techniques[name]
        ax.plot(work, peak, ls="none", marker=TECHNIQUE_MARKERS.get(name, "o"),
                ms=TECHNIQUE_SIZES.get(name, 8.0), mfc=technique_color(name), mec="k", mew=0.6,
                zorder=5 + 0.01 * rank, gid="technique",
                label=f"{name} ({num(work)} J, {num(peak)} Nm)")


def mark_choice(ax, key: str, point, label: str) -> None:
    ax.plot(point[0], point[1], ls="none", marker=SOLUTION_MARKERS[key], ms=13 if key ==
            "best_work" else 11, mfc=SOLUTION_COLORS[key], mec="white" if key == "best_work"
            else "k", mew=0.8, zorder=7, label=label)


def pareto_axes(ax, values: np.ndarray, objectives=DEFAULT_OBJECTIVES) -> None:
    """Log scales on both objectives (names of ``OBJECTIVES``, their axis labels), for every
    algorithm alike (as the explorer's)."""
    log_axis(ax, "x")
    log_axis(ax, "y")
    finite = values[np.all(np.isfinite(values) & (values > 0), axis=1)]
    if finite.size:
        low, high = finite.min(axis=0), finite.max(axis=0)
        ax.set_xlim(low[0] / 1.15, high[0] * 1.15)
        ax.set_ylim(low[1] / 1.2, high[1] * 1.2)
    ax.set_xlabel(f"{OBJECTIVES[objectives[0]].axis()}, log scale")
    ax.set_ylabel(f"{OBJECTIVES[objectives[1]].axis()}, log scale")


def hypervolume_unit(objectives=DEFAULT_OBJECTIVES) -> str:
    """The unit of a hypervolume of two objectives: ``J Nm`` for the paper's."""
    return " ".join(OBJECTIVES[name].unit for name in objectives)


def mark_bound(ax, bound: float | None, note: str = "") -> None:
    if bound is not None:
        ax.axvline(bound, color=BOUND_COLOR, ls=":", lw=1.3, zorder=1,
                   label=f"lower bound on W ({num(bound)} J){note}")


def ratio_text(work: float, bound: float | None) -> str:
    return f", W / bound {work / bound:.2f}" if bound else ""
