"""An interactive front explorer: one self-contained ``report.html`` beside ``report.md``.

``write_explorer(DIR)`` writes ``DIR/report.html`` for a run directory or a batch directory (the
fronts of every run, coloured by config). The page needs no server and no network: its data are
embedded as JSON, its code is vanilla JavaScript drawing inline SVG, and it references no external
script, style sheet or font, so it works when opened from ``file://``. It shows:

* the front, the first objective against the second on log axes (their axis labels: total
  work W (J) against peak torque (Nm) for the paper's pair), with the paper's four
  techniques and, where a bound holds, the lower bound on W (the run's, as the figures) as a line;
  hovering a point shows its W, W / bound and its peak torque per joint;
* for the clicked point (or technique): its numbers (W, W per joint, peaks per joint, genes) in a
  detail panel, its joint angles, speeds, torques and power against time (one panel per joint and
  quantity, each with its own scale: joint 3's torque is ten times smaller than the others), and
  an animated stick figure of the arm;
* the convergence of every run (best W against evaluations), and each run's config.yaml.

Time histories are those of the history CSVs and figures, computed here in one vectorised call
per run for all its front points (:meth:`search.problem.problem.Problem.histories`: exact states
for the spline and dense families, forward differences completed by the rest at T for the
others; the techniques' from ``search.results.reader``), over the whole motion, decimated to about
``HISTORY_SAMPLES`` samples and rounded to ``DIGITS`` significant digits to keep the file small.
The numbers of the detail panel (W, per-joint work and peaks) are the objectives' values, those
of ``pareto.csv``, not the decimated curves'.

The page writes the curves and a spatial arm's frame origins as integers (:func:`page_data`,
decoded by the page's script as by :func:`decode_page_data`): each curve (one joint's angle,
speed, torque or power along one motion) as multiples of its own scale, its largest magnitude
over ``CURVE_STEPS``, and the frame origins in units of 10^-FRAME_DECIMALS m; a number then
takes 2 to 6 characters instead of up to 10 (``0.0001234,``): the pages of results/ur5_front
and results/panda_front, 2.80 and 2.72 MB with the values as decimals, are 1.77 and 1.74 MB
for the same points and curves.
"""
from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from search.dynamics.measures import OBJECTIVES
from search.figures.style import TECHNIQUE_COLORS, algorithm_color
from search.figures.trajectory import is_spatial
from search.results.files import atomic_write_text
from search.results.reader import TABLE1, Batch, Folder, ResultsDirError, Run, kind_of, load

__all__ = ["write_explorer", "explorer_data", "explorer_html", "decimate", "round_significant",
           "script_json", "axis_labels", "plain_text", "arm_frames", "page_data",
           "decode_page_data", "fixed_point", "HISTORY_SAMPLES", "DIGITS", "FRAME_SAMPLES",
           "CURVE_STEPS"]

#: Target number of samples of each embedded time history (the result has 1 to 2 times as many):
#: enough for the panels' width, and four curves a joint of a 130-point front stay under 2 MB.
HISTORY_SAMPLES = 120
#: Significant digits of the embedded time histories.
DIGITS = 4
#: The page writes each curve as integers in [-CURVE_STEPS, CURVE_STEPS] times the curve's own
#: scale (:func:`fixed_point`): 4 digits of its largest magnitude.
CURVE_STEPS = 10**DIGITS - 1

#: Instants of each motion at which a spatial arm's frame origins are embedded (the animated
#: 3-D view draws the arm at the one nearest the time shown): 40 x (J + 2) points a motion.
FRAME_SAMPLES = 40
#: The embedded frame origins are rounded to this many decimals of a metre (0.1 mm).
FRAME_DECIMALS = 4

