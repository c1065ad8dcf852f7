"""One run, from a config to its results folder: the project's single run path.

``run(config, out)`` is what the CLI, batches and ``search reproduce`` call. It checks the size
of what the config asks for, takes the results folder (see ``results.RunDirectory``), runs the
job the config names (a search, or the paper's Table 1), writes the results, draws the figures
and returns the folder's model (``search.results.reader.Run`` or ``Table1Run``), built in memory
from what it wrote: the figures and reports are drawn from that same object, and no file the run
wrote is read back.

A search's loop belongs to this module, not to the algorithms (they are ask/tell objects)::

    genomes = algorithm.ask(); objectives = problem.evaluate(genomes)
    algorithm.tell(genomes, objectives); archive.add(genomes, objectives); log; checkpoint

SIGINT, SIGTERM and SIGHUP only set a flag, which the loop reads between generations: no signal
ever lands inside a compiled kernel. The run then writes its checkpoint and stops with
:class:`Interrupted`, whose message says how to resume.

Files of a search run (each written atomically, ``convergence.csv`` appended a row at a time):

* ``convergence.csv``: one row per generation (columns in ``archive.LOG_COLUMNS``);
* ``pareto.csv``: ``work,peak_torque,`` then the genes, for the non-dominated set of every
  feasible genome the run evaluated, by increasing work;
* ``best.json``: the lowest-work genome, its objectives, per-joint work and peaks, and the same
  trajectory re-evaluated on a ``refine_factor`` times finer grid;
* ``best_trajectory.csv``: that trajectory (``t,theta1..``), readable by ``search evaluate``;
* ``checkpoint.json``: plain-data state every ``checkpoint_every`` generations, seconds apart
  (``CHECKPOINT_SECONDS``, ``CHECKPOINT_SHARE``), never a pickle;
* ``config.yaml`` and ``manifest.json`` (see ``results.RunDirectory``).
"""
from __future__ import annotations

import contextlib
import dataclasses
import gc
import signal
import sys
import threading
import time
from operator import itemgetter
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from search.algorithms import ALGORITHMS, Algorithm
from search.config import ConfigError, RunConfig, load_config
from search.dynamics import rne_kernels
from search.dynamics.measures import OBJECTIVES, objective_columns
from search.config.build import build_problem, hypervolume_reference, work_bound
from search.problem.archive import LOG_COLUMNS, Archive, reference_note
from search.problem.problem import Objectives, Problem
from search.results.files import append_csv_rows, atomic_write_text, write_csv, write_json
from search.results.folder import RunDirectory
from search.results.reader import (Run, Table1Run, convergence_columns, curated, load_run,
                                   sorted_front)
from search.results.trajectory_csv import history_csv_text, write_trajectory_csv
from search.runs.checkpoint import (NAME as CHECKPOINT, CheckpointError, read_checkpoint,
                                    write_checkpoint)
from search.runs.sizing import check_size


#: Least time in s between two periodic checkpoints: a run of many millisecond generations
#: (CMA-ES) would otherwise spend its time writing them. The first one, the last one and the
#: one an interrupt writes are always written; results never depend on when they were.
CHECKPOINT_SECONDS = 5.0
#: Most of a run's time that periodic checkpoints take: after one that took s seconds, the next
#: waits s / CHECKPOINT_SHARE or more. A checkpoint grows with the run (the log rows, CMA-ES's
#: fitness since its last restart), so a fixed interval alone would let them take ever more.
CHECKPOINT_SHARE = 0.02

#: Budget keys a finished run may be resumed with larger values of, to continue it:
#: ``search run C --resume --set algorithm.generations=300``.
BUDGETS = ("algorithm.generations", "algorithm.evaluations")


class Interrupted(Exception):
    """The run was stopped by a signal after writing a checkpoint; the message says how to
    resume."""


#: What :func:`run` returns: the model of the folder it wrote (``search.results.reader``).
RunResult = Run | Table1Run


def default_out_dir(name: str, root: Path = Path("results")) -> Path:
    """results/NAME, or results/NAME-2, -3, ... when taken: a default never overwrites."""
    candidate, number = root / name, 1
    while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
        number += 1
        candidate = root / f"{name}-{number}"
    return candidate


