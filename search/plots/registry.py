"""Which files the figures are: their stems, and what ``search plot`` says it wrote."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..results import FIGURE_SUFFIXES
from ..report import slug

__all__ = ["slug", "written_summary"]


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
