"""The one registry of figures: every file the figures write into a results folder's ``plots/``.

Each :class:`Figure` of ``FIGURES`` says which stem (or stem pattern) it is written under, which
kinds of results folder hold it, its suffixes, its caption in ``report.md``, and the function of
``search.figures`` that draws it. The drawing code takes its file stems from here (:func:`stem`
refuses one the registry does not know), ``report.md`` lists the files of ``plots/`` it
recognises (:func:`figure_files`) with their captions (:func:`caption`), in the registry's
order. Which file names a figure can have (its kind, whether it is drawn per solution, its
suffixes) is ``search.results.files.FIGURE_KINDS``, the layer below, which also decides which
files of a ``plots/`` folder are ours; each entry here takes them from there.

Per-solution figures (``history``, ``stick``, ``motion``) are written as ``<kind>_<name>`` for
a run's solutions (``best_work``, ``knee``, ``lowest_peak``) and the paper's techniques (by
file-name slug: ``a+a-`` is ``accel_decel``).

This module needs no plotting library.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from search.results.files import (ANIMATED_SUFFIXES, FIGURE_KINDS, FIGURE_SOLUTIONS,
                                  FIGURE_SUFFIXES, TECHNIQUE_SLUGS, figure_stem, is_figure_file)
from search.results.reader import BATCH, RUN, TABLE1

__all__ = ["Figure", "FIGURES", "TECHNIQUE_SLUGS", "NAMES", "slug", "stem", "parse",
           "known_figure", "known_file", "file_names", "caption", "figure_files",
           "written_summary"]

#: The names a per-solution figure is drawn for: a run's solutions, then the techniques' slugs.
NAMES = FIGURE_SOLUTIONS


def slug(name: str) -> str:
    """File-name form of a solution or technique name."""
    return TECHNIQUE_SLUGS.get(name, name)


@dataclass(frozen=True)
class Figure:
    """One kind of figure.

    Attributes:
        kind: its stem, or for a per-solution figure the prefix of its stems (``history`` for
            ``history_knee``).
        folders: the kinds of results folder whose ``plots/`` hold it.
        draw: the name of the function of ``search.figures`` that draws it.
        caption: its caption; ``{solution}`` stands for the solution of a per-solution figure.
        folder_captions: the caption in a kind of folder where it differs.
        constrained_note: added to the caption for a run that has constraints.
    """

    kind: str
    folders: tuple[str, ...]
    draw: str
    caption: str
    folder_captions: dict[str, str] = field(default_factory=dict)
    constrained_note: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FIGURE_KINDS:
            raise ValueError(f"figure {self.kind!r}: not in search.results.files.FIGURE_KINDS")

    @property
    def per_solution(self) -> bool:
        """One file per solution, ``<kind>_<name>`` for each of ``NAMES``."""
        return FIGURE_KINDS[self.kind][0]

    @property
    def suffixes(self) -> tuple[str, ...]:
        """Its file suffixes (static figures in any requested format; GIF animations)."""
        return FIGURE_KINDS[self.kind][1]

    def stems(self) -> tuple[str, ...]:
        """Every stem this figure can be written under."""
        if self.per_solution:
            return tuple(f"{self.kind}_{name}" for name in NAMES)
        return (self.kind,)


_HISTORY = ("Time histories of {solution}: joint angles, joint speeds, and the torque of each "
            "joint in a panel of its own scale (as the paper's Figs. 2-16; below it, zoomed, when "
            "the blends' spikes dwarf the rest). Shaded: the parabolic blends (when they overlap "
            "or cover most of the motion, dotted lines mark their centres instead).")

#: Every figure, in the order report.md shows them.
FIGURES = (
    Figure("table1_bars", (TABLE1,), "plot_table1_bars",
           "Table 1: our values (solid) beside the paper's (hatched), per technique; labels "
           "give our relative deviation."),
    Figure("batch_convergence", (BATCH,), "plot_batch_convergence",
           "Median across seeds of the best total work (top; the paper's techniques dashed, the "
           "lower bound on W dotted) and of the hypervolume (bottom, drawn only when every run "
           "has the same reference point) against evaluations (log scale: budgets differ by "
           "orders of magnitude), with interquartile bands, one line and colour per group."),
    Figure("batch_final", (BATCH,), "plot_batch_final",
           "Final best total work of every run (dots, log scale), per group, with the median "
           "(bar), the paper's techniques (dashed) and the lower bound on W (dotted)."),
    Figure("convergence", (RUN,), "plot_convergence",
           "Convergence: best and median total work of each generation (or batch of draws) "
           "against evaluations, with the paper's four techniques on the same task (dashed) and "
           "the lower bound on W (dotted), each labelled; below, the hypervolume of the front "
           "found so far and its reference point.",
           constrained_note=" At the bottom, the number of infeasible genomes of each "
                            "generation (or batch of draws): the run has constraints (torque "
                            "or joint limits); the works above are those of feasible genomes "
                            "only."),
    Figure("batch_pareto", (BATCH,), "plot_batch_pareto",
           "Fronts of every group, one colour each, on log scales: each seed's front (small "
           "dots) and the group's median front (line: the staircase that at least half of its "
           "seeds reach or dominate), with the lowest-work point and the knee of all fronts, "
           "the paper's techniques (named in the legend with their values) and the lower bound "
           "on W (dotted)."),
    Figure("pareto", (RUN,), "plot_pareto",
           "Front of every feasible evaluation: total work against peak torque, both on log "
           "scales. The paper's techniques (named in the legend with their values), the "
           "lowest-work point and the knee (with their W / bound), the lower bound on W "
           "(dotted) and the hypervolume reference are marked."),
    Figure("compare_techniques", (RUN, TABLE1), "plot_compare",
           "Joint angles, speeds and cumulative work per joint, against time, beside the "
           "paper's techniques on the same task.",
           folder_captions={TABLE1: "Joint angles, speeds and cumulative work per joint against "
                                    "time, for the paper's four techniques."}),
    Figure("history", (RUN, TABLE1, BATCH), "plot_history", _HISTORY),
    Figure("stick", (RUN, TABLE1, BATCH), "plot_stick",
           "Arm motion of {solution} (as the paper's Fig. 12): the links at evenly spaced "
           "instants, darker later, and the path of the tip."),
    Figure("motion", (RUN, BATCH), "plot_animation",
           "Animation of the arm's motion for {solution}."),
)

_BY_KIND = {figure.kind: figure for figure in FIGURES}


def parse(stem: str) -> tuple[Figure, str | None] | None:
    """The figure a file stem belongs to and, for a per-solution figure, the solution's name;
    None for a stem the registry cannot produce."""
    found = figure_stem(stem)
    if found is None or found[0] not in _BY_KIND:
        return None
    return _BY_KIND[found[0]], found[1]


def stem(kind: str, name: str | None = None) -> str:
    """The file stem of a figure: ``kind`` itself, or ``<kind>_<slug of name>`` for a
    per-solution figure.

    Raises:
        ValueError: for a figure or solution the registry does not hold.
    """
    text = kind if name is None else f"{kind}_{slug(name)}"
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
    return [f"{s}{suffix}" for figure in FIGURES for s in figure.stems()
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
    return FIGURES.index(figure), NAMES.index(name) if name is not None else 0, stem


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