def run(config: RunConfig | str | Path, out: str | Path | None = None, *, force: bool = False,
        resume: bool = False, progress: bool = True, threads: int | None = None,
        plots: bool | None = None, seed: int | None = None,
        overrides: dict | Sequence[tuple[str, object]] = (),
        source: str | Path | None = None, resolved: dict | None = None) -> RunResult:
    """Run a config (a path to its YAML, or a loaded :class:`RunConfig`) into ``out``.

    Args:
        config: the run's config.
        out: its results folder (default: ``results/NAME``, or ``NAME-2``... when taken).
        force: replace an existing results folder of ours (only the files we made).
        resume: continue an interrupted run from its checkpoint; a finished one is returned.
        progress: show a progress bar.
        threads: evaluator threads (None: all cores); the results do not depend on it.
        plots: draw the figures (None: as the config's ``plots`` says).
        seed: replaces the config's seed (when ``config`` is a path).
        overrides: dotted keys and values, as ``--set`` gives them (when ``config`` is a path):
            ``{"algorithm.generations": 20}``.
        source: the config's file, for error messages when ``config`` is already loaded.
        resolved: the loaded config as plain data, when the caller has it (``load_config``'s).

    Returns:
        The results folder's model, the object its figures and reports were drawn from.

    Raises:
        ConfigError: the config is invalid or asks for more than the machine holds.
        ResultsExistError: the folder cannot be used as asked.
        CheckpointError: the checkpoint to resume from is damaged.
        Interrupted: a signal stopped the run (after its checkpoint).
    """
    if not isinstance(config, RunConfig):
        source = config
        pairs = list(overrides.items()) if isinstance(overrides, dict) else list(overrides)
        config, resolved = load_config(config, pairs, seed=seed)
    elif seed is not None or overrides:
        raise TypeError("seed and overrides apply to a config file; for a loaded RunConfig "
                        "use dataclasses.replace")
    if resolved is None:
        resolved = dataclasses.asdict(config)
    try:
        check_size(config)
    except ConfigError as error:
        raise ConfigError(source, error.key, error.message) from None
    path = Path(out) if out is not None else default_out_dir(config.name)
    draw = config.plots if plots is None else plots
    kind = "table1" if config.job == "table1" else "run"
    with RunDirectory(path, kind=kind, force=force, resume=resume) as run_dir:
        extended = run_dir.ensure_same_config(resolved, BUDGETS) if run_dir.resumed else []
        if extended and config.job != "table1":
            refused = ALGORITHMS[config.algorithm.name].extension_refused(config.algorithm,
                                                                          extended)
            if refused:
                raise ConfigError(source, *refused)
        try:
            return _run_job(config, resolved, run_dir, progress, threads, draw, bool(extended))
        except Interrupted:
            raise
        except Exception as error:
            if run_dir.manifest():   # started: say so in the manifest, for batches and users
                run_dir.finish(status="failed",
                               message=" ".join(f"{type(error).__name__}: {error}".split()))
            raise


def _run_job(config: RunConfig, resolved: dict, run_dir: RunDirectory, progress: bool,
             threads: int | None, draw: bool, extended: bool = False) -> RunResult:
    """The job a config names, in an open results folder (``extended``: a finished run given
    a larger budget, continued from its last checkpoint)."""
    if config.job == "table1":
        from search.runs.table1 import run_table1
        if progress:
            print(f"search: Table 1: the paper's four techniques on {config.name}'s task...",
                  file=sys.stderr, flush=True)
        result = run_table1(config, resolved, run_dir)
    elif run_dir.resumed and run_dir.completed and not extended:
        return load_run(run_dir.path, config, config_text=run_dir.config_text)
    else:
        result = run_search(config, resolved, run_dir, progress=progress, threads=threads)
    result.manifest = run_dir.manifest()
    if draw:
        _draw(result, progress)
    return result


def solution_report(problem: Problem, genome: np.ndarray, refine: int) -> dict:
    """Objectives of one genome on the task's grid and on a ``refine`` times finer one."""
    objectives = problem.evaluate(genome[None])
    coarse = objectives.evaluation
    fine = problem.evaluate(genome[None], refine=refine).evaluation
    total, fine_total = float(coarse.total_work[0]), float(fine.total_work[0])
    return {
        "genes": dict(zip(problem.gene_names, map(float, genome))),
        "total_work": total,
        "work": coarse.work[0].tolist(),
        "peak_torque": coarse.peak_torque[0].tolist(),
        "max_peak_torque": float(coarse.max_peak_torque[0]),
        # other objectives than the paper's: their values (the default keeps best.json as it was)
        **({"objectives": {name: float(objectives.total(name)[0]) for name in objectives.names}}
           if objectives.names != ("absolute_work", "peak_torque") else {}),
        "fine_grid": {
            "steps": problem.task.steps * refine,
            "total_work": fine_total,
            "work": fine.work[0].tolist(),
            "peak_torque": fine.peak_torque[0].tolist(),
            "relative_difference": (fine_total - total) / total if total else None,
        },
    }


