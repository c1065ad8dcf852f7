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

Figures are the files ``search.plots`` wrote into ``DIR/plots/``, every one of them (``search
plot --solution`` figures included), embedded by relative path (PNG, else SVG or GIF; a PDF is
linked). A folder inside a ``search reproduce`` folder (``results/paper/*``) is committed, with
only its tables, reports and PNG/SVG/PDF figures (see ``.gitignore``), so its report links
nothing else: no GIF and no run folder. This module needs no plotting library; it also holds
what ``search.plots`` and the report share: the kind of a directory, the runs of a batch, the
knee of a front, and every figure's caption.
"""
from __future__ import annotations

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
                   "task (dashed) and the lower bound on W (dotted), each labelled; below, the "
                   "hypervolume of the front found so far and its reference point.",
    "pareto": "Front of every feasible evaluation: total work against peak torque, both on log "
              "scales. The paper's techniques, the lowest-work point and the knee (with their "
              "W / bound), the lower bound on W (dotted) and the hypervolume reference are "
              "marked.",
    "compare_techniques": "Joint angles, speeds and cumulative work per joint, against time, "
                          "beside the paper's techniques on the same task.",
    "table1_bars": "Table 1: our values (solid) beside the paper's (hatched), per technique; "
                   "labels give our relative deviation.",
    "batch_convergence": "Median across seeds of the best total work (top; the paper's "
                         "techniques dashed, the lower bound on W dotted) and of the "
                         "hypervolume (bottom, drawn only when every run has the same "
                         "reference point) against evaluations, with interquartile bands, one "
                         "line per group.",
    "batch_final": "Final best total work of every run (dots, log scale), per group, with the "
                   "median (bar), the paper's techniques (dashed) and the lower bound on W "
                   "(dotted).",
    "batch_pareto": "Fronts of every group (the non-dominated set of its seeds' fronts, lines; "
                    "each seed's front, faint dots) on log scales, with the paper's techniques "
                    "and the lower bound on W (dotted).",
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
        return (f"Time histories of {_solution_text(name)}: joint angles, joint speeds, and the "
                f"torque of each joint in a panel of its own scale (as the paper's Figs. 2-16; "
                f"below it, zoomed, when the blends' spikes dwarf the rest). Shaded: the "
                f"parabolic blends (when they overlap or cover most of the motion, dotted lines "
                f"mark their centres instead).")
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


#: What a curated folder's report may link: the files .gitignore keeps in results/paper/ (its
#: tables and reports, and the PNG, SVG and PDF figures of plots/; never a GIF or a run folder).
COMMITTED_FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def curated(directory: str | Path) -> bool:
    """True for a folder inside a ``search reproduce`` folder (as ``results/paper/algorithms``):
    its report is committed, so it links only the files that are committed with it."""
    from .results import read_manifest
    manifest = read_manifest(Path(directory).resolve().parent)
    return manifest is not None and manifest.get("kind") == "reproduce"


def _figures_markdown(directory: Path, kind: str) -> list[str]:
    lines = []
    committed_only = curated(directory)
    for stem, main, files in figure_files(directory):
        relative = main.relative_to(directory).as_posix()
        text = caption(stem, kind)
        if committed_only:
            files = [p for p in files if p.suffix in COMMITTED_FIGURE_SUFFIXES]
            if not files:
                lines += [f"* `{relative}` (not committed; `search reproduce` writes it): "
                          f"{text}", ""]
                continue
            main = files[0]
            relative = main.relative_to(directory).as_posix()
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


def _bound_of(config, best: dict) -> float:
    """The lower bound on W (J) of a run's task: best.json's ``work_lower_bound``, else
    computed (:func:`search.build.work_bound`)."""
    if best.get("work_lower_bound") is not None:
        return float(best["work_lower_bound"])
    from .build import work_bound
    return work_bound(config)


def _reference_of(config, best: dict) -> tuple[float, float]:
    """The hypervolume reference point (J, Nm) a run measured from."""
    if best.get("hypervolume_reference") is not None:
        return tuple(float(v) for v in best["hypervolume_reference"])
    from .build import hypervolume_reference
    return tuple(float(v) for v in hypervolume_reference(config))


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
    from .bound import not_applicable_reason
    return not_applicable_reason(config.robot_model()) or "-"


def _torque_limits_of(config) -> list[float] | None:
    """Per-joint torque limits in Nm: the tighter of the robot's and the algorithm's."""
    given = [np.asarray(v, dtype=float) for v in (config.robot.torque_limits,
                                                  config.algorithm.torque_limit)
             if v is not None]
    return [float(v) for v in np.minimum.reduce(given)] if given else None


def _arm_text(config) -> str:
    robot = config.robot
    parts = [f"{robot.name}, {len(robot.masses)} links"]
    parts.append(f"gravity {_g(robot.gravity)} m/s² (vertical plane)" if robot.gravity
                 else "horizontal plane")
    if robot.payload_mass:
        parts.append(f"payload {_g(robot.payload_mass)} kg")
    if robot.joint_limits_deg is not None:
        parts.append("joint limits " + ", ".join(f"[{_g(lo)}, {_g(hi)}]"
                                                 for lo, hi in robot.joint_limits_deg) + " deg")
    return "; ".join(parts)


def _run_sections(directory: Path) -> list[str]:
    from .table1 import compute_table1
    config = _load(directory)
    manifest = _mapping(directory / "manifest.json")
    best = _mapping(directory / "best.json")
    summary = manifest.get("summary", {})
    algorithm = config.algorithm
    bound = _bound_of(config, best)
    reference = _reference_of(config, best)
    budget = (f"{algorithm.evaluations} draws in batches of {algorithm.batch_size}"
              if algorithm.name == "random" else
              f"population {algorithm.population}, {algorithm.generations} generations")
    limits = _torque_limits_of(config)
    n_joints = len(config.robot.masses)
    lines = [f"# Run `{config.name}`", "",
             *_table(["setting", "value"], [
                 ["arm", _arm_text(config)],
                 ["objectives", " against ".join(config.objectives)],
                 ["algorithm", f"{algorithm.name} ({budget})"],
                 ["family", _family_text(config)],
                 ["task", f"{list(config.task.start_deg)} deg to {list(config.task.end_deg)} deg "
                          f"in {_g(config.task.duration)} s, N = {config.task.steps} steps"],
                 ["torque limit (Nm)", str(limits) if limits else "none"],
                 ["hypervolume reference", f"({_g(reference[0])} J, {_g(reference[1])} Nm)"],
                 ["lower bound on W (d²/T²)", _bound_text(config, bound)],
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
    linear = techniques["linear"][n_joints]
    header = (["trajectory"] + [f"W{i + 1} (J)" for i in range(n_joints)] + ["W (J)"]
              + [f"max Γ{i + 1} (Nm)" for i in range(n_joints)] + ["W / W(linear)", "W / bound"])
    fine = best["fine_grid"]

    def row(label, work, peaks):
        total = float(np.sum(work))
        return [label, *map(_g, work), _g(total), *map(_g, peaks), f"{total / linear:.3f}",
                _ratio(total, bound)]

    rows = [row(f"**best, N = {task.steps}**", best["work"], best["peak_torque"]),
            row(f"best, N = {fine['steps']} (finer grid)", fine["work"], fine["peak_torque"])]
    rows += [row(name, values[:n_joints], values[n_joints + 1:])
             for name, values in techniques.items()]
    own_peak = summary.get("best_work_peak_torque", best.get("max_peak_torque"))
    lowest_peak = summary.get("lowest_peak_torque", _last_lowest_peak(directory))
    lines += ["## Best solution (lowest total work)", "",
              f"W = {_g(best['total_work'])} J, "
              + (f"{_ratio(best['total_work'], bound)} times the lower bound {_g(bound)} J"
                 if _ratio(best['total_work'], bound) != "-" else "with no lower bound to "
                 "compare with (see the settings)")
              + f"; its own peak torque is {_g(own_peak)} Nm "
              f"(`best_work_peak_torque`). The lowest peak torque of any feasible evaluation, "
              f"{_g(lowest_peak)} Nm (`lowest_peak_torque`), belongs to another solution as a "
              f"rule (see the front below).", "",
              f"Its total work on the {config.refine_factor} times finer grid differs by "
              f"{fine['relative_difference']:+.2%}. The paper's techniques are computed on the same "
              f"task and grid (linear and bilinear blends of {_g(config.table1.blend_duration)} s).",
              "", *_table(header, rows)]
    lines += _genes_table(config, best["genes"])
    lines += _front_table(directory, bound)
    return lines


def _last_wall_time(directory: Path) -> float | None:
    path = directory / "convergence.csv"
    rows = read_csv(path) if path.exists() else []
    return float(rows[-1]["wall_time"]) if rows and rows[-1].get("wall_time") else None


def _last_lowest_peak(directory: Path) -> float | None:
    path = directory / "convergence.csv"
    rows = read_csv(path) if path.exists() else []
    value = rows[-1].get("lowest_peak_torque") if rows else None
    return float(value) if value not in (None, "") else None


def reached_angles(config, genes: dict[str, float]) -> dict[str, np.ndarray]:
    """Where the arm of a genome's trajectory really goes, in degrees.

    The blends cut the corners, so the arm passes near, not through, its via points.

    Returns:
        ``via_times`` (K,) s, the via points' times; ``via_genes`` (K, J) deg, the via angles
        the genes ask for; ``at_via_times`` (K, J) deg, the angles at those times; ``low`` and
        ``high`` (J,) deg, the extremes of each joint's angle, and ``low_time``, ``high_time``
        (J,) s, when they are reached.
    """
    from .build import build_problem
    problem = build_problem(config)
    genome = np.array([float(genes[name]) for name in problem.gene_names])[None]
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


def _genes_table(config, genes: dict[str, float]) -> list[str]:
    task = config.task_model()
    n_joints = task.n_joints
    start, end = np.degrees(task.start), np.degrees(task.end)
    joints = [f"θ{i + 1} (deg)" for i in range(n_joints)]
    lines = []
    try:
        reached = reached_angles(config, genes)
    except (KeyError, AttributeError):   # genes of a family without via points: listed only
        reached = None
    if reached is not None and len(reached["via_times"]):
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
    if reached is not None:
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
    if "blend_duration" not in genes and config.family.name in ("bilinear", "multisegment"):
        extra.insert(0, f"blend duration = {_g(config.family.blend_duration)} s (fixed)")
    else:
        extra = [e + (" s" if e.startswith("blend_duration") else "") for e in extra]
    if extra:
        lines += ["Other genes: " + ", ".join(extra) + ".", ""]
    return lines


def _front_table(directory: Path, bound: float | None = None) -> list[str]:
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
    table = [[SOLUTION_LABELS[name], _g(front[i, 0]), _g(front[i, 1]), _ratio(front[i, 0], bound)]
             for name, i in sorted(chosen.items(), key=lambda kv: SOLUTIONS.index(kv[0]))]
    return ["## Front", "", f"{len(front)} non-dominated feasible evaluations, "
            f"from {_g(front[:, 0].min())} to {_g(front[:, 0].max())} J of work and from "
            f"{_g(front[:, 1].min())} to {_g(front[:, 1].max())} Nm of peak torque.", "",
            *_table(["solution", "W (J)", "peak torque (Nm)", "W / bound"], table)]


def _table1_sections(directory: Path) -> list[str]:
    from .build import work_bound
    config = _load(directory)
    lines = [f"# Table 1 run `{config.name}`", ""]
    markdown = directory / "table1.md"
    if markdown.exists():
        lines += _demote(markdown.read_text()) + [""]
    table = directory / "table1.csv"
    rows = read_csv(table) if table.exists() else []
    if rows and "W" in rows[0]:
        bound = work_bound(config)
        lines += ["## Against the lower bound on W", "",
                  f"No motion of this task can take less work than d²/T² = {_g(bound)} J "
                  f"(`search bound`: d is the kinetic-energy geodesic distance between the "
                  f"postures, T the duration).", "",
                  *_table(["technique", "W (J)", "W / bound"],
                          [[r["technique"], _g(r["W"]), _ratio(r["W"], bound)] for r in rows])]
    return lines


def _batch_sections(directory: Path) -> list[str]:
    lines = [f"# Batch `{directory.resolve().name}`", ""]
    summary = directory / "summary.md"
    if summary.exists():
        lines += _demote(summary.read_text()) + [""]
    committed_only = curated(directory)
    rows = []
    references: dict[tuple, list[str]] = {}
    for run in batch_runs(directory):
        manifest = _mapping(run / "manifest.json")
        figures = manifest.get("summary", {})
        best = _mapping(run / "best.json")
        relative = run.relative_to(directory).as_posix()
        try:
            references.setdefault(_reference_of(saved_config(run), best), []).append(
                run.parent.name)
        except ResultsDirError:
            pass
        link = (f"[report]({relative}/report.md)"
                if (run / "report.md").exists() and not committed_only else "-")
        rows.append([run.parent.name, run.name.partition("-")[2], _g(figures.get("best_work")),
                     _g(figures.get("best_work_peak_torque")),
                     _ratio(figures.get("best_work"), figures.get("work_lower_bound")),
                     _g(figures.get("hypervolume")), _g(figures.get("evaluations"), 6),
                     "yes" if manifest.get("completed") else "no", f"`{relative}`", link])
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
        parts = [f"({_g(point[0])} J, {_g(point[1])} Nm) for {', '.join(sorted(set(groups)))}"
                 for point, groups in references.items()]
        lines += [f"**The runs measure hypervolume from {len(references)} different reference "
                  f"points** ({'; '.join(parts)}): hypervolumes of different points do not "
                  f"compare, and the batch figures leave them out.", ""]
    if committed_only:
        lines += ["The run folders, their reports and the animations are not committed: "
                  "`search reproduce` writes them.", ""]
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
