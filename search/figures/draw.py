"""Everything a results folder shows its reader: the figures, ``report.md`` and ``report.html``.

``draw(folder)`` is what runs, batches, ``search plot`` and ``search reproduce`` call once their
files are written. It takes the folder's model (``search.results.reader``: a run hands over the
one it made in memory; a path is read once) and hands that one object to the figures
(``search.figures``), the Markdown report (``search.figures.report``) and, for runs and batches,
the self-contained front explorer (``search.figures.explorer``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from search.figures.catalogue import draw_batch, draw_run, draw_table1
from search.figures.explorer import write_explorer
from search.figures.report import write_report
from search.figures.run import draw_solution
from search.figures.style import Say, check_formats, say_stderr
from search.results.reader import BATCH, RUN, TABLE1, Folder, Run, as_folder, load_run


def draw(folder: str | Path | Folder, formats: Sequence[str] = ("png",), runs: bool = False,
         animate: bool = True, say: Say | None = say_stderr) -> list[Path]:
    """Figures, report.md and (runs and batches) report.html of a results folder.

    Args:
        folder: the folder's model (``search.results.reader``), or its path (read once here).
        formats: any of png, pdf, svg (GIF animations are always GIF).
        runs: for a batch, also every run's own figures and reports.
        animate: write the GIF animations.
        say: where each long phase (figures, GIF, explorer) announces itself in one line;
            None for silence.

    Returns:
        The files written, each once, in the order written.

    Raises:
        ResultsDirError: if ``path`` is not a results folder, or a format is unknown.
    """
    formats = check_formats(formats)
    folder = as_folder(folder)
    paths: list[Path] = []
    if folder.kind == TABLE1:
        paths += draw_table1(folder, formats, say=say)
    elif folder.kind == RUN:
        paths += draw_run(folder, formats, animate=animate, say=say)
    else:
        if runs:    # each run's report before the batch's, which links them
            for run in folder.runs:
                paths += draw_run(run, formats, animate=animate, say=say)
                paths.append(write_report(run))
        paths += draw_batch(folder, formats, animate=animate, say=say)
    paths.append(write_report(folder))
    if folder.kind == BATCH and runs:
        if say is not None:
            say(f"writing the front explorer report.html of each run of {folder.path}...")
        paths += [write_explorer(run) for run in folder.runs]
    if folder.kind in (RUN, BATCH):
        if say is not None:
            say(f"writing the front explorer {folder.path / 'report.html'}...")
        paths.append(write_explorer(folder))
    return list(dict.fromkeys(paths))


def plot_solution(run: str | Path | Run, which: str = "best_work",
                  formats: Sequence[str] = ("png",), stick: bool = True,
                  animate: bool = False, report: bool = True,
                  say: Say | None = say_stderr) -> list[Path]:
    """Time histories (and stick figure, GIF) of one solution of a run, into its plots/; then
    ``report.md`` again, so that it shows them (``search plot RUN --solution WHICH``).

    Args:
        run: the run folder (or the run, loaded).
        which: ``best_work``, ``knee``, ``lowest_peak``, or a paper technique (``a+a-``,
            ``cos_var``, ``linear``, ``bilinear``) on the run's task.
        stick: also draw ``stick_<which>``.
        animate: also write ``motion_<which>.gif``.
        report: rewrite ``report.md``, which lists every figure in plots/.
        say: where the line announcing the GIF goes (None: nowhere).
    """
    formats = check_formats(formats)
    run = load_run(run) if isinstance(run, (str, Path)) else run
    paths = draw_solution(run, which, formats, stick=stick, animate=animate, say=say)
    if report:
        paths.append(write_report(run))
    return paths
