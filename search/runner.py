"""One search run, from a validated config to its run directory.

Files written (each atomically):

* ``convergence.csv``: one row per generation (columns in ``algorithms.LOG_COLUMNS``);
* ``pareto.csv``: ``work,peak_torque,`` then the genes, for the non-dominated set of every
  feasible genome the run evaluated, by increasing work;
* ``best.json``: the lowest-work genome, its objectives, per-joint work and peaks, and the same
  trajectory re-evaluated on a ``refine_factor`` times finer grid;
* ``best_trajectory.csv``: that trajectory (``t,theta1..``), readable by ``search evaluate``;
* ``checkpoint.pkl``: the algorithm's whole state every ``checkpoint_every`` generations;
* ``config.yaml`` and ``manifest.json`` (see ``results.RunDirectory``).
"""
from __future__ import annotations

import gc
import pickle
import sys
import time

import numpy as np

from .algorithms import ALGORITHMS, LOG_COLUMNS, Algorithm
from .config import RunConfig
from .families import MultiSegment
from .problem import Problem
from .results import RunDirectory, atomic_write_bytes, write_csv, write_json
from .table1 import compute_table1
from .trajectory_io import write_trajectory_csv


class Interrupted(Exception):
    """The run was stopped by Ctrl-C after writing a checkpoint; the message says how to resume."""


def build_family(config: RunConfig) -> MultiSegment:
    """The trajectory family a config names (``bilinear`` is the one-via-point multisegment)."""
    family = config.family
    via_points = 1 if family.name == "bilinear" else family.via_points
    return MultiSegment(via_points=via_points, via_bounds=family.via_bounds,
                        blend_duration=family.blend_duration, blend_bounds=family.blend_bounds,
                        segment_weight_bounds=family.segment_weight_bounds, name=family.name)


def build_problem(config: RunConfig, threads: int | None = None) -> Problem:
    """The problem a config describes; ``threads`` for its evaluator (None: all cores)."""
    return Problem(robot=config.robot_model(), task=config.task_model(),
                   family=build_family(config), torque_limit=config.algorithm.torque_limit,
                   threads=threads)


def technique_objectives(config: RunConfig) -> dict[str, tuple[float, float]]:
    """(total work J, peak torque Nm) of the paper's four techniques on the config's task."""
    rows = compute_table1(config.robot_model(), config.task_model(),
                          config.table1.blend_duration,
                          np.radians(config.table1.bilinear_midpoint_deg))
    return {name: (row[3], max(row[4:])) for name, row in rows.items()}


def hypervolume_reference(config: RunConfig) -> tuple[float, float]:
    """The config's reference point, or 1.1 x the worst work and peak of the four techniques."""
    if config.algorithm.hypervolume_reference is not None:
        return config.algorithm.hypervolume_reference
    points = np.array(list(technique_objectives(config).values()))
    return tuple(float(v) for v in 1.1 * points.max(axis=0))


def solution_report(problem: Problem, genome: np.ndarray, refine: int) -> dict:
    """Objectives of one genome on the task's grid and on a ``refine`` times finer one."""
    coarse = problem.evaluate(genome[None]).evaluation
    fine = problem.evaluate(genome[None], refine=refine).evaluation
    total, fine_total = float(coarse.total_work[0]), float(fine.total_work[0])
    return {
        "genes": dict(zip(problem.gene_names, map(float, genome))),
        "total_work": total,
        "work": coarse.work[0].tolist(),
        "peak_torque": coarse.peak_torque[0].tolist(),
        "max_peak_torque": float(coarse.max_peak_torque[0]),
        "fine_grid": {
            "steps": problem.task.steps * refine,
            "total_work": fine_total,
            "work": fine.work[0].tolist(),
            "peak_torque": fine.peak_torque[0].tolist(),
            "relative_difference": (fine_total - total) / total,
        },
    }


def _progress(total: int, enabled: bool, label: str):
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=label, unit="gen", leave=False)


