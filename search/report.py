"""Markdown reports of results directories, with their figures, readable on GitHub as they are.

``write_report(DIR)`` writes ``DIR/report.md`` for any of the three kinds of results directory:

* a run (``search run`` of a search config): its settings, the best solution beside the paper's
  four techniques, the via points in degrees, the knee and lowest-peak points of its front;
* a Table 1 run: ``table1.md``;
* a batch: ``summary.md`` and one row per run.

Figures are the files ``search.plots`` wrote into ``DIR/plots/``, embedded by relative path
(PNG, else SVG or GIF; a PDF is linked). This module needs no plotting library; it also holds what
``search.plots`` and the report share: the kind of a directory, the runs of a batch, the knee of a
front, and every figure's caption.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .results import DamagedFileError, atomic_write_text, read_csv, read_json

RUN, TABLE1, BATCH = "run", "table1", "batch"

#: The solutions of a run's front that get their own figures, in order.
SOLUTIONS = ("best_work", "knee", "lowest_peak")

SOLUTION_LABELS = {"best_work": "lowest work", "knee": "knee of the front",
                   "lowest_peak": "lowest peak torque"}

#: File-name slugs of the paper's techniques ("a+a-" makes awkward file names and URLs).
TECHNIQUE_SLUGS = {"a+a-": "accel_decel", "cos_var": "cos_var", "linear": "linear",
                   "bilinear": "bilinear"}


class ResultsDirError(ValueError):
    """A path that is not a run, Table 1 or batch directory, or lacks the files a figure needs."""


def slug(name: str) -> str:
    """File-name form of a solution or technique name."""
    return TECHNIQUE_SLUGS.get(name, name)


def batch_runs(path: Path) -> list[Path]:
    """The run directories of a batch (``<group>/seed-<s>/`` holding a config.yaml), in order."""
    def key(run: Path):
        seed = run.name.partition("-")[2]
        return (run.parent.name, int(seed) if seed.isdigit() else 0, run.name)
    return sorted((p for p in Path(path).glob("*/seed-*")
                   if p.is_dir() and (p / "config.yaml").exists()), key=key)


def kind_of(path: str | Path) -> str:
    """``run``, ``table1`` or ``batch``: which results directory ``path`` is.

    Raises:
        ResultsDirError: if it is none of them.
    """
    path = Path(path)
    if not path.is_dir():
        raise ResultsDirError(f"{path}: no such directory")
    if (path / "table1.csv").exists():
        return TABLE1
    if (path / "convergence.csv").exists() or (path / "best.json").exists():
        return RUN
    if (path / "summary.csv").exists() or batch_runs(path):
        return BATCH
    raise ResultsDirError(
        f"{path}: not a results directory (expected convergence.csv of a run, table1.csv of a "
        f"Table 1 run, or summary.csv and <group>/seed-<s>/ runs of a batch)")


def knee_index(front: np.ndarray) -> int | None:
    """Index of the knee of a 2-D front: the point farthest from the line through its extremes.

    Both objectives are first scaled to [0, 1] over the front; the extremes are the lowest-work
    and the lowest-peak points. None for fronts of fewer than 3 points.

    Args:
        front: (work, peak) rows, shape (F, 2).
    """
    f = np.asarray(front, dtype=float).reshape(-1, 2)
    if f.shape[0] < 3:
        return None
    span = f.max(axis=0) - f.min(axis=0)
    g = (f - f.min(axis=0)) / np.where(span > 0, span, 1.0)
    a, b = g[np.argmin(f[:, 0])], g[np.argmin(f[:, 1])]
    direction = b - a
    length = float(np.hypot(*direction))
    if length == 0:
        return None
    distance = np.abs(direction[0] * (g[:, 1] - a[1]) - direction[1] * (g[:, 0] - a[0])) / length
    return int(np.argmax(distance))


# ------------------------------------------------------------------------------ captions

_CAPTIONS = {
    "convergence": "Convergence: best and median total work of each generation (or batch of "
                   "draws) against evaluations, with the paper's four techniques on the same "
                   "task as dashed lines; below, the hypervolume of the front found so far.",
    "pareto": "Front of every feasible evaluation: total work against peak torque. The paper's "
              "techniques, the lowest-work point and the knee are marked.",
    "compare_techniques": "Joint angles, speeds and cumulative work per joint, against time, "
                          "beside the paper's techniques on the same task.",
    "table1_bars": "Table 1: our values (solid) beside the paper's (hatched), per technique; "
                   "labels give our relative deviation.",
    "batch_convergence": "Median across seeds of the best total work (top) and of the "
                         "hypervolume (bottom) against evaluations, with interquartile bands, "
                         "one line per group.",
    "batch_final": "Final best total work of every run (dots), per group, with the median "
                   "(bar) and the paper's techniques (dashed).",
    "batch_pareto": "Fronts of every group (the non-dominated set of its seeds' fronts, lines; "
                    "each seed's front, faint dots), with the paper's techniques.",
}

_ORDER = ["table1_bars", "batch_convergence", "batch_final", "convergence", "batch_pareto",
          "pareto", "compare_techniques", "history", "stick", "motion"]


_SOLUTION_TEXT = {"best_work": "the lowest-work solution", "knee": "the knee of the front",
                  "lowest_peak": "the lowest-peak-torque solution"}


def _solution_text(name: str) -> str:
    if name in _SOLUTION_TEXT:
        return _SOLUTION_TEXT[name]
    technique = {v: k for k, v in TECHNIQUE_SLUGS.items()}.get(name, name)
    return f"the paper's {technique} technique"


def _known_name(name: str) -> bool:
    return name in SOLUTIONS or name in TECHNIQUE_SLUGS.values()


def known_figure(stem: str) -> bool:
    """True for the stems ``search.plots`` writes (other files in plots/ are not reported)."""
    kind, _, name = stem.partition("_")
    return stem in _CAPTIONS or (kind in ("history", "stick", "motion") and _known_name(name))


def caption(stem: str, kind: str = RUN) -> str:
    """The caption of a figure file, from its stem (file name without extension).

    Args:
        kind: the kind of directory the figure belongs to (``run``, ``table1``, ``batch``).
    """
    if stem == "compare_techniques" and kind == TABLE1:
        return ("Joint angles, speeds and cumulative work per joint against time, for the "
                "paper's four techniques.")
    if stem in _CAPTIONS:
        return _CAPTIONS[stem]
    figure, _, name = stem.partition("_")
    if figure == "history":
        return (f"Time histories of {_solution_text(name)}: joint angles, joint speeds and "
                f"torques (as the paper's Figs. 2-16). Shaded: the parabolic blends (when blends "
                f"overlap, dotted lines mark their centres instead).")
    if figure == "stick":
        return (f"Arm motion of {_solution_text(name)} (as the paper's Fig. 12): the links at "
                f"evenly spaced instants, darker later, and the path of the tip.")
    if figure == "motion":
        return f"Animation of the arm's motion for {_solution_text(name)}."
    return stem.replace("_", " ")


def _rank(stem: str) -> tuple[int, int, str]:
    kind = stem if stem in _CAPTIONS else stem.partition("_")[0]
    position = _ORDER.index(kind) if kind in _ORDER else len(_ORDER)
    name = stem.partition("_")[2]
    order = list(SOLUTIONS) + list(TECHNIQUE_SLUGS.values())
    return position, order.index(name) if name in order else len(order), stem


def figure_files(directory: Path) -> list[tuple[str, Path, list[Path]]]:
    """(stem, file to embed or link, every format) of each figure in ``directory/plots``."""
    plots = Path(directory) / "plots"
    if not plots.is_dir():
        return []
    by_stem: dict[str, list[Path]] = {}
    for path in plots.iterdir():
        if path.is_file() and not path.name.startswith(".") and path.suffix in (
                ".png", ".svg", ".pdf", ".gif") and known_figure(path.stem):
            by_stem.setdefault(path.stem, []).append(path)
    out = []
    for stem in sorted(by_stem, key=_rank):
        files = sorted(by_stem[stem], key=lambda p: [".png", ".svg", ".gif", ".pdf"].index(p.suffix))
        out.append((stem, files[0], files))
    return out


def _figures_markdown(directory: Path, kind: str) -> list[str]:
    lines = []
    for stem, main, files in figure_files(directory):
        relative = main.relative_to(directory).as_posix()
        text = caption(stem, kind)
        if main.suffix == ".pdf":
            lines.append(f"* [{stem}]({relative}): {text}")
            continue
        others = [f"[{p.suffix[1:]}]({p.relative_to(directory).as_posix()})"
                  for p in files[1:]]
        lines += [f"![{stem}]({relative})", "",
                  f"*{text}*" + (f" Also as {', '.join(others)}." if others else ""), ""]
    if not lines:
        return [f"No figures yet: run `search plot {directory}`.", ""]
    return lines


# ------------------------------------------------------------------------------ tables


def _g(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    try:
        number = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(number):
        return "-"
    if number == 0 or math.isinf(number) or 1e-2 <= abs(number) < 10 ** digits:
        return f"{number:.{digits}g}"
    mantissa, exponent = f"{number:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent):+03d}"


def _demote(markdown: str) -> list[str]:
    """Markdown with every heading one level lower, to sit under the report's own heading."""
    return [("#" + line) if line.startswith("#") else line for line in markdown.splitlines()]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def saved_config(directory: str | Path):
    """The config of a results directory, from its ``config.yaml``.

    The file is the resolved config the run was made with. When today's ``load_config`` refuses
    it (a check added to ``search.config`` after the run was saved), its keys are still read with
    their types and per-key checks, only the cross-key checks skipped: the files it made are to be
    drawn, not a new run started.

    Raises:
        ResultsDirError: if there is no config.yaml, or it cannot be read even so.
    """
    from .config import ConfigError, load_saved_config
    path = Path(directory) / "config.yaml"
    if not path.exists():
        raise ResultsDirError(f"{directory}: config.yaml is missing")
    try:
        return load_saved_config(path)
    except ConfigError as error:
        raise ResultsDirError(str(error)) from None