def direction_arguments(problem) -> dict:
    """What an algorithm with ``uses_directions`` is handed: the problem's local step
    directions (``directions``, (D, K), or None) and the nodes each changes
    (``direction_nodes``, (K, S), or None)."""
    directions = problem.step_directions()
    return {"directions": directions, "direction_nodes": problem.direction_nodes(directions)}


def evaluate_for(algorithm: Algorithm, problem: Problem, genomes: np.ndarray
                 ) -> Objectives | None:
    """What ``algorithm.tell`` takes for ``genomes`` (P, D): their objectives in one vectorized
    call, with the node values for an algorithm that ``needs_nodes``; None when P is 0."""
    if not genomes.shape[0]:
        return None
    if algorithm.needs_nodes:   # one pass for both where the family has one
        return problem.evaluate_with_nodes(genomes)
    return problem.evaluate(genomes)


def one_generation(algorithm: Algorithm, problem: Problem, archive: Archive) -> None:
    """Ask for a generation, evaluate it in one vectorized call, tell it, archive it."""
    genomes = algorithm.ask()
    objectives = evaluate_for(algorithm, problem, genomes)
    algorithm.tell(genomes, objectives)
    if objectives is not None:
        archive.add(genomes, objectives)


class StopFlag:
    """Set by SIGINT, SIGTERM or SIGHUP; read by the loop between generations."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __bool__(self) -> bool:
        return self.signal is not None


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopFlag]:
    """Within the block, the usual stop signals set the returned flag instead of raising.

    Only the main thread can install handlers; elsewhere (a Dask worker's thread) the flag
    simply stays unset.
    """
    flag = StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    names = ("SIGINT", "SIGTERM", "SIGHUP")
    numbers = [getattr(signal, name) for name in names if hasattr(signal, name)]

    def handler(number, frame):
        flag.signal = number

    previous = {number: signal.signal(number, handler) for number in numbers}
    try:
        yield flag
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


def _prepare_dynamics(robot, progress: bool) -> None:
    """The arm's kernel made ready before the first evaluation (:func:`rne_kernels.prepare`),
    a first compile of a spatial arm's said when ``progress`` is on."""
    from search.figures.style import say_stderr
    rne_kernels.prepare(robot, say_stderr if progress else None)


def _progress(total: int | None, enabled: bool, label: str):
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=label, unit="gen", leave=False)


def columns_of_rows(rows: list[dict]) -> dict[str, np.ndarray]:
    """The log rows as a checkpoint keeps them, compact: an array a column of ``LOG_COLUMNS``
    (int64 for the counts, float64 for the others, as numpy infers them)."""
    return {column: np.array(list(map(itemgetter(column), rows))) if rows else np.zeros(0)
            for column in LOG_COLUMNS}


def rows_of_columns(columns: dict) -> list[dict]:
    """The inverse of :func:`columns_of_rows` (ints come back as ints, floats as floats);
    raises ValueError for anything else than equally long 1-D arrays of ``LOG_COLUMNS``."""
    if not (isinstance(columns, dict) and set(columns) == set(LOG_COLUMNS)
            and all(isinstance(v, np.ndarray) and v.ndim == 1 for v in columns.values())
            and len({v.size for v in columns.values()}) == 1):
        raise ValueError("log rows of other columns or lengths")
    values = [columns[column].tolist() for column in LOG_COLUMNS]
    return [dict(zip(LOG_COLUMNS, row)) for row in zip(*values)]


def _restore(path: Path, algorithm: Algorithm, archive: Archive) -> tuple[list[dict], float]:
    """Continue ``algorithm`` and ``archive`` from the checkpoint at ``path``."""
    saved = read_checkpoint(path)
    try:
        algorithm.restore(saved["algorithm"])
        archive.restore(saved["archive"])
        rows = rows_of_columns(saved["rows"])
        elapsed = float(saved["elapsed"])
        if len(rows) != algorithm.generation + 1:
            raise ValueError("log rows and generations disagree")
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise CheckpointError(f"{path}: does not fit this run's config ({error}); start afresh "
                              f"with --force") from None
    return rows, elapsed


