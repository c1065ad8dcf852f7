"""Batches: an experiment's configs x seeds x override grid, run in parallel with joblib.

Each run is shipped to a worker as plain data (a config path, overrides, a seed, a folder);
the worker builds its own problem and DEAP objects, runs it through ``search.runs.runner.run`` and
writes only its own run folder, so a run's files do not depend on how many workers there were.
Layout::

    OUT/<config name>[__<overrides>]/seed-<seed>/   one run folder each
    OUT/summary.csv, OUT/summary.md                 median and spread across seeds, per group
    OUT/runs.csv                                    one row per run: status, message, figures

A run that fails for a reason of its own is recorded (``status: failed`` and its message in its
manifest and in ``runs.csv``) and the others go on; ``--resume`` retries it. Workers stop
within a second when the process that started them dies.
"""
from __future__ import annotations

import hashlib
import os
import re
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from search.config import (ConfigError, ExperimentConfig, load_config, override_grid, unread_by_config)
from search.results.files import TOOL, atomic_write_text, read_manifest, write_csv
from search.results.folder import ResultsExistError, RunDirectory, resolve
from search.runs.sizing import check_size

SUMMARY_COLUMNS = ("config", "overrides", "runs", "failed", "best_work_median", "best_work_q1",
                   "best_work_q3", "best_work_min", "best_work_max",
                   "best_work_over_bound_median", "best_work_peak_torque_median",
                   "hypervolume_median",
                   "hypervolume_q1", "hypervolume_q3", "evaluations_median")
RUN_COLUMNS = ("config", "overrides", "seed", "status", "best_work", "hypervolume",
               "evaluations", "folder", "message")

#: Longest group-folder name; longer labels are cut and made unique by a hash (file systems
#: allow 255 bytes a name).
MAX_NAME = 120


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch, as plain data a worker process can receive."""

    config: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    out: str
    label: str
    group: str


def folder_name(text: str) -> str:
    """``text`` as a folder name: unchanged when it is short and made of safe characters, else
    the safe characters, cut, and a hash of the whole text, so that two texts never share a
    name."""
    safe = re.sub(r"[^A-Za-z0-9._=+,@-]+", "_", text)
    if safe == text and len(text.encode()) <= MAX_NAME and text not in (".", ".."):
        return text
    digest = hashlib.sha1(text.encode("utf-8", "surrogatepass")).hexdigest()[:10]
    return f"{safe[:MAX_NAME - 11]}-{digest}"


def _label(overrides: list[tuple[str, Any]], varied: set[str]) -> str:
    """Name a combination by the keys that take several values (single values apply to all)."""
    return "__".join(f"{key}={value}" for key, value in overrides if key in varied)


def plan(experiment: ExperimentConfig, out: Path) -> list[BatchRun]:
    """Every run of the experiment, in a fixed order, each with a folder of its own.

    Raises:
        ConfigError: if two runs would share a folder.
    """
    runs = []
    varied = {key for key, values in experiment.overrides.items() if len(values) > 1}
    folders: dict[str, str] = {}
    for config_path in experiment.configs:
        for combination in override_grid(experiment.overrides):
            config, _ = load_config(config_path, shared=combination)
            try:                # before any run starts: a batch refuses what cannot run
                check_size(config)
            except ConfigError as error:
                context = ", ".join(f"{k}={v!r}" for k, v in combination)
                raise ConfigError(config_path, error.key, error.message
                                  + (f" (with {context})" if context else "")) from None
            label = _label(combination, varied)
            group = folder_name(config.name + (f"__{label}" if label else ""))
            if folders.setdefault(group, label) != label:
                raise ConfigError(None, "overrides", f"two combinations map to the folder "
                                  f"{group}: {folders[group]!r} and {label!r}")
            for seed in experiment.seeds:
                runs.append(BatchRun(config_path, tuple(combination), seed,
                                     str(out / group / f"seed-{seed}"), label, config.name))
    return runs


def _watch_parent(parent: int) -> None:
    """End this worker process when the process that started the batch has died (a kill -9
    of the parent would otherwise leave its workers writing for many seconds)."""
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.2)


_WATCHED: set[int] = set()


def lost_run(run: BatchRun, error: BaseException) -> dict:
    """The result of a run whose task never returned (its workers kept dying), in
    :func:`run_one`'s form."""
    message = " ".join(f"{type(error).__name__}: {error}".split())
    return {"config": run.group, "overrides": run.label, "seed": run.seed, "out": run.out,
            "status": "failed", "message": message}


