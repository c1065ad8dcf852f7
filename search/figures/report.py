"""Markdown reports of results directories, with their figures, readable on GitHub as they are.

``write_report(DIR)`` writes ``DIR/report.md`` for any of the three kinds of results directory:

* a run (``search run`` of a search config): its settings (hypervolume reference, lower bound on
  W), the best solution beside the paper's four techniques with W / bound, its own peak torque
  (``best_work_peak_torque``) apart from the lowest peak of any evaluation
  (``lowest_peak_torque``), its via points beside the angles the arm really reaches (the blends
  cut the corners), and the knee and lowest-peak points of its front;
* a Table 1 run: ``table1.md``, and each technique's W / bound;
* a batch: ``summary.md``, one row per run (best W, its own peak, W / bound), and whether all
  runs share one hypervolume reference point.

Figures are the files of ``DIR/plots/`` that the figure registry (``search.figures.registry``:
the shipped figures of ``search.figures.catalogue`` and any registered since) knows, every one
of them (``search plot --solution`` figures included), in its order and with its captions,
embedded by relative path (PNG, else SVG or GIF; a PDF is linked). A folder inside a
``search reproduce`` folder (``results/paper/*``) is committed, with only its tables, reports and PNG/SVG/PDF figures (see ``.gitignore``), so its report links
nothing else: no GIF and no run folder.

The report is written from the folder as ``search.results.reader`` loaded it (the same object the figures
and the explorer are drawn from); it reads no results file itself.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from urllib.parse import quote

import numpy as np

from search.algorithms import ALGORITHMS
from search.dynamics.measures import OBJECTIVES
from search.trajectories.registry import FAMILIES
from search.figures import catalogue  # noqa: F401  (registers the shipped figures)
from search.figures.registry import caption, figure_files
from search.figures.trajectory import is_spatial
from search.results.files import atomic_write_text
from search.results.reader import (BATCH, RUN, SOLUTION_LABELS, TABLE1, Batch, Folder, Run, Table1Run, as_folder)
from search.results.files import SOLUTIONS

__all__ = ["write_report", "reached_angles", "markdown_text", "markdown_code", "markdown_link",
           "embedded_markdown"]


#: What a curated folder's report may link: the files .gitignore keeps in results/paper/ (its
#: tables and reports, and the PNG, SVG and PDF figures of plots/; never a GIF or a run folder).
COMMITTED_FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


# ------------------------------------------------------------------------------ user text
# Names in a report come from the user (config, robot, folder names) or from files a hostile
# folder may hold: a Markdown viewer must show them as text, never run them as HTML nor turn
# them into links or images.

#: What Markdown may read as markup in running text, backslash-escaped: emphasis, code,
#: links and images (a ``(`` or ``!`` only counts beside a ``[``), table cells, headings'
#: closing ``#``, strikethrough and GitHub's math. A bare URL stays: it links to what it shows.
_MARKUP = frozenset("#$*[\\]`|~")
#: Names shown as inline code, as they always were, when made of these characters only.
_PLAIN_NAME = re.compile(r"[A-Za-z0-9 ._=+,@/:~-]+")


def markdown_text(text) -> str:
    """``text`` as literal Markdown running text on one line: no HTML (``&``, ``<``, ``>`` as
    entities), no hidden link, image, emphasis, code span or table cell break (:data:`_MARKUP`
    backslash-escaped; an ``_`` inside a word cannot emphasize and stays); control characters
    and line breaks become spaces."""
    text = "".join(c if c.isprintable() else " " for c in str(text))
    out = []
    for i, c in enumerate(text):
        if c in "&<>":
            out.append({"&": "&amp;", "<": "&lt;", ">": "&gt;"}[c])
        elif c in _MARKUP or (c == "_" and not (0 < i < len(text) - 1 and text[i - 1].isalnum()
                                                and text[i + 1].isalnum())):
            out.append("\\" + c)
        else:
            out.append(c)
    return "".join(out)


def markdown_code(text) -> str:
    """``text`` as inline code when it is a plain name or path (letters, digits, ``._=+,@/:~-``
    and spaces), else as :func:`markdown_text` (inline code would show entities as typed)."""
    text = str(text)
    return f"`{text}`" if _PLAIN_NAME.fullmatch(text) else markdown_text(text)


def markdown_link(target: str) -> str:
    """A relative link target, percent-encoded: no scheme (``javascript:``), space or
    parenthesis of its own survives."""
    return quote(target, safe="/")


def embedded_markdown(markdown: str) -> str:
    """A Markdown file of a results folder (table1.md, summary.md) made safe to embed: no raw
    HTML, no link, image or link definition; what this project writes there is unchanged."""
    for old, new in (("<", "&lt;"), ("![", "!\\["), ("](", "]\\("), ("][", "]\\["),
                     ("]:", "]\\:")):
        markdown = markdown.replace(old, new)
    return markdown


def _figures_markdown(folder: Folder) -> list[str]:
    directory, kind = folder.path, folder.kind
    lines = []
    committed_only = folder.curated
    for stem, main, files in figure_files(directory):
        relative = main.relative_to(directory).as_posix()
        text = caption(stem, kind, folder.constrained)
        if committed_only:
            files = [p for p in files if p.suffix in COMMITTED_FIGURE_SUFFIXES]
            if not files:
                lines += [f"* {markdown_code(relative)} (not committed; `search reproduce` writes it): "
                          f"{text}", ""]
                continue
            main = files[0]
            relative = main.relative_to(directory).as_posix()
        if main.suffix == ".pdf":
            lines.append(f"* [{stem}]({markdown_link(relative)}): {text}")
            continue
        others = [f"[{p.suffix[1:]}]({markdown_link(p.relative_to(directory).as_posix())})"
                  for p in files[1:]]
        lines += [f"![{stem}]({markdown_link(relative)})", "",
                  f"*{text}*" + (f" Also as {', '.join(others)}." if others else ""), ""]
    if not lines:
        return [f"No figures yet: run {markdown_code(f'search plot {directory}')}.", ""]
    return lines


# ------------------------------------------------------------------------------ tables


def _g(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    try:
        number = float(value)
    except (TypeError, ValueError):
        return markdown_text(value)
    if math.isnan(number):
        return "-"
    if number == 0 or math.isinf(number) or 1e-2 <= abs(number) < 10 ** digits:
        return f"{number:.{digits}g}"
    mantissa, exponent = f"{number:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent):+03d}"


def _demote(markdown: str) -> list[str]:
    """Markdown with every heading one level lower, to sit under the report's own heading
    (and made safe to embed, see :func:`embedded_markdown`)."""
    return [("#" + line) if line.startswith("#") else line
            for line in embedded_markdown(markdown).splitlines()]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def _family_text(run: Run) -> str:
    """The family of a run's config in words, with the settings it was built with (the
    family's registry entry says them)."""
    entry = FAMILIES[run.config.family.name]
    if entry.text is None:
        return markdown_text(entry.name)
    return entry.text(run.config.family, run.family, _g)


