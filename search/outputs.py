"""Everything a results folder shows its reader: the figures, ``report.md`` and ``report.html``.

``draw(DIR)`` is what runs, batches, ``search plot`` and ``search reproduce`` call once their
files are written: the figures and the Markdown report (``search.plots``), then the
self-contained front explorer (``search.explorer``) for runs and batches.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from .explorer import write_explorer
from .plots import Say, load_batch, plot_any, say_stderr
from .report import BATCH, RUN, kind_of


def draw(path: str | Path, formats: Sequence[str] = ("png",), runs: bool = False,
         animate: bool = True, say: Say | None = say_stderr) -> list[Path]:
    """Figures, report.md and (runs and batches) report.html of the results folder ``path``.

    Args:
        formats: any of png, pdf, svg (GIF animations are always GIF).
        runs: for a batch, also every run's own figures and reports.
        animate: write the GIF animations.
        say: where each long phase (figures, GIF, explorer) announces itself in one line;
            None for silence.

    Returns:
        The files written.
    """
    path = Path(path)
    paths = plot_any(path, formats, runs=runs, animate=animate, say=say)
    kind = kind_of(path)
    if kind == BATCH and runs:
        if say is not None:
            say(f"writing the front explorer report.html of each run of {path}...")
        paths += [write_explorer(run.path) for group in load_batch(path) for run in group.runs]
    if kind in (RUN, BATCH):
        if say is not None:
            say(f"writing the front explorer {path / 'report.html'}...")
        paths.append(write_explorer(path))
    return paths
