"""Figures of a Table 1 run: ours beside the paper's Table 1, and the four techniques' motions.

``draw_table1`` writes ``table1_bars``, ``history_<technique>`` for the four techniques,
``compare_techniques`` and ``stick_linear`` (the paper's Fig. 12).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from search.dynamics import paper
from search.results.reader import Table1Run
from search.results.files import figure_name
from search.figures.style import (BOUND_COLOR, STYLE, new_figure, num, plt, save, sci, technique_color)

__all__ = ["plot_table1_bars"]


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
    with plt.rc_context(STYLE):
        fig = new_figure(figsize=(11, 5.8))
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
                    ax.annotate("0.0%" if text in ("+0.0%", "-0.0%") else text,
                                (x[i], max(ours[i, c], published[i, c])), xytext=(0, 2),
                                textcoords="offset points", ha="center", fontsize=7)
            if column == "W" and bound is not None:
                ax.axhline(bound, color=BOUND_COLOR, ls=":", lw=1.3)
            ax.set_xticks(x, names, rotation=30)
            ax.set_title(titles.get(column, column))
            ax.margins(y=0.15)
            ax.grid(axis="x", visible=False)
            sci(ax)
        legend = axes[-1]
        legend.axis("off")
        legend.legend(handles=[Patch(facecolor="#cccccc", edgecolor="k", label="ours"),
                               Patch(facecolor="#cccccc", alpha=0.35, hatch="///", edgecolor="k",
                                     label="paper (Table 1)")]
                      + [Patch(color=technique_color(n), label=n) for n in names]
                      + ([Line2D([], [], color=BOUND_COLOR, ls=":", lw=1.3,
                                 label=f"lower bound on W\n({num(bound)} J, d²/T²)")]
                         if bound is not None else []),
                      loc="center", frameon=False)
        fig.suptitle("Table 1 of Dumitriu et al. (2018): ours beside the paper's")
        return save(fig, out, figure_name("table1_bars"), formats)