def run_one(run: BatchRun, threads: int | None, parent: int | None = None) -> dict:
    """Run one batch entry in this process, its evaluator on ``threads`` threads (results do not
    depend on it); continue it when its folder holds an earlier, unfinished start.

    Never raises for a failure of the run's own: returns its status (``completed``, ``failed``
    or ``interrupted``), message and summary figures, with its identity.
    """
    from search.runs.runner import Interrupted, run as run_config
    if parent is not None and parent != os.getpid() and parent not in _WATCHED:
        _WATCHED.add(parent)
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    identity = {"config": run.group, "overrides": run.label, "seed": run.seed, "out": run.out}
    try:
        config, resolved = load_config(run.config, seed=run.seed, shared=list(run.overrides))
        result = run_config(config, Path(run.out), resume=True, progress=False,
                            threads=threads, source=run.config, resolved=resolved)
    except Interrupted as error:
        if parent == os.getpid():
            # A signal to the batch's own process (a --jobs 1 batch runs here): it stops the
            # batch, not just this run.
            raise Interrupted(f"batch stopped during {run.out} (checkpointed); continue with "
                              f"the same command plus --resume") from None
        return {**identity, "status": "interrupted", "message": str(error)}
    except Exception as error:  # noqa: BLE001 - contained: recorded, the batch goes on
        message = " ".join(f"{type(error).__name__}: {error}".split())
        return {**identity, "status": "failed", "message": message}
    # A completed run's message: why its hypervolume is 0, if it is (search.problem.archive).
    return {**identity, "status": "completed",
            "message": result.summary.get("hypervolume_note", ""), **result.summary}


def _refuse_foreign_runs(runs: list[BatchRun]) -> None:
    """Refuse, before any run starts, a batch whose run folders hold something not ours."""
    for run in runs:
        folder = Path(run.out)
        if folder.exists() and (not folder.is_dir() or folder.is_symlink()
                                or (any(folder.iterdir()) and read_manifest(folder) is None)):
            raise ResultsExistError(f"{folder}: not a run folder of {TOOL}'s; the batch never "
                                    f"writes into it: move it away, or choose another --out")


def run_batch(experiment: ExperimentConfig, out: Path, jobs: int = 1, resume: bool = False,
              force: bool = False, progress: bool = True, backend: str = "loky",
              scheduler: str | None = None) -> list[dict]:
    """Run every entry of an experiment; write summary.csv, summary.md and runs.csv.

    Args:
        experiment: the validated experiment.
        out: the batch's folder.
        jobs: worker processes (loky; or the workers of a Dask LocalCluster).
        resume: keep finished runs, continue unfinished ones, retry failed ones.
        force: replace an existing batch folder of ours (only files the project made).
        backend: ``loky`` (this machine) or ``dask`` (see :mod:`search.runs.backends`).
        scheduler: a running Dask scheduler's address (``tcp://HOST:PORT``); without it,
            ``dask`` starts a LocalCluster of ``jobs`` workers.

    Returns:
        One dict per run (identity, ``status``, ``message`` and summary figures), in the plan's
        order.
    """
    from search.runs.backends import executor

    # Absolute folders: a Dask worker's current folder is not ours.
    runs = plan(experiment, resolve(out))
    unread = unread_by_config(experiment)
    # No more workers than runs: each worker is a process of its own (--jobs 100000 would
    # start as many).
    with executor(backend, max(1, min(jobs, len(runs))), scheduler) as run_all, \
            RunDirectory(out, kind="batch", force=force, resume=resume) as batch_dir:
        _refuse_foreign_runs(runs)
        for config, keys in unread.items():   # once the batch runs: said before its runs
            for key, reader in keys.items():
                print(f"search: warning: {Path(config).name}: overrides.{key} does not apply "
                      f"to {reader}; its runs keep the config's own value", file=sys.stderr)
        batch_dir.start(None, None)
        if scheduler is None:   # this machine's workers share its kernel cache
            _prepare_kernels(runs, progress)
        order = {run.out: index for index, run in enumerate(runs)}
        summaries = sorted(run_all(runs, run_one, lost_run, progress, experiment.name),
                           key=lambda r: order[r["out"]])
        write_summary(batch_dir.path, summaries, unread)
        failed = [s for s in summaries if s["status"] != "completed"]
        batch_dir.finish(status="failed" if failed else "completed",
                         failed=[str(Path(s["out"]).relative_to(batch_dir.path)) for s in failed],
                         overrides=applied_overrides(runs, unread))
    return summaries


