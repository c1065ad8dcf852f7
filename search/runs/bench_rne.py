"""Timings of the recursive Newton-Euler kernel (``search bench``'s last table).

The fused RNE kernel of any arm (:mod:`search.dynamics.rne_kernels`) for J = 2, 3 and 6 links on
one and two threads, and on the paper's arm against the closed-form kernel
(:mod:`search.dynamics.closed_form_kernels`) that evaluates it there. Samples and medians are
counted as in :mod:`search.runs.bench`.

Beside each J, the exact-state path on the same arm: the dense family's compiled evaluation
(:func:`search.trajectories.dense.evaluate_dense`, RNE at the family's quadrature nodes), whose
samples are the nodes, zero-weight end nodes included: P x S.
"""
from __future__ import annotations

import statistics
import time
from typing import Callable

import numpy as np

from search.dynamics import closed_form_kernels, rne, rne_kernels
from search.dynamics.arm import Arm
from search.dynamics.quadrature import evaluate_states_numpy
from search.dynamics.task import Task
from search.trajectories.dense import DenseSpline
from search.trajectories.via_points import MultiSegment

#: The grid of the tasks the analytic families are timed on: their evaluation does not depend on
#: the grid (only their bounds and checks do: the shortest knot interval or ramp it must
#: resolve), so a fixed grid fine enough for those, whatever the benchmark's samples.
DENSE_STEPS = 2000


def rne_arm(n_joints: int) -> Arm:
    """The arm the benchmark times for J links: the general case, vertical plane and payload.

    J homogeneous bars of 0.1 m and 0.2 kg each, a 0.05 kg payload with 1e-5 kg m^2 of inertia,
    g = 9.81 m/s^2 (so the sincos of theta_1 that gravity needs is timed too).
    """
    return Arm(lengths=(0.1,) * n_joints, masses=(0.2,) * n_joints, payload_mass=0.05,
               payload_inertia=1e-5, gravity=9.81, name=f"benchmark-{n_joints}")


def rne_trajectories(n_joints: int, n_traj: int, samples: int, seed: int = 0,
                     start: tuple[float, ...] | None = None,
                     end: tuple[float, ...] | None = None) -> tuple[np.ndarray, Task]:
    """Realistic trajectories: the 3-via-point multi-segment family, random genomes in bounds.

    Args:
        n_joints: J.
        n_traj: P.
        samples: N + 1 per trajectory, over 20 s.
        seed: seed of the postures (when not given) and of the genomes.
        start, end: the postures in rad (default: uniform in [-pi/2, pi/2] per joint).

    Returns:
        (q in rad of shape (P, N + 1, J), the task).
    """
    rng = np.random.default_rng(seed)
    if start is None:
        start = tuple(rng.uniform(-np.pi / 2, np.pi / 2, n_joints))
    if end is None:
        end = tuple(rng.uniform(-np.pi / 2, np.pi / 2, n_joints))
    task = Task(start=start, end=end, duration=20.0, steps=samples - 1)
    family = MultiSegment(via_points=3)
    low, high = family.bounds(n_joints)
    genomes = rng.uniform(low, high, size=(n_traj, low.size))
    return family.trajectories(genomes, task), task


def exact_state_genomes(n_traj: int, task: Task, seed: int = 0, family=None
                        ) -> tuple[object, np.ndarray, Task]:
    """Random genomes of an analytic family (default: the dense family, default settings)
    within its bounds, for ``task``'s postures and duration on a grid of :data:`DENSE_STEPS`
    steps.

    Returns:
        (the family, genomes (P, D), the task on that grid).
    """
    task = Task(start=task.start, end=task.end, duration=task.duration, steps=DENSE_STEPS)
    family = DenseSpline() if family is None else family
    low, high = family.bounds(task)
    genomes = np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))
    return family, genomes, task


def node_samples(family, genomes: np.ndarray, task: Task) -> int:
    """The samples of an exact-state evaluation: P genomes x S quadrature nodes (end nodes
    included; S is the same for every genome)."""
    return genomes.shape[0] * family.quadrature(genomes[:1], task)[0].shape[-1]


def exact_state_max_rel_diff(family, genomes: np.ndarray, task: Task, arm: Arm) -> float:
    """Largest relative difference of a family's compiled evaluation from the numpy path (its
    states at its nodes, :func:`search.dynamics.quadrature.evaluate_states_numpy`)."""
    times, weights = family.quadrature(genomes, task)
    reference = evaluate_states_numpy(*family.states(genomes, times, task), weights, arm)
    return _max_rel_diff_fields(family.evaluate(genomes, task, arm), reference,
                                ("work", "peak_torque"))


def median_times_alternating(calls: dict, repeats: int) -> dict:
    """Median wall time in s of each call, after a warm-up of each (compilation, first touch).

    The calls take turns, so that a change of the machine's load in the meantime (other
    processes) affects them alike and their ratios stay fair.
    """
    for call in calls.values():
        call()
    times: dict = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(values) for name, values in times.items()}