#: Front points of a page whose time histories are embedded, over all its runs (each run keeps
#: at least its chosen solutions): a front of 20 000 points would make a page of gigabytes.
EMBEDDED_POINTS = 2000
#: Joint histories (one joint's four curves, about 2 x HISTORY_SAMPLES samples each) a run
#: embeds at most: 390, 130 points of a 3-joint arm, 65 of a UR5's 6 joints, so that a run's
#: page stays under 2 MB however many joints its arm has (each joint's curves cost the
#: same; a spatial arm's frame origins add a third).
EMBEDDED_JOINT_HISTORIES = 390
#: Front points whose histories are computed in one vectorised call (bounds the memory).
HISTORY_CHUNK = 64

#: Colours of a batch's configs (groups), in order; none is a technique's colour.
GROUP_COLORS = ("#ff7f0e", "#17becf", "#7f7f7f", "#8c564b", "#e377c2", "#bcbd22", "#1b4f72",
                "#b9770e", "#000000", "#7b241c")
#: SVG marker of each technique on the front.
TECHNIQUE_SHAPES = {"a+a-": "square", "cos_var": "diamond", "linear": "triangle-up",
                    "bilinear": "triangle-down"}


# ------------------------------------------------------------------------------ numbers


def round_significant(values: np.ndarray, digits: int = DIGITS) -> np.ndarray:
    """``values`` rounded to ``digits`` significant digits, elementwise.

    Each result is the double nearest to a ``digits``-digit decimal, so its shortest repr (what
    JSON gets) has at most ``digits`` digits. Zeros and non-finite values pass unchanged.
    """
    x = np.asarray(values, dtype=float)
    finite = np.isfinite(x) & (x != 0)
    magnitude = np.floor(np.log10(np.abs(np.where(finite, x, 1.0))))
    # Clipped so that 10**exponent stays finite (values below 1e-300 round to zero).
    exponent = np.clip(digits - 1 - magnitude, -300, 300).astype(int)
    # One exact power of ten per value and a single division or multiplication by it, so the
    # result is the correctly rounded decimal (multiplying by an inexact 10**-k would not be).
    up = np.round(x * 10.0 ** np.clip(exponent, 0, None)) / 10.0 ** np.clip(exponent, 0, None)
    down = np.round(x / 10.0 ** np.clip(-exponent, 0, None)) * 10.0 ** np.clip(-exponent, 0, None)
    return np.where(finite, np.where(exponent >= 0, up, down), x)