def _mapping(path: Path) -> dict:
    """A JSON mapping the project saved, {} when the file is missing.

    Raises:
        DamagedFileError: when it is there but not a JSON mapping.
    """
    if not path.exists():
        return {}
    data = read_json(path)
    if not isinstance(data, dict):
        raise DamagedFileError(f"{path}: damaged (not a JSON mapping)")
    return data


def _load(path: Path):
    return saved_config(path)


def _family_text(config) -> str:
    family = config.family
    if family.name == "bilinear":
        text = "bilinear (1 via point at T/2)"
    else:
        text = f"multisegment, {family.via_points} via point(s)"
    if family.blend_bounds is not None:
        text += f", blend searched in [{_g(family.blend_bounds[0])}, {_g(family.blend_bounds[1])}] s"
    else:
        text += f", blend {_g(family.blend_duration)} s"
    if family.segment_weight_bounds is not None:
        text += ", segment durations searched"
    return text


def _run_sections(directory: Path) -> list[str]:
    from .table1 import compute_table1
    config = _load(directory)
    manifest = _mapping(directory / "manifest.json")
    best = _mapping(directory / "best.json")
    summary = manifest.get("summary", {})
    algorithm = config.algorithm
    budget = (f"{algorithm.evaluations} draws in batches of {algorithm.batch_size}"
              if algorithm.name == "random" else
              f"population {algorithm.population}, {algorithm.generations} generations")
    lines = [f"# Run `{config.name}`", "",
             *_table(["setting", "value"], [
                 ["algorithm", f"{algorithm.name} ({budget})"],
                 ["family", _family_text(config)],
                 ["task", f"{list(config.task.start_deg)} deg to {list(config.task.end_deg)} deg "
                          f"in {_g(config.task.duration)} s, N = {config.task.steps} steps"],
                 ["torque limit (Nm)", str(list(algorithm.torque_limit))
                  if algorithm.torque_limit else "none"],
                 ["seed", str(config.seed)],
                 ["evaluations", _g(summary.get("evaluations", best.get("evaluations")), 6)],
                 ["wall time (s)", _g(summary.get("wall_time", _last_wall_time(directory)), 3)],
                 ["completed", str(manifest.get("completed", False)).lower()],
             ])]
    if best.get("total_work") is None:
        message = best.get("message", "no best solution recorded (the run has not finished)")
        lines += ["## Best solution", "", f"{message[:1].upper()}{message[1:]}.", ""]
        return lines
    robot, task = config.robot_model(), config.task_model()
    techniques = compute_table1(robot, task, config.table1.blend_duration,
                                np.radians(config.table1.bilinear_midpoint_deg))
    reference = techniques["linear"][3]
    header = ["trajectory", "W1 (J)", "W2 (J)", "W3 (J)", "W (J)", "max Γ1 (Nm)", "max Γ2 (Nm)",
              "max Γ3 (Nm)", "W / W(linear)"]
    fine = best["fine_grid"]

    def row(label, work, peaks):
        total = float(np.sum(work))
        return [label, *map(_g, work), _g(total), *map(_g, peaks), f"{total / reference:.3f}"]

    rows = [row(f"**best, N = {task.steps}**", best["work"], best["peak_torque"]),
            row(f"best, N = {fine['steps']} (finer grid)", fine["work"], fine["peak_torque"])]
    rows += [row(name, values[:3], values[4:]) for name, values in techniques.items()]
    lines += ["## Best solution (lowest total work)", "",
              f"Its total work on the {config.refine_factor} times finer grid differs by "
              f"{fine['relative_difference']:+.2%}. The paper's techniques are computed on the same "
              f"task and grid (linear and bilinear blends of {_g(config.table1.blend_duration)} s).",
              "", *_table(header, rows)]
    lines += _genes_table(config, best["genes"])
    lines += _front_table(directory)
    return lines