def least_thread_times(calls: dict, repeats: int) -> dict:
    """The least CPU time in s of the calling thread (``time.thread_time``) over ``repeats``
    calls of each one-thread call, after a warm-up of each, the calls taking turns: what a call
    costs on one core, whatever else the machine runs (its wall time on a loaded machine also
    counts the time it waited for a core)."""
    for call in calls.values():
        call()
    least = {name: float("inf") for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.thread_time()
            call()
            least[name] = min(least[name], time.thread_time() - start)
    return least


def _max_rel_diff_fields(got, reference, fields) -> float:
    return float(max(np.max(np.abs(getattr(got, f) - getattr(reference, f))
                            / np.abs(getattr(reference, f))) for f in fields))


def benchmark_rne(n_traj: int = 1000, samples: int = 2001, repeats: int = 5,
                  joints: tuple[int, ...] = (2, 3, 6), threads: tuple[int, ...] = (1, 2),
                  check_trajectories: int = 8, seed: int = 0) -> dict:
    """Time the RNE kernel for several J, and against the closed-form kernel on the paper's arm.

    Every timing is the median of ``repeats`` calls after one warm-up call, the calls compared
    in a row (work + peak and all measures; closed form and RNE) taking turns; throughput is in
    samples per second, samples = P * (N + 1) (every trajectory sample counted once, as
    ``search bench`` does).

    Args:
        n_traj: P, trajectories per call.
        samples: N + 1, samples per trajectory.
        repeats: timed calls per figure.
        joints: the J to time, each on :func:`rne_arm` (gravity and a payload).
        threads: numba thread counts to time (those above numba's maximum are skipped).
        check_trajectories: trajectories on which the kernel is compared with the numpy RNE.
        seed: seed of the trajectories.

    Returns:
        A JSON-serialisable dict: ``P``, ``samples``, ``repeats``, ``samples_definition``,
        ``rows`` (one per J and thread count: ``J``, ``threads``, ``evaluate_s`` and
        ``evaluate_samples_per_s`` (work and peak,
        :func:`search.dynamics.rne_kernels.evaluate_rne_fused`), ``measures_s`` and
        ``measures_samples_per_s`` (all four measures,
        :func:`search.dynamics.rne_kernels.measures_fused`), ``max_rel_diff`` of the measures
        from :func:`search.dynamics.rne.measures_rne`; the exact-state path on the same arm:
        ``dense_samples`` (P x S nodes), ``dense_s``, ``dense_samples_per_s``,
        ``dense_over_evaluate`` (its samples/s over ``evaluate``'s) and ``dense_max_rel_diff``
        from the numpy path, see :func:`dense_max_rel_diff`), and ``paper`` (one per thread count, on
        the paper's arm and trajectories like ``search bench``'s: ``closed_s`` and
        ``closed_samples_per_s`` of :func:`search.dynamics.closed_form_kernels.evaluate_fused`,
        ``rne_s`` and ``rne_samples_per_s`` of
        :func:`search.dynamics.rne_kernels.evaluate_rne_fused`, ``rne_over_closed`` (time
        ratio), ``max_rel_diff``).

    Raises:
        ImportError: numba is not installed.
    """
    rne_kernels._require_numba()
    import numba
    if n_traj < 1 or samples < 4 or repeats < 1:
        raise ValueError(f"need n_traj >= 1, samples >= 4, repeats >= 1; got {n_traj}, "
                         f"{samples}, {repeats}")
    threads = tuple(t for t in threads if 1 <= t <= numba.config.NUMBA_NUM_THREADS)
    result: dict = {"P": n_traj, "samples": samples, "repeats": repeats,
                    "samples_definition": "P * (N + 1): every trajectory sample counted once",
                    "rows": [], "paper": []}
    for n_joints in joints:
        result["rows"] += _rows_of_arm(n_joints, n_traj, samples, repeats, threads,
                                       check_trajectories, seed)
    result["paper"] = _rows_of_paper_arm(n_traj, samples, repeats, threads, check_trajectories,
                                         seed)
    return result


def _rows_of_arm(n_joints: int, n_traj: int, samples: int, repeats: int,
                 threads: tuple[int, ...], check_trajectories: int, seed: int) -> list[dict]:
    """The rows of :func:`benchmark_rne` for J links, one per thread count."""
    arm = rne_arm(n_joints)
    q, task = rne_trajectories(n_joints, n_traj, samples, seed)
    check = q[:check_trajectories]
    fields = ("work", "positive_work", "squared_torque", "peak_torque")
    max_rel_diff = _max_rel_diff_fields(rne_kernels.measures_fused(check, task.dt, arm),
                                        rne.measures_rne(check, task.dt, arm), fields)
    family, genomes, dense_task = exact_state_genomes(n_traj, task, seed)
    head = {"J": n_joints, "dense_samples": node_samples(family, genomes, dense_task),
            "dense_max_rel_diff": exact_state_max_rel_diff(
                family, genomes[:check_trajectories], dense_task, arm)}
    rows = _rows_per_thread_count(threads, repeats, n_traj * samples, max_rel_diff, lambda t: {
        "evaluate_s": lambda: rne_kernels.evaluate_rne_fused(q, task.dt, arm, threads=t),
        "measures_s": lambda: rne_kernels.measures_fused(q, task.dt, arm, threads=t),
        "dense_s": lambda: family.evaluate(genomes, dense_task, arm, threads=t)},
        head=head, counts={"dense_s": head["dense_samples"]})
    for row in rows:
        row["dense_over_evaluate"] = (row["dense_samples_per_s"]
                                      / row["evaluate_samples_per_s"])
    return rows


def _rows_of_paper_arm(n_traj: int, samples: int, repeats: int, threads: tuple[int, ...],
                       check_trajectories: int, seed: int) -> list[dict]:
    """The ``paper`` rows of :func:`benchmark_rne`: closed form against RNE, per thread count."""
    arm = Arm.paper()
    q, task = rne_trajectories(3, n_traj, samples, seed,
                               start=tuple(np.radians([-60.0, 100.0, -20.0])),
                               end=tuple(np.radians([75.0, 60.0, 20.0])))
    check = q[:check_trajectories]
    max_rel_diff = _max_rel_diff_fields(rne_kernels.evaluate_rne_fused(check, task.dt, arm),
                                        closed_form_kernels.evaluate_fused(check, task.dt, arm),
                                        ("work", "peak_torque"))
    rows = _rows_per_thread_count(threads, repeats, n_traj * samples, max_rel_diff, lambda t: {
        "closed_s": lambda: closed_form_kernels.evaluate_fused(q, task.dt, arm, threads=t),
        "rne_s": lambda: rne_kernels.evaluate_rne_fused(q, task.dt, arm, threads=t)})
    for row in rows:
        row["rne_over_closed"] = row["rne_s"] / row["closed_s"]
    return rows


def _rows_per_thread_count(threads: tuple[int, ...], repeats: int, count: int,
                           max_rel_diff: float, calls: Callable[[int], dict],
                           head: dict | None = None, counts: dict | None = None) -> list[dict]:
    """One row per thread count t: ``head``, t, ``max_rel_diff``, then for each NAME_s -> call of
    ``calls(t)`` its median time NAME_s in s (:func:`median_times_alternating`) and
    NAME_samples_per_s (``count`` samples a call, or ``counts[NAME_s]``)."""
    rows = []
    counts = counts or {}
    for count_threads in threads:
        seconds = median_times_alternating(calls(count_threads), repeats)
        row = {**(head or {}), "threads": count_threads, "max_rel_diff": max_rel_diff, **seconds}
        row.update({f"{name[:-2]}_samples_per_s": counts.get(name, count) / time_s
                    for name, time_s in seconds.items()})
        rows.append(row)
    return rows


def format_rne_benchmark(result: dict) -> str:
    """The result of :func:`benchmark_rne` as Markdown tables."""
    lines = [f"RNE kernel: P = {result['P']} trajectories x {result['samples']} samples, "
             f"medians of {result['repeats']} calls after a warm-up; samples/s = P (N + 1) / time",
             "", "| J | threads | work + peak: ms | samples/s | all four measures: ms | samples/s "
                 "| max rel. diff. from numpy RNE |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in result["rows"]:
        lines.append(f"| {row['J']} | {row['threads']} | {row['evaluate_s'] * 1e3:.1f} | "
                     f"{row['evaluate_samples_per_s']:.3g} | {row['measures_s'] * 1e3:.1f} | "
                     f"{row['measures_samples_per_s']:.3g} | {row['max_rel_diff']:.1e} |")
    lines += ["", "Exact states on the same arms: the dense family's compiled evaluation, "
                  "P genomes x S quadrature nodes (end nodes included) a call", "",
              "| J | threads | samples | ms | samples/s | samples/s / grid RNE's | max rel. diff. "
              "from numpy |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in result["rows"]:
        lines.append(f"| {row['J']} | {row['threads']} | {row['dense_samples']} | "
                     f"{row['dense_s'] * 1e3:.1f} | {row['dense_samples_per_s']:.3g} | "
                     f"{row['dense_over_evaluate']:.2f}x | {row['dense_max_rel_diff']:.1e} |")
    lines += ["", "Paper's arm (J = 3, horizontal plane): closed form "
                  "(search.dynamics.closed_form_kernels) against RNE",
              "", "| threads | closed form: ms | samples/s | RNE: ms | samples/s | RNE / closed "
                  "| max rel. diff. |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in result["paper"]:
        lines.append(f"| {row['threads']} | {row['closed_s'] * 1e3:.1f} | "
                     f"{row['closed_samples_per_s']:.3g} | {row['rne_s'] * 1e3:.1f} | "
                     f"{row['rne_samples_per_s']:.3g} | {row['rne_over_closed']:.2f}x | "
                     f"{row['max_rel_diff']:.1e} |")
    return "\n".join(lines)