def decimate(t: np.ndarray, history: dict[str, np.ndarray],
             target: int = HISTORY_SAMPLES) -> dict[str, np.ndarray]:
    """Time histories thinned to about ``target`` samples, keeping the torque and power peaks.

    The n samples are cut into S = ceil(n / k) bins of k = max(1, n // target) samples (the last
    bin padded with its final sample). Each bin is drawn at one sample's time, with the angle
    and speed of that sample: its middle sample, but the motion's first sample for the first
    bin and its last (t = T) for the last, so the curves span the whole motion. Torque and power
    are the bin's largest-magnitude values, so the short spikes of brief blends survive and
    every series keeps its exact peak.

    Args:
        t: sample times in s, shape (n,).
        history: ``q`` (rad), ``torque`` (Nm), ``power`` (W), and optionally ``qd`` (rad/s),
            each (P, n, J).
        target: wanted number of samples.

    Returns:
        ``t`` (S,) and ``q``, ``torque``, ``power`` (and ``qd``) of shape (P, S, J).
    """
    n = t.shape[0]
    k = max(1, n // target)
    bins = -(-n // k)
    drawn = np.minimum(np.arange(bins) * k + k // 2, n - 1)
    drawn[0], drawn[-1] = 0, n - 1
    out = {"t": t[drawn]}
    for name in ("q", "qd"):
        if name in history:
            out[name] = history[name][:, drawn]
    for name in ("torque", "power"):
        values = history[name]
        padded = np.pad(values, ((0, 0), (0, bins * k - n), (0, 0)), mode="edge")
        grouped = padded.reshape(values.shape[0], bins, k, values.shape[2])
        largest = np.abs(grouped).argmax(axis=2)[:, :, None, :]
        out[name] = np.take_along_axis(grouped, largest, axis=2)[:, :, 0, :]
    return out


def _finite_list(values: np.ndarray) -> list:
    """A list for JSON, None where not finite (JSON has no NaN)."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


#: The embedded time histories, as (P, J, S) lists.
CURVES = ("q", "qd", "torque", "power")


def _series_arrays(history: dict[str, np.ndarray], work: np.ndarray,
                   peak: np.ndarray, decimated: bool = False) -> dict:
    """Per-joint objectives and decimated histories of trajectories, ready for JSON.

    Args:
        history: their time histories (``search.problem.problem.Problem.histories`` or
            ``search.dynamics.inverse.sampled_history``), ``t`` (n,) and each quantity (P, n, J).
        work, peak: their per-joint work (J) and peaks (Nm), (P, J) each: the objectives'
            values, not the decimated curves'.

    Returns:
        JSON-ready lists: ``work_joint`` and ``peak_joint`` (P, J), ``t`` (S,), and ``q``,
        ``qd``, ``torque``, ``power`` as (P, J, S): joint-major, so each curve is one flat list.
    """
    thin = history if decimated else decimate(np.asarray(history["t"]), history)
    curves = {name: round_significant(np.swapaxes(thin[name], 1, 2)).tolist() for name in CURVES}
    return {"work_joint": np.asarray(work).tolist(), "peak_joint": np.asarray(peak).tolist(),
            "t": round_significant(thin["t"]).tolist(), **curves}


def arm_frames(robot, q: np.ndarray, samples: int = FRAME_SAMPLES) -> dict:
    """What the page draws a spatial arm from: its frame origins at a few instants.

    Args:
        robot: a :class:`search.dynamics.spatial.SpatialArm`.
        q: decimated joint angles in rad, (P, S, J) (the embedded histories' samples).
        samples: how many of the S instants to keep, evenly spread, the first and the last
            among them.

    Returns:
        JSON-ready lists: ``frame_index`` (F,), the kept instants as indices into the embedded
        ``t``; ``frames`` (P, F, J + 2, 3), ``robot.frame_origins`` in m (the base, each
        joint's origin, the tip) rounded to FRAME_DECIMALS decimals.
    """
    q = np.asarray(q, dtype=float)
    count = q.shape[1]
    index = np.unique(np.round(np.linspace(0, count - 1, min(samples, count))).astype(int))
    points = np.round(robot.frame_origins(q[:, index]), FRAME_DECIMALS) + 0.0   # no -0.0
    return {"frame_index": index.tolist(), "frames": points.tolist()}


def _arm_data(robot, q: np.ndarray) -> dict:
    """The arm's part of a series: a planar arm's link lengths (the page computes its
    joints from the angles), or a spatial arm's :func:`arm_frames` of the angles q (P, S, J)."""
    if is_spatial(robot):
        return {"lengths": None, **arm_frames(robot, q)}
    return {"lengths": list(robot.lengths)}


def shown_points(size: int, choices: dict[str, int], limit: int) -> np.ndarray:
    """Indices of the front points a page embeds, increasing: all of a front of at most
    ``limit`` points, else ``limit`` of them evenly spread along the front (ordered by work)
    with the chosen solutions (``choices``: name -> index) always among them."""
    if size <= limit:
        return np.arange(size)
    spread = np.round(np.linspace(0, size - 1, max(limit, 2))).astype(int)
    return np.unique(np.concatenate([spread, np.array(list(choices.values()), dtype=int)]))


def _histories(problem, genomes: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray]:
    """Decimated histories and per-joint objectives of genomes (P, D), HISTORY_CHUNK at a time,
    so that only a chunk's full-grid histories are ever in memory."""
    parts, works, peaks = [], [], []
    for start in range(0, genomes.shape[0], HISTORY_CHUNK):
        chunk = genomes[start:start + HISTORY_CHUNK]
        evaluation = problem.evaluate(chunk).evaluation
        history = problem.histories(chunk)
        parts.append(decimate(np.asarray(history["t"]), history))
        works.append(evaluation.work)
        peaks.append(evaluation.peak_torque)
    thin = {"t": parts[0]["t"]}
    thin.update({name: np.concatenate([part[name] for part in parts]) for name in parts[0]
                 if name != "t"})
    return thin, np.concatenate(works), np.concatenate(peaks)


def _run_series(run: Run, group: str, seed: int | None, color: str,
                bound: float | None, limit: int = EMBEDDED_POINTS) -> dict:
    """Everything the page shows of one run, with at most about ``limit`` of its front points,
    and at most EMBEDDED_JOINT_HISTORIES / J of them (:func:`shown_points`)."""
    config = run.config
    task, robot = config.task_model(), config.robot_model()
    problem = run.problem
    limit = min(limit, max(1, EMBEDDED_JOINT_HISTORIES // robot.n_joints))
    shown = shown_points(run.front.shape[0], run.choices, limit)
    position = {int(index): place for place, index in enumerate(shown)}
    series = {
        "kind": "run", "name": config.name if seed is None else f"{group}, seed {seed}",
        "group": group, "seed": seed, "color": color, "algorithm": run.algorithm,
        "bound": bound, **_arm_data(robot, np.zeros((0, 1, robot.n_joints))),
        "duration": task.duration, "config_text": run.config_text,
        "gene_names": problem.gene_names,
        "work": run.front[shown, 0].tolist(), "peak": run.front[shown, 1].tolist(),
        "genes": run.front_genes[shown].tolist(), "front_size": int(run.front.shape[0]),
        "choices": {name: position[index] for name, index in run.choices.items()},
        "convergence": {name: _finite_list(run.convergence[name])
                        for name in ("evaluations", "best_work") if name in run.convergence},
        "work_joint": [], "peak_joint": [], "t": [], **{name: [] for name in CURVES},
    }
    if shown.size:
        # The problem's objectives and time histories, those of pareto.csv and the history CSVs.
        thin, work, peak = _histories(problem, run.front_genes[shown])
        series.update(_series_arrays(thin, work, peak, decimated=True))
        series.update(_arm_data(robot, thin["q"]))
    return series


def _technique_series(run: Run, bound: float | None) -> dict:
    """The paper's four techniques on a run's task, as one more series of points."""
    config = run.config
    task, robot = config.task_model(), config.robot_model()
    motions = run.techniques
    names = list(motions)
    history = {name: np.stack([motions[n].history[name] for n in names]) for name in CURVES}
    history["t"] = motions[names[0]].history["t"]
    arrays = _series_arrays(history, np.stack([motions[n].work for n in names]),
                            np.stack([motions[n].peak for n in names]))
    arm = _arm_data(robot, np.swapaxes(np.asarray(arrays["q"], dtype=float), 1, 2))
    return {
        "kind": "techniques", "name": "the paper's techniques", "group": "techniques",
        "seed": None, "color": "#555555", "bound": bound, **arm,
        "duration": task.duration, "config_text": None, "gene_names": [],
        "work": [motions[n].total_work for n in names],
        "peak": [motions[n].max_peak for n in names],
        "genes": [[] for _ in names], "choices": {}, "labels": names,
        "colors": [TECHNIQUE_COLORS[n] for n in names],
        "shapes": [TECHNIQUE_SHAPES.get(n, "square") for n in names],
        "convergence": {}, **arrays,
    }


def _explorable(folder: str | Path | Folder) -> Run | Batch:
    """The run or batch to explore (loaded when given as a path).

    Raises:
        ResultsDirError: for a Table 1 folder (refused before it is read) or no results folder.
    """
    kind = kind_of(folder) if isinstance(folder, (str, Path)) else folder.kind
    if kind == TABLE1:
        path = folder if isinstance(folder, (str, Path)) else folder.path
        raise ResultsDirError(f"{path}: a Table 1 run has no front to explore; "
                              f"report.html is written for search runs and batches")
    return load(folder) if isinstance(folder, (str, Path)) else folder


#: Plain-text forms of the mathtext in the objectives' axis titles (the page has no TeX).
_PLAIN = {"$_i$": "\u1d62", "$_t$": "\u209c", "$": ""}


def plain_text(text: str) -> str:
    """An axis title without mathtext: ``max$_i$`` is ``maxᵢ``."""
    for old, new in _PLAIN.items():
        text = text.replace(old, new)
    return text


def axis_labels(objectives) -> dict[str, str]:
    """The explorer's axis labels of a pair of objectives (names of ``OBJECTIVES``): the
    front's ``x`` and ``y``, and the convergence panel's ``convergence`` (its first)."""
    x, y = (plain_text(OBJECTIVES[name].axis()) for name in objectives)
    return {"x": x, "y": y, "convergence": f"best {x}"}


def explorer_data(folder: str | Path | Folder) -> dict:
    """The data embedded in ``report.html`` of a run or batch (see the module doc).

    Args:
        folder: the folder as ``search.results.reader`` loaded it, or its path (then loaded here).

    Raises:
        ResultsDirError: if ``folder`` is neither a run nor a batch (a Table 1 run has no
            front to explore).
    """
    folder = _explorable(folder)
    kind = folder.kind
    if isinstance(folder, Run):
        run = folder
        entries = [(run, run.config.name, None, algorithm_color(run.algorithm))]
        title = f"Run {run.config.name}"
    elif isinstance(folder, Batch):
        entries = []
        for index, group in enumerate(folder.groups):
            color = GROUP_COLORS[index % len(GROUP_COLORS)]
            for run in group.runs:
                seed = run.path.name.partition("-")[2]
                entries.append((run, group.name, int(seed) if seed.isdigit() else seed, color))
        title = f"Batch {folder.name}"
    runs = [entry[0] for entry in entries]
    bounds = [run.bound for run in runs]   # the figures' bound: best.json's, else computed
    limit = max(1, EMBEDDED_POINTS // len(entries))
    series = [_run_series(run, group, seed, color, bound, limit)
              for (run, group, seed, color), bound in zip(entries, bounds)]
    first = runs[0].config
    same_task = all((r.config.robot, r.config.task, r.config.table1)
                    == (first.robot, first.task, first.table1) for r in runs)
    series.append(_technique_series(runs[0], bounds[0]))
    return {
        "title": title, "kind": kind, "robot": first.robot_model().name,
        "joints": first.task_model().n_joints, "spatial": is_spatial(first.robot_model()),
        "technique_note": "" if same_task else f"techniques on the task of {series[0]['name']}",
        "axes": axis_labels(first.objectives),
        "series": series,
    }


# ------------------------------------------------------------------------------ page


def fixed_point(values: np.ndarray, steps: int = CURVE_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """Curves (..., S) as integers times one scale per curve (along the last axis).

    Returns:
        (units, scales): ``scales`` (...,) the curves' largest finite magnitudes over ``steps``
        (0 for a curve of zeros), ``units`` (..., S) round(values / scale), integers in
        [-steps, steps] as floats (non-finite values kept as they are, 0 where the scale is
        0): units * scales is each value to within half a scale.
    """
    values = np.asarray(values, dtype=float)
    finite = np.isfinite(values)
    scales = np.abs(np.where(finite, values, 0.0)).max(axis=-1, initial=0.0) / steps
    divisor = np.where(scales > 0, scales, 1.0)[..., None]
    units = np.where(finite, np.round(values / divisor), values)
    return units, scales


def _integer_list(units: np.ndarray) -> list:
    """Integral floats as a (nested) list of ints for JSON; non-finite values stay floats (so
    that JSON refuses them, as it refuses any non-finite number of the page)."""
    finite = np.isfinite(units)
    if finite.all():
        return units.astype(np.int64).tolist()
    mixed = units.astype(object)
    mixed[finite] = [int(unit) for unit in units[finite]]
    return mixed.tolist()


def page_data(data: dict) -> dict:
    """``data`` (from :func:`explorer_data`) as the page embeds it: in each series, the curves
    ``q``, ``qd``, ``torque``, ``power`` (P, J, S) as integers by :func:`fixed_point`, their
    scales (P, J) in ``scales`` by name, and a spatial arm's ``frames`` as integers in units of
    10^-``frame_decimals`` m (FRAME_DECIMALS); everything else as it is. ``data`` is not
    changed. :func:`decode_page_data` (and the page's script) undo it."""
    out = dict(data)
    out["series"] = []
    for series in data["series"]:
        series = dict(series)
        scales = {}
        for name in CURVES:
            values = np.asarray(series[name], dtype=float)
            if values.ndim != 3:          # no motion embedded: nothing to scale
                continue
            units, scale = fixed_point(values)
            series[name] = _integer_list(units)
            scales[name] = scale.tolist()
        series["scales"] = scales
        if series.get("frames") is not None:
            series["frames"] = _integer_list(np.round(np.asarray(series["frames"], dtype=float)
                                                      * 10.0**FRAME_DECIMALS))
            series["frame_decimals"] = FRAME_DECIMALS
        out["series"].append(series)
    return out


def decode_page_data(data: dict) -> dict:
    """The page's embedded data (``JSON.parse`` of it) decoded as its script decodes it: each
    curve's integers times its scale, frame origins divided by 10^``frame_decimals``: the values
    of :func:`explorer_data` to within half a curve's scale (the frame origins exactly)."""
    out = dict(data)
    out["series"] = []
    for series in data["series"]:
        series = dict(series)
        for name, scale in series.get("scales", {}).items():
            series[name] = (np.asarray(series[name], dtype=float)
                            * np.asarray(scale, dtype=float)[..., None]).tolist()
        if "frame_decimals" in series:
            series["frames"] = (np.asarray(series["frames"], dtype=float)
                                / 10.0**series["frame_decimals"]).tolist()
        out["series"].append(series)
    return out


def script_json(data) -> str:
    """JSON text safe inside an HTML ``<script>`` element.

    ``<``, ``>`` and ``&`` are written as JSON escapes (``\\u003c``...), so no string in the data
    (a name holding ``</script>`` or ``<!--``) can end or alter the element; the text still
    parses to the same data with ``JSON.parse`` or ``json.loads``.
    """
    text = json.dumps(data, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def _asset(name: str) -> str:
    """The text of ``search/figures/assets/NAME``, a file of the page's style, markup or code."""
    return resources.files("search.figures").joinpath("assets", name).read_text(encoding="utf-8")


def explorer_html(data: dict) -> str:
    """The whole page for ``data`` (from :func:`explorer_data`): the style sheet, body and script
    of ``search/figures/assets/`` around the data (as :func:`page_data` writes it), all inline
    so the page needs no other file."""
    return "".join([
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n",
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n",
        "<title>", html.escape(data["title"]), " - front explorer</title>\n",
        "<style>\n", _asset("explorer.css"), "</style>\n</head>\n<body>\n",
        _asset("explorer_body.html"),
        "<script type=\"application/json\" id=\"explorer-data\">",
        script_json(page_data(data)),
        "</script>\n<script>\n", _asset("explorer.js"), "</script>\n</body>\n</html>\n",
    ])


def write_explorer(folder: str | Path | Folder) -> Path:
    """Write ``report.html`` of a run or batch, the interactive front explorer, atomically.

    Args:
        folder: a run or a batch as ``search.results.reader`` loaded it, or its path.

    Returns:
        The path of the page.

    Raises:
        ResultsDirError: if ``folder`` is neither a run nor a batch.
    """
    folder = _explorable(folder)
    page = explorer_html(explorer_data(folder))
    path = folder.path / "report.html"
    atomic_write_text(path, page)
    return path