def _prepare_kernels(runs: list[BatchRun], progress: bool) -> None:
    """Compile each URDF arm's dynamics kernel once, here, before the runs start (saying so
    when it is a first compile): otherwise every worker would compile it at once, seconds each,
    under a progress bar that does not move; they then load it from the disk cache."""
    from search.dynamics import rne_kernels
    from search.figures.style import say_stderr

    seen = set()
    for run in runs:
        robot = tuple((key, value) for key, value in run.overrides
                      if key == "robot" or key.startswith("robot."))
        if (run.config, repr(robot)) in seen:
            continue
        seen.add((run.config, repr(robot)))
        try:
            arm = load_config(run.config, list(robot))[0].robot_model()
        except (ConfigError, ImportError, OSError):
            continue    # the run fails on its own and says why
        rne_kernels.prepare(arm, say_stderr if progress else None)


def applied_overrides(runs: list[BatchRun], unread: dict[str, dict[str, str]]
                      ) -> dict[str, dict]:
    """Per group folder: the overrides its runs were given (``applied``)
    and those its config does not read (``not_read``: key -> who does not read it)."""
    groups: dict[str, dict] = {}
    for run in runs:
        group = Path(run.out).parent.name
        skipped = unread.get(run.config, {})
        groups.setdefault(group, {
            "applied": {key: value for key, value in run.overrides if key not in skipped},
            "not_read": {key: skipped[key] for key, _ in run.overrides if key in skipped}})
    return groups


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
    for (config, label), everyone in groups.items():
        members = [m for m in everyone if m.get("status", "completed") == "completed"]
        works = [m.get("best_work") for m in members]
        finite = [w for w in works if w is not None]
        median, q1, q3 = _quantiles(works)
        hv_median, hv_q1, hv_q3 = _quantiles([m.get("hypervolume") for m in members])
        evaluations, _, _ = _quantiles([m.get("evaluations") for m in members])
        ratio, _, _ = _quantiles([m.get("best_work_over_bound") for m in members])
        # The best-W solution's own peak, not the lowest peak of the run (another solution).
        own_peak, _, _ = _quantiles([m.get("best_work_peak_torque") for m in members])
        rows.append([config, label, len(everyone), len(everyone) - len(members), median, q1, q3,
                     min(finite) if finite else float("nan"),
                     max(finite) if finite else float("nan"), ratio, own_peak, hv_median, hv_q1,
                     hv_q3, evaluations])
    return rows


def write_summary(out: Path, summaries: list[dict],
                  unread: dict[str, dict[str, str]] | None = None) -> None:
    """summary.csv and summary.md (per group, across seeds) and runs.csv (per run);
    ``unread`` (config path -> {override key: who does not read it}) adds a list of the
    overrides some configs do not read to summary.md. The names in summary.md are Markdown
    text, never HTML or links (``search.figures.report.markdown_text``)."""
    from search.figures.report import markdown_code, markdown_text
    rows = summarize(summaries)
    write_csv(out / "summary.csv", SUMMARY_COLUMNS, rows)
    write_csv(out / "runs.csv", RUN_COLUMNS,
              [[s["config"], s["overrides"], s["seed"], s["status"], s.get("best_work"),
                s.get("hypervolume"), s.get("evaluations"),
                str(Path(s["out"]).relative_to(out)), s.get("message", "")] for s in summaries])
    lines = ["# Batch summary", "",
             "Best total work W (J) and hypervolume (J Nm) across seeds: median [q1, q3]; "
             "its peak: the median of each best-W solution's own peak torque (Nm).", "",
             "| config | overrides | runs | failed | best W | min W | best W / bound | "
             "its peak | hypervolume |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {markdown_text(row[0])} | {markdown_text(row[1] or '-')} | {row[2]} | "
                     f"{row[3]} | {row[4]:.4g} "
                     f"[{row[5]:.4g}, {row[6]:.4g}] | {row[7]:.4g} | {row[9]:.3g} | "
                     f"{row[10]:.4g} | {row[11]:.4g} [{row[12]:.4g}, {row[13]:.4g}] |")
    if unread:
        lines += ["", "Overrides some configs do not read (their runs keep the config's own "
                      "value, so their groups may differ in more than the overrides):", ""]
        lines += [f"* `{key}`: {markdown_text(Path(config).name)} ({reader})"
                  for config, keys in unread.items() for key, reader in keys.items()]
    failed = [s for s in summaries if s["status"] != "completed"]
    if failed:
        lines += ["", "Runs that did not complete (`search batch --resume` retries them):", ""]
        lines += [f"* {markdown_code(Path(s['out']).relative_to(out))}: {s['status']}: "
                  f"{markdown_text(s.get('message', ''))}" for s in failed]
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
