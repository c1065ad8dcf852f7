"""The one registry of figures: every file the figures write into a results folder's ``plots/``.

Each :class:`Figure` of ``FIGURES`` owns the function that draws it (from the folder's model,
into its ``plots/``), the kinds of results folder it is drawn for, its file names (a stem, or
one stem per solution; its suffixes) and its caption in ``report.md``. Adding a figure is a
drawing function and one :func:`register` call, from any module, after import:
``draw_run``, ``draw_table1`` and ``draw_batch`` (``search.figures.catalogue``, which registers
the shipped figures) draw every registered figure of their folder's kind, in the registry's
order, ``report.md`` lists the files of ``plots/`` it recognises (:func:`figure_files`) with their
captions (:func:`caption`) in the same order, and ``--force`` counts their files as ours
(``search.results.files.register_figure_kind``, the layer below, which holds the names).

Per-solution figures (``history``, ``stick``, ``motion``) are written as ``<kind>_<name>`` for
a run's solutions (``best_work``, ``knee``, ``lowest_peak``) and the paper's techniques (by
file-name slug: ``a+a-`` is ``accel_decel``).

This module needs no plotting library.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from search.results.files import (ANIMATED_SUFFIXES, FIGURE_SOLUTIONS, FIGURE_SUFFIXES,
                                  STATIC_SUFFIXES, TECHNIQUE_SLUGS, figure_name, figure_stem,
                                  is_figure_file, register_figure_kind,
                                  unregister_figure_kind)
from search.results.reader import BATCH, RUN, TABLE1

__all__ = ["Figure", "FIGURES", "TECHNIQUE_SLUGS", "NAMES", "register", "unregister",
           "figures_of", "draw_figures", "slug", "stem", "parse", "known_figure", "known_file",
           "file_names", "caption", "figure_files", "written_summary"]

#: The names a per-solution figure is drawn for: a run's solutions, then the techniques' slugs.
NAMES = FIGURE_SOLUTIONS

#: The kinds of results folder a figure can be drawn for.
FOLDER_KINDS = (RUN, TABLE1, BATCH)


def slug(name: str) -> str:
    """File-name form of a solution or technique name."""
    return TECHNIQUE_SLUGS.get(name, name)


@dataclass(frozen=True)
class Figure:
    """One kind of figure.

    Attributes:
        kind: its stem, or for a per-solution figure the prefix of its stems (``history`` for
            ``history_knee``).
        folders: the kinds of results folder (``run``, ``table1``, ``batch``) it is drawn for.
        draw: ``draw(folder, out, formats)`` draws it from the folder's model
            (``search.results.reader``: ``Run``, ``Table1Run`` or ``Batch``) into the folder
            ``out`` in each of ``formats`` (``png``, ``svg``, ``pdf``; a GIF is a GIF) and
            returns the files written (none: nothing to draw for this folder).
        caption: its caption; ``{solution}`` stands for the solution of a per-solution figure.
        per_solution: one file per solution, ``<kind>_<name>`` for each of ``NAMES``.
        suffixes: its file suffixes (static figures in any requested format; GIF animations).
        folder_captions: the caption in a kind of folder where it differs.
        constrained_note: added to the caption for a run that has constraints.
        says: ``draw`` also takes ``say=``, where its long phases announce themselves.
    """

    kind: str
    folders: tuple[str, ...]
    draw: Callable[..., list[Path]]
    caption: str
    per_solution: bool = False
    suffixes: tuple[str, ...] = STATIC_SUFFIXES
    folder_captions: dict[str, str] = field(default_factory=dict)
    constrained_note: str = ""
    says: bool = False

    def __post_init__(self) -> None:
        unknown = [kind for kind in self.folders if kind not in FOLDER_KINDS]
        if unknown or not self.folders:
            raise ValueError(f"figure {self.kind!r}: folders must be some of "
                             f"{list(FOLDER_KINDS)}, not {list(self.folders)}")
        if not callable(self.draw):
            raise ValueError(f"figure {self.kind!r}: draw must be a function")

    @property
    def animated(self) -> bool:
        """Only animations (GIFs), which a drawing without animations skips."""
        return set(self.suffixes) <= set(ANIMATED_SUFFIXES)

    def stems(self) -> tuple[str, ...]:
        """Every stem this figure can be written under."""
        if self.per_solution:
            return tuple(f"{self.kind}_{name}" for name in NAMES)
        return (self.kind,)


#: Every registered figure by kind, in the order they are drawn and report.md shows them.
FIGURES: dict[str, Figure] = {}


def register(figure: Figure) -> Figure:
    """Draw ``figure`` for its folders from now on (after the figures registered before it),
    list it in their report.md and count its files as ours; returns it.

    Raises:
        ValueError: if another figure has its kind, or its file names clash with another's.
    """
    if FIGURES.get(figure.kind, figure) is not figure:
        raise ValueError(f"figure {figure.kind!r} is registered already")
    register_figure_kind(figure.kind, figure.per_solution, figure.suffixes)
    FIGURES[figure.kind] = figure
    return figure


def unregister(kind: str) -> None:
    """Forget the figure registered as ``kind`` (a test's or a plugin's)."""
    del FIGURES[kind]
    unregister_figure_kind(kind)


def figures_of(folder_kind: str) -> list[Figure]:
    """The registered figures drawn for a kind of folder, in order."""
    return [figure for figure in FIGURES.values() if folder_kind in figure.folders]


def draw_figures(folder: Any, out: Path, formats: Sequence[str], animate: bool = True,
                 say: Callable[[str], None] | None = None) -> list[Path]:
    """Every registered figure of ``folder``'s kind, into ``out``: the files written.

    Args:
        folder: the folder's model (``search.results.reader``), whose ``kind`` says which.
        animate: also the animations (GIFs).
        say: handed to the figures that announce their long phases.
    """
    paths: list[Path] = []
    for figure in figures_of(folder.kind):
        if figure.animated and not animate:
            continue
        paths += figure.draw(folder, out, formats, **({"say": say} if figure.says else {}))
    return paths



def parse(stem: str) -> tuple[Figure, str | None] | None:
    """The figure a file stem belongs to and, for a per-solution figure, the solution's name;
    None for a stem the registry cannot produce."""
    found = figure_stem(stem)
    if found is None or found[0] not in FIGURES:
        return None
    return FIGURES[found[0]], found[1]


def stem(kind: str, name: str | None = None) -> str:
    """The file stem of a figure: ``kind`` itself, or ``<kind>_<slug of name>`` for a
    per-solution figure.

    Raises:
        ValueError: for a figure or solution the registry does not hold.
    """
    text = figure_name(kind, name)
    if parse(text) is None:
        raise ValueError(f"no figure {text!r} in the registry (search.figures.registry)")
    return text


def known_figure(stem: str) -> bool:
    """True for the stems the figures write (other files in plots/ are not reported)."""
    return parse(stem) is not None


def known_file(name: str) -> bool:
    """True for the file names the figures write into plots/ (stem and suffix)."""
    return is_figure_file(name) and parse(Path(name).stem) is not None


def file_names(formats: Sequence[str] = ("png", "svg", "pdf")) -> list[str]:
    """Every file name the figures can write, in ``formats`` (GIFs always)."""
    suffixes = {f".{f}" for f in formats} | set(ANIMATED_SUFFIXES)
    return [f"{s}{suffix}" for figure in FIGURES.values() for s in figure.stems()
            for suffix in figure.suffixes if suffix in suffixes]


_SOLUTION_TEXT = {"best_work": "the lowest-work solution", "knee": "the knee of the front",
                  "lowest_peak": "the lowest-peak-torque solution"}


def _solution_text(name: str) -> str:
    if name in _SOLUTION_TEXT:
        return _SOLUTION_TEXT[name]
    technique = {v: k for k, v in TECHNIQUE_SLUGS.items()}.get(name, name)
    return f"the paper's {technique} technique"


def caption(stem: str, kind: str = RUN, constrained: bool = False) -> str:
    """The caption of a figure file, from its stem (file name without extension).

    Args:
        kind: the kind of folder the figure belongs to (``run``, ``table1``, ``batch``).
        constrained: the folder is a run with constraints (its convergence figure shows the
            infeasible genomes).
    """
    found = parse(stem)
    if found is None:
        return stem.replace("_", " ")
    figure, name = found
    text = figure.folder_captions.get(kind, figure.caption)
    if constrained:
        text += figure.constrained_note
    return text.format(solution=_solution_text(name)) if name is not None else text


def _rank(stem: str) -> tuple[int, int, str]:
    found = parse(stem)
    if found is None:
        return len(FIGURES), 0, stem
    figure, name = found
    return list(FIGURES).index(figure.kind), NAMES.index(name) if name is not None else 0, stem


#: The order in which a figure's files are preferred for embedding in report.md.
EMBED_ORDER = (".png", ".svg", ".gif", ".pdf")


def figure_files(directory: Path) -> list[tuple[str, Path, list[Path]]]:
    """(stem, file to embed or link, every format) of each figure in ``directory/plots``, in
    the registry's order; files the figures do not write are left out."""
    plots = Path(directory) / "plots"
    if not plots.is_dir():
        return []
    by_stem: dict[str, list[Path]] = {}
    for path in plots.iterdir():
        if path.is_file() and not path.name.startswith(".") and known_file(path.name):
            by_stem.setdefault(path.stem, []).append(path)
    out = []
    for name in sorted(by_stem, key=_rank):
        files = sorted(by_stem[name], key=lambda p: EMBED_ORDER.index(p.suffix))
        out.append((name, files[0], files))
    return out


def written_summary(directory: str | Path, paths: Sequence[Path]) -> str:
    """What ``search plot`` prints of the files a drawing wrote: the figures in
    ``directory/plots`` (counted there only), those written in other folders (a batch's runs),
    and the reports.

    Args:
        directory: the results directory drawn.
        paths: the files written (``search.figures.draw.draw``'s return value).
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