def _last_wall_time(directory: Path) -> float | None:
    path = directory / "convergence.csv"
    rows = read_csv(path) if path.exists() else []
    return float(rows[-1]["wall_time"]) if rows and rows[-1].get("wall_time") else None


def _genes_table(config, genes: dict[str, float]) -> list[str]:
    task = config.task_model()
    n_joints = task.n_joints
    start, displacement = np.degrees(task.start), np.degrees(task.displacement)
    rows = []
    for k in range(config.family.via_points if config.family.name != "bilinear" else 1):
        fractions = [genes.get(f"via{k + 1}_theta{i + 1}") for i in range(n_joints)]
        if None in fractions:
            continue
        angles = start + np.array(fractions) * displacement
        rows.append([f"via {k + 1}", *(f"{a:.2f} ({f:+.3f})" for a, f in zip(angles, fractions))])
    lines = []
    if rows:
        lines += ["Via points of the best solution, in degrees (and as fractions of each joint's "
                  "start-to-end displacement):", "",
                  *_table(["", *(f"θ{i + 1} (deg)" for i in range(n_joints))], rows)]
    extra = [f"{name} = {_g(value)}" for name, value in genes.items()
             if not name.startswith("via")]
    if "blend_duration" not in genes:
        extra.insert(0, f"blend duration = {_g(config.family.blend_duration)} s (fixed)")
    else:
        extra = [e + (" s" if e.startswith("blend_duration") else "") for e in extra]
    if extra:
        lines += ["Other genes: " + ", ".join(extra) + ".", ""]
    return lines