def run_search(config: RunConfig, resolved: dict, run_dir: RunDirectory, progress: bool = True,
               threads: int | None = None) -> Run:
    """Run the search a config describes in ``run_dir`` (resumed when ``run_dir.resumed`` and a
    checkpoint exists); write its files.

    Args:
        config: the validated config.
        resolved: the resolved config as plain data (saved as config.yaml).
        run_dir: the open results folder.
        progress: show a progress bar.
        threads: evaluator threads (None: all cores); the results do not depend on it.

    Returns:
        The run's model (its manifest's ``summary``: best total work, evaluations, hypervolume,
        front size, wall time).
    """
    _prepare_dynamics(config.robot_model(), progress)
    problem = build_problem(config, threads)
    reference = hypervolume_reference(config)
    low, high = problem.bounds()
    kind = ALGORITHMS[config.algorithm.name]
    handed = kind.handed(config.algorithm)
    extra = direction_arguments(problem) if "directions" in handed else {}
    if "work_start" in handed:
        from search.figures.style import say_stderr
        extra["work_start"] = problem.geodesic_genome(say_stderr if progress else None)
    if "smooth_start" in handed:
        extra["smooth_start"] = problem.initial_genome(smooth=True)
    algorithm: Algorithm = kind(low, high, config.algorithm, config.seed,
                                problem.initial_genome(smooth=kind.smooth_start), **extra)
    archive = Archive(problem.n_genes, reference)
    checkpoint = run_dir.file(CHECKPOINT)
    rows: list[dict] = []
    elapsed = 0.0
    if run_dir.resumed and checkpoint.exists():
        with threadpool_limits(limits=1, user_api="blas"):   # CMA-ES replays as the loop ran
            rows, elapsed = _restore(checkpoint, algorithm, archive)
    run_dir.start(resolved, config.seed)
    log = run_dir.file("convergence.csv")
    write_csv(log, LOG_COLUMNS, [[row[c] for c in LOG_COLUMNS] for row in rows])

    saved_at, wait = -np.inf, 0.0   # monotonic time of the last checkpoint, s to the next

    def save() -> None:
        nonlocal saved_at, wait
        began = time.monotonic()
        write_checkpoint(checkpoint, {"algorithm": algorithm.state(), "archive": archive.state(),
                                      "rows": columns_of_rows(rows), "elapsed": elapsed})
        saved_at = time.monotonic()
        wait = max(CHECKPOINT_SECONDS, (saved_at - began) / CHECKPOINT_SHARE)

    bar = _progress(algorithm.total_generations, progress, config.name)
    if bar is not None:
        bar.update(len(rows))
    # Move everything allocated so far (numpy, numba, DEAP, the config) out of the cyclic
    # collector's sight: its full passes over them paused a 30 ms generation for another 30 ms
    # every few generations. Objects created from here on are collected as usual.
    gc.freeze()
    try:
        # One BLAS thread: the linear algebra here is small (CMA-ES's eigendecompositions, the
        # spline bases), where OpenBLAS's threads cost more than they give (10x on a loaded
        # machine), and a fixed thread count keeps BLAS results the same on every machine.
        with stop_on_signals() as stop, threadpool_limits(limits=1, user_api="blas"):
            while not algorithm.done and not stop:
                began = time.perf_counter()
                one_generation(algorithm, problem, archive)
                elapsed += time.perf_counter() - began
                row = archive.log_row(algorithm.generation, elapsed)
                rows.append(row)
                append_csv_rows(log, LOG_COLUMNS, [[row[c] for c in LOG_COLUMNS]])
                if (algorithm.generation % config.algorithm.checkpoint_every == 0
                        and time.monotonic() - saved_at >= wait):
                    save()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(best_work=f"{archive.best_work:.4g}")
            if bar is not None and not stop and bar.total and bar.n < bar.total:
                # done before the budget's last generation (a polish that converged, IPOP's
                # larger populations): the search is complete, so the bar says so
                bar.update(bar.total - bar.n)
            save()
            if stop:
                run_dir.finish(status="interrupted")
                raise Interrupted(
                    f"stopped by {signal.Signals(stop.signal).name}; checkpoint of generation "
                    f"{algorithm.generation} in {checkpoint}; continue with the same command "
                    f"plus --resume (same --out {run_dir.path}, --seed and --set)")
            return _write_results(config, problem, archive, rows, run_dir, reference,
                                  elapsed)
    finally:
        if bar is not None:
            bar.close()