def _ratio(value, bound) -> str:
    """W / bound, 3 decimals, or - when either is unknown."""
    try:
        ratio = float(value) / float(bound) if bound else math.nan
    except (TypeError, ValueError):
        return "-"
    return f"{ratio:.3f}" if math.isfinite(ratio) else "-"


def _bound_text(config, bound) -> str:
    """The lower bound on W as the settings table shows it, or why there is none."""
    if bound is not None and math.isfinite(float(bound)):
        return f"{_g(bound)} J"
    from search.dynamics.bound import not_applicable_reason
    return not_applicable_reason(config.robot_model()) or "-"


def _degrees(values) -> str:
    return ", ".join(_g(math.degrees(v)) for v in values)


def _spatial_arm_text(config, arm) -> str:
    """A spatial arm (from a URDF) in words: its joints, gravity vector, payload and limits.
    The URDF file by its name only: a saved config holds its absolute path, of one machine."""
    urdf = getattr(config.robot, "urdf", None)
    parts = [f"{markdown_text(arm.name)}, {arm.n_joints} joints in 3-D"
             + (f" (from {markdown_code(Path(urdf).name)})" if urdf else "")]
    if arm.joint_names:
        parts.append("joints " + ", ".join(markdown_code(name) for name in arm.joint_names))
    parts.append("gravity (" + ", ".join(_g(g) for g in arm.gravity) + ") m/s²"
                 if arm.has_gravity else "no gravity")
    if arm.payload_mass:
        parts.append(f"payload {_g(arm.payload_mass)} kg")
    if arm.joint_limits is not None:
        parts.append("joint limits " + ", ".join(f"[{_degrees(pair)}]" for pair in arm.joint_limits)
                     + " deg")
    if arm.velocity_limits is not None:
        parts.append(f"speed limits {_degrees(arm.velocity_limits)} deg/s")
    if arm.torque_limits is not None:
        parts.append("torque limits " + ", ".join(_g(v) for v in arm.torque_limits) + " Nm")
    return "; ".join(parts)


