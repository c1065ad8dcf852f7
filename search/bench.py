"""Timings of the evaluators: a naive per-sample loop, the numpy path, the fused numba path.

Throughput is in samples per second, where the samples of a batch are P * (N + 1): every
trajectory sample counted once (P trajectories of N + 1 samples each). Every timing is the
median of ``repeats`` calls with ``time.perf_counter``, after one warm-up call (which also pays
numba's compilation, or loads it from numba's cache). The trajectories are realistic ones: the
3-via-point multi-segment family with random genomes within its bounds, on the paper's task.

    python -m search.bench                      # the default sizes, a table on stdout
    python -m search.bench --sizes 1000 --json  # the raw result

A hook for timings measured elsewhere (for example a full GA generation): ``extra_timings`` in the
result, a dict of name -> seconds that :func:`format_table` prints as it finds it.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from typing import Callable

import numpy as np

from . import fused
from .dynamics import bias_vector, evaluate_numpy, mass_matrix
from .families import MultiSegment
from .robot import Robot
from .task import Task


def naive_evaluate(q: np.ndarray, dt: float, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The textbook loop: for every trajectory and sample, build the 3x3 A and the 3-vector b.

    Args:
        q: joint angles in rad, shape (P, N + 1, 3).
        dt: time step in s.
        robot: a 3-link arm.

    Returns:
        (work in J, peak |Gamma| in Nm), each (P, 3).
    """
    n_traj, n_samples, n_joints = q.shape
    work = np.zeros((n_traj, n_joints))
    peak = np.zeros((n_traj, n_joints))
    for p in range(n_traj):
        for k in range(n_samples - 2):
            qd = (q[p, k + 1] - q[p, k]) / dt
            qdd = ((q[p, k + 2] - q[p, k + 1]) / dt - qd) / dt
            torque = mass_matrix(q[p, k], robot) @ qdd - bias_vector(q[p, k], qd, robot)
            work[p] += np.abs(torque * qd) * dt
            peak[p] = np.maximum(peak[p], np.abs(torque))
    return work, peak


def _median_time(call: Callable[[], object], repeats: int) -> float:
    call()  # warm-up: JIT or cache load, first-touch of memory
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def machine_info() -> dict:
    """CPU model, core count, load, library versions and numba's threads for the table header."""
    model = platform.processor() or platform.machine()
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        for line in lscpu.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
                break
    except (OSError, subprocess.SubprocessError):
        pass
    info = {
        "cpu": model,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "numba": None,
        "numba_threads": None,
    }
    if fused.numba_available():
        import numba
        info["numba"] = numba.__version__
        info["numba_threads"] = numba.get_num_threads()
    return info


def trajectories(n_traj: int, samples: int, seed: int = 0) -> tuple[np.ndarray, Task]:
    """Random 3-via-point multi-segment trajectories on the paper's task.

    Args:
        n_traj: P.
        samples: N + 1 samples per trajectory.
        seed: seed of the genome draw.

    Returns:
        (q in rad of shape (P, N + 1, 3), the task).
    """
    task = Task.paper(steps=samples - 1)
    family = MultiSegment(via_points=3)
    low, high = family.bounds(task.n_joints)
    genomes = np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))
    return family.trajectories(genomes, task), task