def _front_table(directory: Path) -> list[str]:
    path = directory / "pareto.csv"
    if not path.exists():
        return []
    rows = read_csv(path)
    if not rows:
        return []
    front = np.array([[float(r["work"]), float(r["peak_torque"])] for r in rows])
    chosen = {"best_work": int(np.argmin(front[:, 0])),
              "lowest_peak": int(np.argmin(front[:, 1]))}
    knee = knee_index(front)
    if knee is not None:
        chosen["knee"] = knee
    table = [[SOLUTION_LABELS[name], _g(front[i, 0]), _g(front[i, 1])]
             for name, i in sorted(chosen.items(), key=lambda kv: SOLUTIONS.index(kv[0]))]
    return ["## Front", "", f"{len(front)} non-dominated feasible evaluations, "
            f"from {_g(front[:, 0].min())} to {_g(front[:, 0].max())} J of work and from "
            f"{_g(front[:, 1].min())} to {_g(front[:, 1].max())} Nm of peak torque.", "",
            *_table(["solution", "W (J)", "peak torque (Nm)"], table)]


def _table1_sections(directory: Path) -> list[str]:
    config = _load(directory)
    lines = [f"# Table 1 run `{config.name}`", ""]
    markdown = directory / "table1.md"
    if markdown.exists():
        lines += _demote(markdown.read_text()) + [""]
    return lines


def _batch_sections(directory: Path) -> list[str]:
    lines = [f"# Batch `{directory.resolve().name}`", ""]
    summary = directory / "summary.md"
    if summary.exists():
        lines += _demote(summary.read_text()) + [""]
    rows = []
    for run in batch_runs(directory):
        manifest = _mapping(run / "manifest.json")
        figures = manifest.get("summary", {})
        relative = run.relative_to(directory).as_posix()
        link = f"[report]({relative}/report.md)" if (run / "report.md").exists() else "-"
        rows.append([run.parent.name, run.name.partition("-")[2], _g(figures.get("best_work")),
                     _g(figures.get("best_work_peak_torque")), _g(figures.get("hypervolume")),
                     _g(figures.get("evaluations"), 6),
                     "yes" if manifest.get("completed") else "no", f"`{relative}`", link])
    if rows:
        lines += ["## Runs", "", *_table(["group", "seed", "best W (J)", "its peak torque (Nm)",
                                          "hypervolume (J Nm)", "evaluations", "completed",
                                          "directory", "report"], rows)]
    return lines


def write_report(directory: str | Path) -> Path:
    """Write ``directory/report.md`` (atomically) and return its path.

    Raises:
        ResultsDirError: if ``directory`` is not a results directory.
    """
    directory = Path(directory)
    kind = kind_of(directory)
    sections = {RUN: _run_sections, TABLE1: _table1_sections, BATCH: _batch_sections}[kind]
    lines = sections(directory)
    lines += ["## Figures", "", *_figures_markdown(directory, kind),
              "---", "", "Written by `search plot DIR` from the saved files alone (trajectories "
              "are rebuilt from config.yaml and the saved genes); run it again to redraw.", ""]
    path = directory / "report.md"
    atomic_write_text(path, "\n".join(lines))
    return path