def _arm_text(config) -> str:
    model = config.robot_model()
    if is_spatial(model):
        return _spatial_arm_text(config, model)
    robot = config.robot
    parts = [f"{markdown_text(robot.name)}, {len(robot.masses)} links"]
    parts.append(f"gravity {_g(robot.gravity)} m/s² (vertical plane)" if robot.gravity
                 else "horizontal plane")
    if robot.payload_mass:
        parts.append(f"payload {_g(robot.payload_mass)} kg")
    if robot.joint_limits_deg is not None:
        parts.append("joint limits " + ", ".join(f"[{_g(lo)}, {_g(hi)}]"
                                                 for lo, hi in robot.joint_limits_deg) + " deg")
    return "; ".join(parts)


def _run_sections(run: Run) -> list[str]:
    config, manifest, best, summary = run.config, run.manifest, run.best, run.summary
    algorithm = config.algorithm
    bound, reference = run.bound, run.reference
    budget = ALGORITHMS[algorithm.name].budget_text(algorithm)
    limits = run.torque_limits
    n_joints = config.n_joints
    lines = [f"# Run {markdown_code(config.name)}", "",
             *_table(["setting", "value"], [
                 ["arm", _arm_text(config)],
                 ["objectives", markdown_text(" against ".join(config.objectives))],
                 ["algorithm", f"{algorithm.name} ({budget})"],
                 ["family", _family_text(run)],
                 ["task", f"{list(config.task.start_deg)} deg to {list(config.task.end_deg)} deg "
                          f"in {_g(config.task.duration)} s, N = {config.task.steps} steps"],
                 ["torque limit (Nm)", str(list(limits)) if limits else "none"],
                 ["hypervolume reference", f"({_g(reference[0])} J, {_g(reference[1])} Nm)"],
                 ["lower bound on W (d²/T²)", _bound_text(config, bound)],
                 ["seed", str(config.seed)],
                 ["evaluations", _g(summary.get("evaluations", best.get("evaluations")), 6)],
                 ["wall time (s)", _g(summary.get("wall_time", _last(run, "wall_time")), 3)],
                 ["completed", markdown_text(str(manifest.get("completed", False)).lower())],
             ])]
    if best.get("total_work") is None:
        message = best.get("message", "no best solution recorded (the run has not finished)")
        message = str(message)
        lines += ["## Best solution", "",
                  markdown_text(f"{message[:1].upper()}{message[1:]}") + ".", ""]
        return lines
    task = config.task_model()
    techniques = run.techniques
    linear = techniques["linear"].total_work
    header = (["trajectory"] + [f"W{i + 1} (J)" for i in range(n_joints)] + ["W (J)"]
              + [f"max Γ{i + 1} (Nm)" for i in range(n_joints)] + ["W / W(linear)", "W / bound"])
    fine = best["fine_grid"]

    def row(label, work, peaks):
        total = float(np.sum(work))
        return [label, *map(_g, work), _g(total), *map(_g, peaks), f"{total / linear:.3f}",
                _ratio(total, bound)]

    rows = [row(f"**best, N = {task.steps}**", best["work"], best["peak_torque"]),
            row(f"best, N = {markdown_text(fine['steps'])} (finer grid)", fine["work"],
                fine["peak_torque"])]
    rows += [row(name, motion.work, motion.peak) for name, motion in techniques.items()]
    own_peak = summary.get("best_work_peak_torque", best.get("max_peak_torque"))
    lowest_peak = summary.get("lowest_peak_torque", _last(run, "lowest_peak_torque"))
    lines += ["## Best solution (lowest total work)", "",
              f"W = {_g(best['total_work'])} J, "
              + (f"{_ratio(best['total_work'], bound)} times the lower bound {_g(bound)} J"
                 if _ratio(best['total_work'], bound) != "-" else "with no lower bound to "
                 "compare with (see the settings)")
              + f"; its own peak torque is {_g(own_peak)} Nm "
              f"(`best_work_peak_torque`). The lowest peak torque of any feasible evaluation, "
              f"{_g(lowest_peak)} Nm (`lowest_peak_torque`), belongs to another solution as a "
              f"rule (see the front below)"
              + (f"; on the {config.refine_factor} times finer grid that solution's peak is "
                 f"{_g(summary['lowest_peak_fine_grid'])} Nm (`lowest_peak_fine_grid`)"
                 if summary.get("lowest_peak_fine_grid") is not None else "") + ".", "",
              f"Its total work on the {config.refine_factor} times finer grid differs by "
              f"{fine['relative_difference']:+.2%}. The paper's techniques are computed on the same "
              f"task and grid (linear and bilinear blends of {_g(config.table1.blend_duration)} s).",
              "", *_table(header, rows)]
    lines += _genes_table(run)
    lines += _front_table(run)
    return lines