def run_benchmark(sizes: tuple[int, ...] = (20, 200, 1000), samples: int = 2001,
                  repeats: int = 5, naive_trajectories: int = 2, seed: int = 0) -> dict:
    """Time the evaluators on batches of ``sizes`` trajectories of ``samples`` samples.

    Args:
        sizes: batch sizes P to time the numpy and fused paths on.
        samples: N + 1, samples per trajectory.
        repeats: timed calls per measurement (the median is kept), after one warm-up.
        naive_trajectories: P for the naive per-sample loop (slow: keep it small).
        seed: seed of the random genomes.

    Returns:
        A JSON-serialisable dict: ``machine`` (see :func:`machine_info`), ``samples``,
        ``repeats``, ``naive`` (P, seconds, samples_per_s), ``rows`` (one per size: P, seconds and
        samples/s of ``numpy``, ``fused_1`` (one thread), ``fused_all`` (all numba threads), the
        ratios ``fused_1_over_numpy``, ``fused_all_over_numpy``, ``all_over_1``, and
        ``max_rel_diff`` of the fused objectives from numpy's), and ``extra_timings``, an empty
        dict of name -> seconds for timings measured elsewhere.
    """
    if samples < 4 or repeats < 1 or naive_trajectories < 1 or min(sizes, default=0) < 1:
        raise ValueError(f"need samples >= 4, repeats >= 1 and batch sizes >= 1; got "
                         f"samples={samples}, repeats={repeats}, sizes={tuple(sizes)}, "
                         f"naive_trajectories={naive_trajectories}")
    robot = Robot.paper()
    result: dict = {"machine": machine_info(), "samples": samples, "repeats": repeats,
                    "samples_definition": "P * (N + 1): every trajectory sample counted once",
                    "rows": [], "extra_timings": {}}

    q, task = trajectories(naive_trajectories, samples, seed)
    seconds = _median_time(lambda: naive_evaluate(q, task.dt, robot), max(1, min(repeats, 3)))
    result["naive"] = {"P": naive_trajectories, "seconds": seconds,
                       "samples_per_s": q.shape[0] * q.shape[1] / seconds}

    have_numba = fused.numba_available()
    threads = result["machine"]["numba_threads"]
    for n_traj in sizes:
        q, task = trajectories(n_traj, samples, seed)
        count = q.shape[0] * q.shape[1]
        row: dict = {"P": n_traj, "samples": count}
        row["numpy_s"] = _median_time(lambda: evaluate_numpy(q, task.dt, robot), repeats)
        if have_numba:
            row["fused_1_s"] = _median_time(
                lambda: fused.evaluate_fused(q, task.dt, robot, threads=1), repeats)
            row["fused_all_s"] = _median_time(
                lambda: fused.evaluate_fused(q, task.dt, robot, threads=threads), repeats)
            reference = evaluate_numpy(q, task.dt, robot)
            got = fused.evaluate_fused(q, task.dt, robot)
            row["max_rel_diff"] = float(max(
                np.max(np.abs(got.work - reference.work) / np.abs(reference.work)),
                np.max(np.abs(got.peak_torque - reference.peak_torque)
                       / np.abs(reference.peak_torque))))
        for name in ("numpy", "fused_1", "fused_all"):
            if f"{name}_s" in row:
                row[f"{name}_samples_per_s"] = count / row[f"{name}_s"]
        if have_numba:
            row["fused_1_over_numpy"] = row["numpy_s"] / row["fused_1_s"]
            row["fused_all_over_numpy"] = row["numpy_s"] / row["fused_all_s"]
            row["all_over_1"] = row["fused_1_s"] / row["fused_all_s"]
        result["rows"].append(row)
    return result


def format_table(result: dict) -> str:
    """The benchmark result as a plain-text (Markdown) table, machine first."""
    machine = result["machine"]
    numba_text = (f"numba {machine['numba']}, {machine['numba_threads']} threads"
                  if machine["numba"] else "numba not installed")
    lines = [
        f"machine: {machine['cpu']}, {machine['cores']} cores; python {machine['python']}, "
        f"numpy {machine['numpy']}, {numba_text}; 1-min load average at start "
        f"{machine['load_average_1min']}",
        f"samples = P * (N + 1) with N + 1 = {result['samples']} samples per trajectory; "
        f"times are medians of {result['repeats']} calls after a warm-up",
        "",
        "| path | P | time (ms) | samples/s |",
        "|---|---:|---:|---:|",
    ]
    naive = result["naive"]
    lines.append(f"| naive loop (3x3 A, b per sample) | {naive['P']} | "
                 f"{naive['seconds'] * 1e3:.1f} | {naive['samples_per_s']:.3g} |")
    threads = machine["numba_threads"]
    labels = {"numpy": "numpy (evaluate_numpy)", "fused_1": "fused, 1 thread",
              "fused_all": f"fused, {threads} threads"}
    for row in result["rows"]:
        for name, label in labels.items():
            if f"{name}_s" in row:
                lines.append(f"| {label} | {row['P']} | {row[f'{name}_s'] * 1e3:.1f} | "
                             f"{row[f'{name}_samples_per_s']:.3g} |")
    ratio_rows = [row for row in result["rows"] if "fused_1_over_numpy" in row]
    if ratio_rows:
        lines += ["", "| P | fused 1 thread / numpy | fused all / numpy | all threads / 1 thread "
                      "| max rel. diff. from numpy |", "|---:|---:|---:|---:|---:|"]
        for row in ratio_rows:
            lines.append(f"| {row['P']} | {row['fused_1_over_numpy']:.2f}x | "
                         f"{row['fused_all_over_numpy']:.2f}x | {row['all_over_1']:.2f}x | "
                         f"{row['max_rel_diff']:.1e} |")
    if result.get("extra_timings"):
        lines += ["", "| extra timing | time (s) |", "|---|---:|"]
        lines += [f"| {name} | {seconds:.4g} |"
                  for name, seconds in result["extra_timings"].items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m search.bench``: run the benchmark, print the table (or the JSON)."""
    parser = argparse.ArgumentParser(prog="python -m search.bench",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 200, 1000],
                        help="batch sizes P (default: 20 200 1000)")
    parser.add_argument("--samples", type=int, default=2001, help="N + 1 per trajectory")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per measurement")
    parser.add_argument("--json", action="store_true", help="print the raw result as JSON")
    args = parser.parse_args(argv)
    try:
        result = run_benchmark(tuple(args.sizes), args.samples, args.repeats)
    except ValueError as error:
        parser.error(str(error))
    print(json.dumps(result, indent=2) if args.json else format_table(result), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
