"""Batches: an experiment's configs x seeds x override grid, run in parallel with joblib.

Each run is shipped to a worker as plain data (a config path, overrides, a seed, a directory);
the worker builds its own problem and DEAP objects, and writes only its own run directory, so a
run's files do not depend on how many workers there were. Layout::

    OUT/<config name>[__<overrides>]/seed-<seed>/   one run directory each
    OUT/summary.csv, OUT/summary.md                 median and spread across seeds
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import ExperimentConfig, load_config, override_grid
from .results import RunDirectory, ResultsExistError, atomic_write_text, write_csv

SUMMARY_COLUMNS = ("config", "overrides", "runs", "best_work_median", "best_work_q1",
                   "best_work_q3", "best_work_min", "best_work_max", "hypervolume_median",
                   "hypervolume_q1", "hypervolume_q3", "evaluations_median")


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch, as plain data a worker process can receive."""

    config: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    out: str
    label: str


def _label(overrides: list[tuple[str, Any]], varied: set[str]) -> str:
    """Name a combination by the keys that take several values (single values apply to all)."""
    return "__".join(f"{key}={value}" for key, value in overrides
                     if key in varied).replace("/", "_")


def plan(experiment: ExperimentConfig, out: Path) -> list[BatchRun]:
    """Every run of the experiment, in a fixed order."""
    runs = []
    varied = {key for key, values in experiment.overrides.items() if len(values) > 1}
    for config_path in experiment.configs:
        for combination in override_grid(experiment.overrides):
            config, _ = load_config(config_path, combination)
            label = _label(combination, varied)
            group = config.name + (f"__{label}" if label else "")
            for seed in experiment.seeds:
                runs.append(BatchRun(config_path, tuple(combination), seed,
                                     str(out / group / f"seed-{seed}"), label))
    return runs


def run_one(run: BatchRun, resume: bool, threads: int | None) -> dict:
    """Run one batch entry in this process, its evaluator on ``threads`` threads (results do not
    depend on it); returns its summary with its identity."""
    from .runner import run_search
    config, resolved = load_config(run.config, list(run.overrides), seed=run.seed)
    run_dir = RunDirectory(Path(run.out), resume=resume)
    if run_dir.completed:
        summary = run_dir.manifest().get("summary", {})
    else:
        summary = run_search(config, resolved, run_dir, resume=resume, progress=False,
                             threads=threads)
    return {"config": config.name, "overrides": run.label, "seed": run.seed, "out": run.out,
            **summary}


def run_batch(experiment: ExperimentConfig, out: Path, jobs: int = 1, resume: bool = False,
              force: bool = False, progress: bool = True) -> list[dict]:
    """Run every entry of an experiment; write summary.csv and summary.md.

    Args:
        experiment: the validated experiment.
        out: the batch's directory.
        jobs: worker processes (joblib, loky backend).
        resume: skip finished runs, resume unfinished ones from their checkpoints.
        force: allow writing into an existing batch directory (existing run directories are
            then replaced).
    """
    from joblib import Parallel, delayed

    if out.exists() and any(out.iterdir()) and not (resume or force):
        raise ResultsExistError(f"{out}: results exist already; pass --resume to continue or "
                                f"--force to replace them, or choose another --out")
    runs = plan(experiment, out)
    if force and not resume:
        import shutil
        for run in runs:
            shutil.rmtree(run.out, ignore_errors=True)
    threads = max(1, _cores() // max(1, jobs))  # no oversubscription
    tasks = (delayed(run_one)(run, resume, threads) for run in runs)
    results = Parallel(n_jobs=jobs, return_as="generator_unordered")(tasks)
    if progress:
        from tqdm import tqdm
        results = tqdm(results, total=len(runs), desc=experiment.name, unit="run")
    summaries = sorted(results, key=lambda r: (r["config"], r["overrides"], r["seed"]))
    write_summary(out, summaries)
    return summaries


def _cores() -> int:
    """Cores this process may use, capped by numba's thread limit (NUMBA_NUM_THREADS)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        import numba
        return max(1, min(cores or 1, numba.config.NUMBA_NUM_THREADS))
    except ImportError:
        return max(1, cores or 1)


def _quantiles(values: list[float]) -> tuple[float, float, float]:
    array = np.array([v for v in values if v is not None], dtype=float)
    if array.size == 0:
        return (float("nan"),) * 3
    q1, median, q3 = np.percentile(array, [25, 50, 75])
    return float(median), float(q1), float(q3)


def summarize(summaries: list[dict]) -> list[list]:
    groups: dict[tuple[str, str], list[dict]] = {}
    for summary in summaries:
        groups.setdefault((summary["config"], summary["overrides"]), []).append(summary)
    rows = []
    for (config, label), members in groups.items():
        works = [m.get("best_work") for m in members]
        finite = [w for w in works if w is not None]
        median, q1, q3 = _quantiles(works)
        hv_median, hv_q1, hv_q3 = _quantiles([m.get("hypervolume") for m in members])
        evaluations, _, _ = _quantiles([m.get("evaluations") for m in members])
        rows.append([config, label, len(members), median, q1, q3,
                     min(finite) if finite else float("nan"),
                     max(finite) if finite else float("nan"), hv_median, hv_q1, hv_q3,
                     evaluations])
    return rows


def write_summary(out: Path, summaries: list[dict]) -> None:
    rows = summarize(summaries)
    write_csv(out / "summary.csv", SUMMARY_COLUMNS, rows)
    lines = ["# Batch summary", "",
             "Best total work W (J) and hypervolume (J Nm) across seeds: median [q1, q3].", "",
             "| config | overrides | runs | best W | min W | hypervolume |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row[0]} | {row[1] or '-'} | {row[2]} | {row[3]:.4g} [{row[4]:.4g}, "
                     f"{row[5]:.4g}] | {row[6]:.4g} | {row[8]:.4g} [{row[9]:.4g}, {row[10]:.4g}] |")
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