def _last(run: Run, column: str) -> float | None:
    """The last logged value of a convergence.csv column (NaN: no data), or None."""
    values = run.convergence.get(column)
    return float(values[-1]) if values is not None and values.size else None


def reached_angles(run: Run, genome: np.ndarray) -> dict[str, np.ndarray]:
    """Where the arm of a genome's trajectory really goes, in degrees.

    The blends cut the corners, so the arm passes near, not through, its via points.

    Args:
        run: the run (its problem decodes the genome).
        genome: shape (D,).

    Returns:
        ``via_times`` (K,) s, the via points' times; ``via_genes`` (K, J) deg, the via angles
        the genes ask for; ``at_via_times`` (K, J) deg, the angles at those times; ``low`` and
        ``high`` (J,) deg, the extremes of each joint's angle, and ``low_time``, ``high_time``
        (J,) s, when they are reached.
    """
    problem = run.problem
    genome = np.asarray(genome, dtype=float)[None]
    decoded = problem.decode(genome)
    q = np.degrees(problem.trajectories(genome)[0])               # (N + 1, J)
    t = problem.task.times
    reached = {"low": q.min(axis=0), "high": q.max(axis=0), "low_time": t[q.argmin(axis=0)],
               "high_time": t[q.argmax(axis=0)], "via_times": np.empty(0),
               "via_genes": np.empty((0, q.shape[1])), "at_via_times": np.empty((0, q.shape[1]))}
    if "blend_windows" in decoded:   # the via-point families: knots the blends cut past
        times, values = decoded["knot_times"], decoded["knot_angles"]
        nearest = np.abs(t[None, :] - times[0, 1:-1, None]).argmin(axis=1)   # (K,)
        reached.update(via_times=times[0, 1:-1], via_genes=np.degrees(values[0, 1:-1]),
                       at_via_times=q[nearest])
    return reached


def _genes_table(run: Run) -> list[str]:
    config, genes = run.config, run.best["genes"]
    task = config.task_model()
    n_joints = task.n_joints
    start, end = np.degrees(task.start), np.degrees(task.end)
    joints = [f"θ{i + 1} (deg)" for i in range(n_joints)]
    lines = []
    reached = reached_angles(run, run.best_genome)
    if len(reached["via_times"]):
        fractions = [[genes.get(f"via{k + 1}_theta{i + 1}") for i in range(n_joints)]
                     for k in range(len(reached["via_times"]))]
        rows = []
        for k, when in enumerate(reached["via_times"]):
            asked = reached["via_genes"][k]
            cells = [f"{a:.2f}" + (f" ({f:+.3f})" if f is not None else "")
                     for a, f in zip(asked, fractions[k])]
            rows.append([f"via {k + 1}: the genes ask for", _g(when, 3), *cells])
            rows.append([f"via {k + 1}: the arm is at", _g(when, 3),
                         *(f"{a:.2f}" for a in reached["at_via_times"][k])])
        lines += ["Via points of the best solution, in degrees (and as fractions of each joint's "
                  "start-to-end displacement), and where the arm really is at their times: the "
                  "blends cut the corners, so the arm passes near, not through, its via points "
                  "(the longer the blends, the farther).", "",
                  *_table(["", "t (s)", *joints], rows)]
    rows = [["start", *(f"{a:.2f}" for a in start)],
            ["end", *(f"{a:.2f}" for a in end)],
            ["lowest reached", *(f"{a:.2f} (t = {_g(w, 3)} s)"
                                 for a, w in zip(reached["low"], reached["low_time"]))],
            ["highest reached", *(f"{a:.2f} (t = {_g(w, 3)} s)"
                                  for a, w in zip(reached["high"], reached["high_time"]))]]
    lines += ["The angles the arm reaches along the trajectory (what a drive or a joint "
              "limit sees):", "", *_table(["", *joints], rows)]
    extra = [f"{name} = {_g(value)}" for name, value in genes.items()
             if not name.startswith("via")]
    blend = run.problem.decode(run.best_genome).get("blend_duration")
    if blend is not None and "blend_duration" not in genes:   # a blended family's fixed blend
        extra.insert(0, f"blend duration = {_g(float(blend[0]))} s (fixed)")
    else:
        extra = [e + (" s" if e.startswith("blend_duration") else "") for e in extra]
    if extra:
        lines += ["Other genes: " + ", ".join(extra) + ".", ""]
    return lines


