"""The results-folder model: a run, Table 1 or batch folder, read once.

``load(DIR)`` reads the saved files of a results folder once into a :class:`Run`, a
:class:`Table1Run` or a :class:`Batch` (of :class:`Run` objects). The figures
(``search.figures``), ``report.md`` (``search.figures.report``) and ``report.html`` (``search.figures.explorer``)
are all drawn from that one object and never read those files again. What they compute from it
is computed on first use and kept: the paper's four techniques on the task (their trajectories
and objectives), the solutions of the front (lowest work, knee, lowest peak), and the problem
whose family turns genomes into trajectories and named parameters (``problem.decode``).

Kinds of folder:

* a run (``search run`` of a search config): ``config.yaml``, ``manifest.json``,
  ``convergence.csv``, ``pareto.csv``, ``best.json``;
* a Table 1 run: ``config.yaml``, ``table1.csv``, ``table1.md``;
* a batch: ``<group>/seed-<s>/`` runs, ``summary.md``.

Non-finite numbers of ``convergence.csv`` are no data (NaN in the arrays): ``best_work`` is
infinite until a generation holds a feasible genome, and ``median_work`` describes the feasible
genomes of a generation only.

This module needs no plotting library.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from search.config import RunConfig
from search.dynamics.measures import objective_columns
from search.config.build import build_problem, hypervolume_reference, work_bound
from search.dynamics.urdf import UrdfError
from search.problem.archive import LOG_COLUMNS
from search.problem.problem import Problem
from search.results.files import (SOLUTIONS, TOOL, DamagedFileError, csv_header, read_csv,
                                  read_json, read_manifest, read_text)
from search.results.motions import Motion, genome_motion, technique_motions

__all__ = ["RUN", "TABLE1", "BATCH", "SOLUTION_LABELS", "ResultsDirError", "Run", "Table1Run",
           "Group", "Batch", "load", "load_run", "load_table1", "load_batch", "as_folder",
           "kind_of", "batch_runs", "saved_config", "knee_index", "front_choices",
           "convergence_columns", "sorted_front", "torque_limits", "constrained", "curated"]

RUN, TABLE1, BATCH = "run", "table1", "batch"

SOLUTION_LABELS = {"best_work": "lowest work", "knee": "knee of the front",
                   "lowest_peak": "lowest peak torque"}


class ResultsDirError(ValueError):
    """A path that is not a run, Table 1 or batch directory, or lacks the files a figure needs."""


# ------------------------------------------------------------------------------ folders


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


def saved_config(directory: str | Path, text: str | None = None) -> RunConfig:
    """The config of a results directory, from its ``config.yaml``.

    The file is the resolved config the run was made with. When today's ``load_config`` refuses
    it (a check added to ``search.config`` after the run was saved), its keys are still read with
    their types and per-key checks, only the cross-key checks skipped: the files it made are to be
    drawn, not a new run started.

    ``text``: the file's content, when the caller has read it already.

    Raises:
        ResultsDirError: if there is no config.yaml, or it cannot be read even so.
    """
    from search.config import ConfigError, load_saved_config
    path = Path(directory) / "config.yaml"
    if text is None and not path.exists():
        raise ResultsDirError(f"{directory}: config.yaml is missing")
    try:
        return load_saved_config(path, text)
    except ConfigError as error:
        raise ResultsDirError(str(error)) from None


def curated(directory: str | Path) -> bool:
    """True for a folder inside a ``search reproduce`` folder (as ``results/paper/algorithms``):
    its report is committed, so it links only the files that are committed with it."""
    manifest = read_manifest(Path(directory).resolve().parent)
    return manifest is not None and manifest.get("kind") == "reproduce"


# ------------------------------------------------------------------------------ fronts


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


def front_choices(front: np.ndarray) -> dict[str, int]:
    """Row of ``front`` (F, 2) of each highlighted solution: the lowest-work one, the knee (for
    3 points or more) and the lowest peak; {} for an empty front."""
    if front.shape[0] == 0:
        return {}
    out = {"best_work": int(np.argmin(front[:, 0]))}
    knee = knee_index(front)
    if knee is not None:
        out["knee"] = knee
    out["lowest_peak"] = int(np.argmin(front[:, 1]))
    return out


# ------------------------------------------------------------------------------ limits


def torque_limits(config: RunConfig) -> tuple[float, ...] | None:
    """The per-joint torque limits (Nm) a run's solutions respect: the tighter of the robot's
    and the algorithm's (a Table 1 run has the robot's only); None without any."""
    limits = [config.robot_model().torque_limits]
    if config.job != "table1":
        limits.append(config.algorithm.torque_limit)
    given = [np.asarray(limit, dtype=float) for limit in limits if limit is not None]
    return tuple(float(v) for v in np.minimum.reduce(given)) if given else None


def constrained(config: RunConfig) -> bool:
    """Whether a search config asks for constraints: a torque limit (the algorithm's or the
    robot's) or the robot's joint or velocity limits."""
    robot = config.robot_model()
    return config.job != "table1" and (torque_limits(config) is not None
                                       or robot.joint_limits is not None
                                       or robot.velocity_limits is not None)


def _finite_or_none(value: float | None) -> float | None:
    """A bound that exists, or None (:func:`search.config.build.work_bound` gives NaN for none)."""
    return value if value is not None and np.isfinite(value) else None


# ------------------------------------------------------------------------------ reading


@contextlib.contextmanager
def _damaged(path: Path):
    """Turn what a damaged file raises while it is interpreted into one clear error."""
    try:
        yield
    except (KeyError, ValueError, TypeError, IndexError, AttributeError) as error:
        raise DamagedFileError(f"{path}: damaged or of another version "
                               f"({type(error).__name__}: {error})") from None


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


def _text(path: Path) -> str | None:
    return read_text(path) if path.exists() else None


def _floats(rows: list[dict[str, str]], column: str) -> np.ndarray:
    """A column as floats; empty and non-finite cells are no data (NaN)."""
    values = np.array([float(r[column]) if r.get(column) not in (None, "", "None") else np.nan
                       for r in rows], dtype=float)
    values[~np.isfinite(values)] = np.nan
    return values


# ------------------------------------------------------------------------------ runs


@dataclass(eq=False)
class Run:
    """A search run's folder, read back.

    Attributes:
        path: the folder.
        config: its config.yaml.
        manifest: manifest.json ({} when missing); its ``summary`` holds the final figures.
        convergence: convergence.csv by column, each an array over the logged generations
            (NaN: no data); {} without rows.
        front: pareto.csv's objectives, (F, 2): work J, peak Nm, by increasing work.
        front_genes: the genomes of the front, (F, D).
        best: best.json ({} when missing).
        problem: robot, task and family of the config; ``problem.decode`` and
            ``problem.trajectories`` turn genomes into named parameters and joint angles.
        config_text: config.yaml as saved (the explorer shows it).
        curated: inside a ``search reproduce`` folder (its report links committed files only).
    """

    path: Path
    config: RunConfig
    manifest: dict
    convergence: dict[str, np.ndarray]
    front: np.ndarray
    front_genes: np.ndarray
    best: dict
    problem: Problem
    config_text: str = ""
    curated: bool = False
    _motions: dict[str, Motion] = field(default_factory=dict, repr=False)

    kind = RUN
    job = "search"

    @property
    def family(self):
        """The trajectory family (``search.trajectories.registry.FAMILIES``) of the run."""
        return self.problem.family

    @property
    def algorithm(self) -> str:
        return self.config.algorithm.name

    @property
    def summary(self) -> dict:
        return self.manifest.get("summary", {})

    @property
    def has_best(self) -> bool:
        return self.best.get("total_work") is not None and bool(self.best.get("genes"))

    @cached_property
    def techniques(self) -> dict[str, Motion]:
        """The paper's four techniques on the run's task (computed once)."""
        return technique_motions(self.config)

    @cached_property
    def reference(self) -> tuple[float, float]:
        """The hypervolume reference point (J, Nm) the run measured from: best.json's, else the
        one its config gives (what the runner uses)."""
        saved = self.best.get("hypervolume_reference")
        if saved is not None:
            return float(saved[0]), float(saved[1])
        return tuple(float(v) for v in hypervolume_reference(self.config))

    @cached_property
    def bound(self) -> float | None:
        """The lower bound on W (J) of the run's task: best.json's, else computed; None where
        no bound holds (an arm with gravity, see ``search.dynamics.bound``)."""
        saved = self.best.get("work_lower_bound")
        return _finite_or_none(float(saved) if saved is not None else work_bound(self.config))

    @property
    def torque_limits(self) -> tuple[float, ...] | None:
        return torque_limits(self.config)

    @property
    def constrained(self) -> bool:
        """Whether the run has constraints (torque or joint limits): only then can a genome be
        infeasible for a reason the config gave."""
        return constrained(self.config)

    @cached_property
    def choices(self) -> dict[str, int]:
        """Row of ``front`` of each highlighted solution (lowest work, knee, lowest peak)."""
        return front_choices(self.front)

    @property
    def front_objectives(self) -> np.ndarray:
        """:attr:`front`: (work J, peak Nm) of the front, (F, 2), by increasing work."""
        return self.front

    @property
    def front_genomes(self) -> np.ndarray:
        """:attr:`front_genes`: the genomes of the front, (F, D)."""
        return self.front_genes

    @property
    def best_genome(self) -> np.ndarray | None:
        """best.json's genes in the family's order, shape (D,); None without a best solution."""
        if not self.has_best:
            return None
        genes = self.best["genes"]
        return np.array([genes[name] for name in self.problem.gene_names], dtype=float)

    def genome_motion(self, genome: np.ndarray, key: str, label: str) -> Motion:
        """The trajectory of one genome (D,) of the run (see ``motions.genome_motion``)."""
        return genome_motion(self.problem, genome, key, label)

    def motion(self, which: str) -> Motion:
        """A solution of the run (computed once): ``best_work``, ``knee``, ``lowest_peak``, or a
        paper technique.

        Raises:
            ResultsDirError: if the run does not hold it.
        """
        if which in self.techniques:
            return self.techniques[which]
        if which not in self._motions:
            self._motions[which] = self._solution(which)
        return self._motions[which]

    def _solution(self, which: str) -> Motion:
        label = SOLUTION_LABELS.get(which, which)
        if which == "best_work" and self.has_best:
            return self.genome_motion(self.best_genome, which, label)
        if which in self.choices:
            return self.genome_motion(self.front_genes[self.choices[which]], which, label)
        if which not in SOLUTIONS:
            known = ", ".join(SOLUTIONS + tuple(self.techniques))
            raise ResultsDirError(f"unknown solution '{which}'; choose from {known}")
        raise ResultsDirError(f"{self.path}: holds no {label} solution (no feasible front)")


def convergence_columns(rows: list[dict]) -> dict[str, np.ndarray]:
    """convergence.csv's rows (text as read, or numbers as logged) by column, non-finite
    values as NaN (no data); {} without rows."""
    return {c: _floats(rows, c) for c in LOG_COLUMNS} if rows else {}


def sorted_front(objectives: np.ndarray, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A front's objectives (F, 2) and genes (F, D) as float arrays, by increasing work
    (``genes``: 2-D, of shape (0, D) for an empty front)."""
    objectives = np.asarray(objectives, dtype=float).reshape(-1, 2)
    genes = np.asarray(genes, dtype=float)
    order = np.argsort(objectives[:, 0], kind="stable")
    return objectives[order], genes[order]


def load_run(path: str | Path, config: RunConfig | None = None,
             problem: Problem | None = None, config_text: str | None = None) -> Run:
    """Read a run folder back, each file once.

    Args:
        config, problem, config_text: what the caller holds already (a run resumed when it had
            finished): neither config.yaml is read nor the problem built again.

    Raises:
        ResultsDirError: config.yaml missing or unreadable.
        DamagedFileError: a saved file that does not hold what this version writes.
    """
    path = Path(path)
    if config_text is None:
        if not (path / "config.yaml").exists():
            raise ResultsDirError(f"{path}: config.yaml is missing")
        config_text = read_text(path / "config.yaml")     # parsed and shown, read once
    if config is None:
        config = saved_config(path, config_text)
    if problem is None:
        try:
            problem = build_problem(config)
        except UrdfError as error:    # the saved path is relative to the folder: moved?
            raise ResultsDirError(f"{path / 'config.yaml'}: robot.urdf: {error} (a path "
                                  f"relative to the folder: was the folder moved?)") from None
    gene_names = problem.gene_names
    convergence = {}
    if (path / "convergence.csv").exists():
        rows = read_csv(path / "convergence.csv", LOG_COLUMNS)
        with _damaged(path / "convergence.csv"):
            convergence = convergence_columns(rows)
    front = np.zeros((0, 2))
    genes = np.zeros((0, len(gene_names)))
    if (path / "pareto.csv").exists():
        columns = objective_columns(config.objectives)
        try:
            rows = read_csv(path / "pareto.csv", columns + gene_names)
        except DamagedFileError:     # (read again only to say why)
            if not gene_names or csv_header(path / "pareto.csv") != columns:
                raise
            raise DamagedFileError(
                f"{path / 'pareto.csv'}: the front's objectives without its genes (a curated "
                f"copy, as the committed results/ folders): `{TOOL} run "
                f"{path / 'config.yaml'} --out NEW_FOLDER` makes the whole folder") from None
        with _damaged(path / "pareto.csv"):
            if rows:
                front, genes = sorted_front(
                    [[float(r[c]) for c in columns] for r in rows],
                    [[float(r[name]) for name in gene_names] for r in rows])
    best = read_json(path / "best.json") if (path / "best.json").exists() else {}
    with _damaged(path / "best.json"):
        if not isinstance(best, dict):
            raise TypeError("not a mapping")
        if best.get("genes") is not None:
            if set(best["genes"]) != set(gene_names):
                raise KeyError("genes")
            [float(v) for v in best["genes"].values()]
    manifest = _mapping(path / "manifest.json")
    return Run(path, config, manifest, convergence, front, genes, best, problem,
               config_text=config_text, curated=curated(path))


# ------------------------------------------------------------------------------ Table 1


@dataclass(eq=False)
class Table1Run:
    """A Table 1 run's folder, read back.

    Attributes:
        rows: table1.csv's rows (technique, then W1..WJ, W, max_G1..max_GJ as text).
        markdown: table1.md, or None.
        manifest: manifest.json ({} when missing).
    """

    path: Path
    config: RunConfig
    rows: list[dict[str, str]]
    markdown: str | None
    curated: bool = False
    manifest: dict = field(default_factory=dict)

    kind = TABLE1
    job = "table1"
    constrained = False

    @property
    def table1(self) -> dict[str, tuple[float, ...]]:
        """technique -> (W1..WJ, W, max_G1..max_GJ) in J and Nm, as floats."""
        return {row["technique"]: tuple(float(v) for k, v in row.items() if k != "technique")
                for row in self.rows}

    @property
    def summary(self) -> dict:
        return self.manifest.get("summary", {})

    @cached_property
    def techniques(self) -> dict[str, Motion]:
        """The paper's four techniques on the task (computed once)."""
        return technique_motions(self.config)

    @cached_property
    def bound(self) -> float | None:
        """The lower bound on W (J) of the task; None where none holds."""
        return _finite_or_none(work_bound(self.config))

    @property
    def torque_limits(self) -> tuple[float, ...] | None:
        return torque_limits(self.config)


def load_table1(path: str | Path) -> Table1Run:
    """Read a Table 1 folder back, each file once.

    Raises:
        ResultsDirError: config.yaml missing or unreadable.
        DamagedFileError: a saved file that does not hold what this version writes.
    """
    from search.dynamics import paper
    path = Path(path)
    config = saved_config(path)
    rows = read_csv(path / "table1.csv", ("technique",) + paper.TABLE1_COLUMNS)
    return Table1Run(path, config, rows, _text(path / "table1.md"), curated=curated(path),
                     manifest=_mapping(path / "manifest.json"))


# ------------------------------------------------------------------------------ batches


@dataclass(eq=False)
class Group:
    """The runs of one config of a batch (one per seed)."""

    name: str
    runs: list[Run]

    @property
    def algorithm(self) -> str:
        return self.runs[0].algorithm


@dataclass(eq=False)
class Batch:
    """A batch's folder, read back: its groups of runs and its summary.md."""

    path: Path
    groups: list[Group]
    summary_markdown: str | None
    curated: bool = False
    manifest: dict = field(default_factory=dict)

    kind = BATCH
    constrained = False

    @property
    def runs(self) -> list[Run]:
        """Every run, group after group, by seed."""
        return [run for group in self.groups for run in group.runs]

    @property
    def name(self) -> str:
        return self.path.resolve().name


#: Most runs, and front points of all its runs, read back of one batch: each run's files have
#: their own limits (``search.results.files.READ_LIMITS``), and a batch of many runs must not add
#: them up past memory. A real batch has tens to hundreds of runs of hundreds of points.
MAX_BATCH_RUNS = 10_000
MAX_BATCH_FRONT = 200_000


def load_batch(path: str | Path) -> Batch:
    """Read a batch folder back: every run once, and summary.md.

    Raises:
        ResultsDirError: if it holds no run directories, or more than :data:`MAX_BATCH_RUNS`,
            or a run's config.yaml is missing.
        DamagedFileError: a saved file that does not hold what this version writes, or fronts
            of more than :data:`MAX_BATCH_FRONT` points in all.
    """
    path = Path(path)
    groups: dict[str, list[Run]] = {}
    folders = batch_runs(path)
    if len(folders) > MAX_BATCH_RUNS:
        raise ResultsDirError(f"{path}: {len(folders)} run folders, more than the "
                              f"{MAX_BATCH_RUNS} search reads of a batch")
    points = 0
    for run in folders:
        loaded = load_run(run)
        points += loaded.front.shape[0]
        if points > MAX_BATCH_FRONT:
            raise DamagedFileError(f"{path}: fronts of more than {MAX_BATCH_FRONT} points in "
                                   f"all (at {run / 'pareto.csv'}), the most search reads of "
                                   f"a batch")
        groups.setdefault(run.parent.name, []).append(loaded)
    if not groups:
        raise ResultsDirError(f"{path}: holds no run directories (<group>/seed-<s>/)")
    return Batch(path, [Group(name, runs) for name, runs in groups.items()],
                 _text(path / "summary.md"), curated=curated(path),
                 manifest=_mapping(path / "manifest.json"))


# ------------------------------------------------------------------------------ any folder

Folder = Run | Table1Run | Batch


def load(path: str | Path) -> Folder:
    """Read any results folder back (see :func:`kind_of`), each file once.

    Raises:
        ResultsDirError: if ``path`` is not a results folder.
        DamagedFileError: a saved file that does not hold what this version writes.
    """
    loader = {RUN: load_run, TABLE1: load_table1, BATCH: load_batch}[kind_of(path)]
    return loader(path)


def as_folder(folder: str | Path | Folder) -> Folder:
    """``folder`` itself when it is loaded already, else the folder at that path, loaded."""
    return load(folder) if isinstance(folder, (str, Path)) else folder