def run_search(config: RunConfig, resolved: dict, run_dir: RunDirectory, resume: bool = False,
               progress: bool = True, threads: int | None = None) -> dict:
    """Run the search a config describes; write its files into ``run_dir``.

    Args:
        config: the validated config.
        resolved: the resolved config as plain data (saved as config.yaml).
        run_dir: where to write.
        resume: continue from ``checkpoint.pkl`` when it exists.
        progress: show a progress bar.
        threads: evaluator threads (None: all cores); the results do not depend on it.

    Returns:
        A summary: best total work, evaluations, hypervolume, front size, wall time.
    """
    problem = build_problem(config, threads)
    reference = hypervolume_reference(config)
    algorithm: Algorithm = ALGORITHMS[config.algorithm.name](problem, config.algorithm,
                                                            config.seed, reference)
    checkpoint = run_dir.file("checkpoint.pkl")
    rows: list[dict] = []
    if resume and checkpoint.exists():
        run_dir.ensure_same_config(resolved)
        saved = pickle.loads(checkpoint.read_bytes())
        algorithm.restore(saved["algorithm"])
        rows = saved["rows"]
    else:
        run_dir.start(resolved, config.seed)
    total = (algorithm.total_generations if hasattr(algorithm, "total_generations")
             else config.algorithm.generations + 1)
    bar = _progress(total, progress, config.name)
    if bar is not None:
        bar.update(len(rows))
    # The state after the last finished generation, pickled in memory each generation (a few
    # kB), so that an interrupt mid-generation still checkpoints a consistent state.
    snapshot = pickle.dumps({"algorithm": algorithm.state(), "rows": rows})

    def advance(action) -> None:
        nonlocal snapshot
        began = time.perf_counter()
        action()
        algorithm.elapsed += time.perf_counter() - began
        rows.append(algorithm.log_row())
        write_csv(run_dir.file("convergence.csv"), LOG_COLUMNS,
                  [[row[c] for c in LOG_COLUMNS] for row in rows])
        snapshot = pickle.dumps({"algorithm": algorithm.state(), "rows": rows})
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best_work=f"{algorithm.best_work:.4g}")

    # Move everything allocated so far (numpy, numba, DEAP, the config) out of the cyclic
    # collector's sight: its full passes over them paused a 30 ms generation for another 30 ms
    # every few generations. Objects created from here on are collected as usual.
    gc.freeze()
    try:
        if algorithm.generation < 0:
            advance(algorithm.start)
        while not algorithm.done:
            advance(algorithm.step)
            if algorithm.generation % config.algorithm.checkpoint_every == 0:
                atomic_write_bytes(checkpoint, snapshot)
    except KeyboardInterrupt:
        atomic_write_bytes(checkpoint, snapshot)
        generation = pickle.loads(snapshot)["algorithm"]["generation"]
        raise Interrupted(
            f"interrupted; checkpoint of generation {generation} written to {checkpoint}; "
            f"continue with the same command plus --resume (same --out {run_dir.path}, --seed "
            f"and --set)") from None
    finally:
        if bar is not None:
            bar.close()
    atomic_write_bytes(checkpoint, snapshot)

    genomes, objectives = algorithm.front()
    write_csv(run_dir.file("pareto.csv"), ["work", "peak_torque"] + problem.gene_names,
              [list(map(float, f)) + list(map(float, g)) for f, g in zip(objectives, genomes)])
    if algorithm.best_genome is None:
        summary = {"best_work": None, "evaluations": algorithm.evaluations,
                   "message": "no feasible genome was found"}
        write_json(run_dir.file("best.json"), summary)
        run_dir.finish(summary=summary)
        if config.plots:
            _plot(run_dir)
        return summary
    best = solution_report(problem, algorithm.best_genome, config.refine_factor)
    best = {"algorithm": config.algorithm.name, "family": config.family.name,
            "seed": config.seed, "evaluations": algorithm.evaluations, **best,
            "hypervolume_reference": list(reference)}
    write_json(run_dir.file("best.json"), best)
    write_trajectory_csv(run_dir.file("best_trajectory.csv"), problem.task.times,
                         problem.trajectories(algorithm.best_genome[None])[0])
    last = rows[-1]
    summary = {"best_work": best["total_work"], "fine_grid_work": best["fine_grid"]["total_work"],
               "best_peak_torque": last["best_peak_torque"], "evaluations": algorithm.evaluations,
               "front_size": last["front_size"], "hypervolume": last["hypervolume"],
               "wall_time": algorithm.elapsed}
    run_dir.finish(summary=summary)
    if config.plots:
        _plot(run_dir)
    return summary


def _plot(run_dir: RunDirectory) -> None:
    try:
        from .plots import plot_run
        plot_run(run_dir.path)
    except Exception as error:  # noqa: BLE001 - the results are saved; a figure never fails a run
        print(f"search: warning: figures not drawn: {error}", file=sys.stderr)