def _front_table(run: Run) -> list[str]:
    front, bound = run.front, run.bound
    if not front.shape[0]:
        return []
    table = [[SOLUTION_LABELS[name], _g(front[i, 0]), _g(front[i, 1]), _ratio(front[i, 0], bound)]
             for name, i in sorted(run.choices.items(), key=lambda kv: SOLUTIONS.index(kv[0]))]
    first, second = (OBJECTIVES[name] for name in run.config.objectives)
    return ["## Front", "", f"{len(front)} non-dominated feasible evaluations, "
            f"from {_g(front[:, 0].min())} to {_g(front[:, 0].max())} {first.unit} of "
            f"{first.noun or first.label} and from {_g(front[:, 1].min())} to "
            f"{_g(front[:, 1].max())} {second.unit} of {second.noun or second.label}.", "",
            *_table(["solution", first.header(), second.header(), f"{first.label} / bound"],
                    table)]


def _table1_sections(table1: Table1Run) -> list[str]:
    lines = [f"# Table 1 run {markdown_code(table1.config.name)}", ""]
    if table1.markdown is not None:
        lines += _demote(table1.markdown) + [""]
    rows = table1.rows
    if rows and "W" in rows[0]:
        bound = table1.bound
        lines += ["## Against the lower bound on W", "",
                  f"No motion of this task can take less work than d²/T² = {_g(bound)} J "
                  f"(`search bound`: d is the kinetic-energy geodesic distance between the "
                  f"postures, T the duration).", "",
                  *_table(["technique", "W (J)", "W / bound"],
                          [[markdown_text(r["technique"]), _g(r["W"]), _ratio(r["W"], bound)]
                           for r in rows])]
    return lines


def _batch_sections(batch: Batch) -> list[str]:
    directory = batch.path
    lines = [f"# Batch {markdown_code(batch.name)}", ""]
    if batch.summary_markdown is not None:
        lines += _demote(batch.summary_markdown) + [""]
    committed_only = batch.curated
    rows = []
    references: dict[tuple, list[str]] = {}
    for run in batch.runs:
        figures = run.summary
        relative = run.path.relative_to(directory).as_posix()
        references.setdefault(run.reference, []).append(run.path.parent.name)
        link = (f"[report]({markdown_link(relative + '/report.md')})"
                if (run.path / "report.md").exists() and not committed_only else "-")
        rows.append([markdown_text(run.path.parent.name),
                     markdown_text(run.path.name.partition("-")[2]),
                     _g(figures.get("best_work")), _g(figures.get("best_work_peak_torque")),
                     _ratio(figures.get("best_work"), figures.get("work_lower_bound")),
                     _g(figures.get("hypervolume")), _g(figures.get("evaluations"), 6),
                     "yes" if run.manifest.get("completed") else "no",
                     markdown_code(relative), link])
    if rows:
        lines += ["## Runs", "", *_table(["group", "seed", "best W (J)",
                                          "its own peak torque (Nm)", "W / bound",
                                          "hypervolume (J Nm)", "evaluations", "completed",
                                          "directory", "report"], rows)]
    if len(references) == 1:
        (point, _), = references.items()
        lines += [f"Every run measures hypervolume from the reference point ({_g(point[0])} J, "
                  f"{_g(point[1])} Nm), so the hypervolumes compare.", ""]
    elif references:
        parts = [f"({_g(point[0])} J, {_g(point[1])} Nm) for "
                 f"{', '.join(markdown_text(g) for g in sorted(set(groups)))}"
                 for point, groups in references.items()]
        lines += [f"**The runs measure hypervolume from {len(references)} different reference "
                  f"points** ({'; '.join(parts)}): hypervolumes of different points do not "
                  f"compare, and the batch figures leave them out.", ""]
    if committed_only:
        lines += ["The run folders, their reports and the animations are not committed: "
                  "`search reproduce` writes them.", ""]
    return lines


def write_report(folder: str | Path | Folder) -> Path:
    """Write ``report.md`` of a results folder (atomically) and return its path.

    Args:
        folder: the folder as ``search.results.reader`` loaded it, or its path (then loaded here).

    Raises:
        ResultsDirError: if ``folder`` is not a results directory.
    """
    folder = as_folder(folder)
    sections = {RUN: _run_sections, TABLE1: _table1_sections, BATCH: _batch_sections}[folder.kind]
    lines = sections(folder)
    lines += ["## Figures", "", *_figures_markdown(folder),
              "---", "", "Written by `search plot DIR` from the saved files alone (trajectories "
              "are rebuilt from config.yaml and the saved genes); run it again to redraw.", ""]
    path = folder.path / "report.md"
    atomic_write_text(path, "\n".join(lines))
    return path