def _write_results(config: RunConfig, problem: Problem, archive: Archive, rows: list[dict],
                   run_dir: RunDirectory, reference: tuple[float, float],
                   elapsed: float) -> Run:
    """Write pareto.csv, best.json, best_trajectory.csv, the history CSVs and the manifest's
    summary; return the run's model, made of what was written."""
    genomes, objectives = archive.front()
    write_csv(run_dir.file("pareto.csv"), objective_columns(config.objectives) + problem.gene_names,
              [list(map(float, f)) + list(map(float, g)) for f, g in zip(objectives, genomes)])
    front, genes = sorted_front(objectives, genomes)
    model = Run(run_dir.path, config, {}, convergence_columns(rows), front, genes, {}, problem,
                config_text=run_dir.config_text or "", curated=curated(run_dir.path))
    if archive.best_genome is None:
        summary = {"best_work": None, "evaluations": archive.evaluations,
                   "message": "no feasible genome was found"}
        model.best = write_json(run_dir.file("best.json"), summary)
        run_dir.finish(summary=summary)
        return model
    best = solution_report(problem, archive.best_genome, config.refine_factor)
    hypervolume_note = reference_note(
        objectives, reference, tuple(OBJECTIVES[n].unit for n in config.objectives),
        given=config.algorithm.hypervolume_reference is not None)
    if hypervolume_note:
        print(f"search: warning: {hypervolume_note}", file=sys.stderr)
    bound = work_bound(config)
    note = None
    if not np.isfinite(bound):     # no bound holds (gravity): say why instead of a number
        from search.dynamics.bound import not_applicable_reason
        bound, note = None, not_applicable_reason(problem.robot)
    best = {"algorithm": config.algorithm.name, "family": config.family.name,
            "seed": config.seed, "evaluations": archive.evaluations, **best,
            "hypervolume_reference": list(reference),
            **({"hypervolume_note": hypervolume_note} if hypervolume_note else {}),
            "work_lower_bound": bound,
            **({"work_lower_bound_note": note} if note else {}),
            "work_over_bound": best["total_work"] / bound if bound else None,
            "fine_grid_work_over_bound": (best["fine_grid"]["total_work"] / bound
                                          if bound else None)}
    model.best = write_json(run_dir.file("best.json"), best)
    write_trajectory_csv(run_dir.file("best_trajectory.csv"), problem.task.times,
                         problem.trajectories(archive.best_genome[None])[0])
    _write_histories(model, run_dir)
    last = rows[-1]
    summary = {"best_work": best["total_work"], "fine_grid_work": best["fine_grid"]["total_work"],
               "best_work_peak_torque": best["max_peak_torque"],
               "lowest_peak_torque": last["lowest_peak_torque"],
               **_lowest_peak_fine_grid(config, problem, front, genes),
               "evaluations": archive.evaluations,
               "front_size": last["front_size"], "hypervolume": last["hypervolume"],
               "work_lower_bound": bound, "best_work_over_bound": best["work_over_bound"],
               "wall_time": elapsed,
               **({"hypervolume_note": hypervolume_note} if hypervolume_note else {})}
    run_dir.finish(summary=summary)
    return model


def _lowest_peak_fine_grid(config: RunConfig, problem: Problem, front: np.ndarray,
                           genes: np.ndarray) -> dict:
    """``lowest_peak_fine_grid``: the front's lowest-peak motion's peak torque (Nm) on the grid
    ``refine_factor`` times finer than the task's (exact states for the analytic families), the
    check of the peak the search saw at its nodes; {} when peak torque is not an objective."""
    if "peak_torque" not in config.objectives or not len(front):
        return {}
    tightest = genes[int(np.argmin(front[:, list(config.objectives).index("peak_torque")]))]
    fine = problem.evaluate(tightest[None], refine=config.refine_factor).evaluation
    return {"lowest_peak_fine_grid": float(fine.max_peak_torque[0])}


def _write_histories(run: Run, run_dir: RunDirectory) -> None:
    """history_<which>.csv of the lowest-work, knee and lowest-peak solutions: t, angles,
    speeds, accelerations, torques and power per joint at every sample of the task's grid, t = 0
    to T: the histories of the run's motions, which its figures and explorer draw too."""
    for which in run.choices:
        atomic_write_text(run_dir.file(f"history_{which}.csv"),
                          history_csv_text(run.motion(which).history))


def _draw(result: RunResult, progress: bool = True) -> None:
    """The figures and reports of a finished run, each long phase announced on stderr when
    ``progress``; a figure never fails a run."""
    try:
        from search.figures.draw import draw
        from search.figures.style import say_stderr
        draw(result, say=say_stderr if progress else None)
    except Exception as error:  # noqa: BLE001 - the results are saved
        print(f"search: warning: figures not drawn: {' '.join(str(error).split())}",
              file=sys.stderr)
