"""Timings of the evaluators and of a whole GA generation.

Evaluators: a naive per-sample loop, the numpy path, the fused numba path on stored angles, and
the knots kernel (:func:`search.dynamics.closed_form_kernels.evaluate_knots`), which generates
the angles inside the kernel; the latter is compared with the two steps it fuses, numpy's
generation (:func:`search.trajectories.techniques.blended_path`) followed by the fused
evaluation.

GA generation: ``GeneticAlgorithm.step()`` of ``configs/paper_ga_multisegment.yaml`` (3 via
points and a searched blend; its population set to P, its grid to the benchmark's samples), on
one core (``threads=1``) and on all of numba's threads, with the share of the generation spent in
``Problem.evaluate`` (trajectory generation + evaluation) and, in a separate instrumented pass on
one core, where the rest goes (DEAP's clone, selection, crossover and mutation, and the archive
and bookkeeping of ``Algorithm.evaluate``).

Throughput is in samples per second, where the samples of a batch are P * (N + 1): every
trajectory sample counted once (P trajectories of N + 1 samples each); for a GA generation, the
individuals it evaluates (P minus the unchanged elites, usually) times N + 1. Every timing is the
median of ``repeats`` calls with ``time.perf_counter``, after one warm-up call (which also pays
numba's compilation, or loads it from numba's cache). The trajectories are realistic ones: the
3-via-point multi-segment family with random genomes within its bounds, on the paper's task.

    search bench                      # the default sizes, tables on stdout
    search bench --sizes 1000 --json  # the raw result
    search bench --large 100000       # time and peak memory of 100,000 genomes at once

Exact states: the dense family (:class:`search.trajectories.dense.DenseSpline`, default
settings, random genomes within its bounds on the paper's task) evaluated on its own quadrature,
by its compiled evaluation (:func:`search.trajectories.dense.evaluate_dense`) on one and all
threads, on the paper's arm (closed form) and on a general arm (RNE: :func:`search.runs.bench_rne.
rne_arm` with J = 3, gravity and a payload), against the numpy path (the family's states at its
nodes, then :func:`search.dynamics.quadrature.evaluate_states_numpy`, by chunks). Its samples are the
quadrature nodes, zero-weight end nodes included: P x S (S = 200 by default, whatever the
benchmark's N + 1); its samples/s are compared with the fused kernel's on one thread. The
via-spline family (:class:`search.trajectories.spline.ViaSpline`) likewise, on the paper's arm
and on the general arm (S = 464 by default for 3 joints). The one-thread calls take turns among
themselves (the parallel ones apart: numba's threads spinning after a parallel call slowed the
call after it), and the exact-state ones and the fused kernel are also timed by their CPU time
(:func:`search.runs.bench_rne.least_thread_times`), which a loaded machine does not blur.

Recursive Newton-Euler (:func:`search.runs.bench_rne.benchmark_rne`): the fused RNE kernel of any
arm for J = 2, 3 and 6 links on one and two threads, and on the paper's arm against the
closed-form kernel.

The spatial kernel (:func:`search.runs.bench_spatial.benchmark_spatial`): the compiled
recursive Newton-Euler of the UR5 (``configs/robots/ur5.urdf``, 6 joints, gravity) against
pinocchio's ``rneaInParallel`` on one thread, on the same states, in ns per sample (skipped in
one line without pinocchio).

A hook for timings measured elsewhere: ``extra_timings`` in the result, a dict of name -> seconds
that :func:`format_table` prints as it finds it.

Each phase (the naive loop, each batch size, each GA population, the large evaluation) announces
itself in one line through ``say`` (stderr by default, so ``--json`` output stays clean; None for
silence).
"""
from __future__ import annotations

import dataclasses
import gc
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from search.dynamics import closed_form_kernels
from search.dynamics.arm import Arm
from search.dynamics.inverse import bias_vector, evaluate_numpy, mass_matrix
from search.dynamics.quadrature import CHUNK_SAMPLES, evaluate_states_numpy
from search.dynamics.task import Task
from search.runs.bench_rne import (benchmark_rne, exact_state_genomes, exact_state_max_rel_diff,
                                   format_rne_benchmark, least_thread_times,
                                   median_times_alternating, node_samples, rne_arm)
from search.runs.bench_spatial import MAX_SAMPLES, benchmark_spatial, format_spatial_benchmark
from search.trajectories.spline import ViaSpline
from search.trajectories.techniques import blended_path
from search.trajectories.via_points import MultiSegment


#: Genomes on which the compiled dense evaluation is compared with the numpy path.
DENSE_CHECK_GENOMES = 8

#: The one-thread calls also timed by their CPU time (:func:`least_thread_times`).
EXACT_STATE_CPU = ("fused_1_s", "dense_1_s", "dense_rne_1_s", "via_1_s", "via_rne_1_s")


def say_stderr(text: str) -> None:
    """One progress line on stderr."""
    print(f"search: {text}", file=sys.stderr, flush=True)


def _tell(say: Callable[[str], None] | None, text: str) -> None:
    if say is not None:
        say(text)


def naive_evaluate(q: np.ndarray, dt: float, arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """The textbook loop: for every trajectory and sample, build the 3x3 A and the 3-vector b.

    Args:
        q: joint angles in rad, shape (P, N + 1, 3).
        dt: time step in s.
        arm: a 3-link arm.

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
            torque = mass_matrix(q[p, k], arm) @ qdd - bias_vector(q[p, k], qd, arm)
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
    if closed_form_kernels.numba_available():
        import numba
        info["numba"] = numba.__version__
        info["numba_threads"] = numba.get_num_threads()
    return info


#: The GA a generation is timed on (its population and grid are set by the benchmark), in the
#: checkout's configs/ beside the package.
GA_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "paper_ga_multisegment.yaml"


def knots(n_traj: int, samples: int, seed: int = 0
          ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], Task]:
    """Knots of random 3-via-point multi-segment trajectories on the paper's task.

    Args:
        n_traj: P.
        samples: N + 1 samples per trajectory.
        seed: seed of the genome draw.

    Returns:
        ((knot_times, knot_values, blend), the task): the arguments of
        :func:`search.trajectories.techniques.blended_path` after the sample times.
    """
    task = Task.paper(steps=samples - 1)
    family = MultiSegment(via_points=3)
    low, high = family.bounds(task.n_joints)
    genomes = np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))
    return family.knots(genomes, task), task


def trajectories(n_traj: int, samples: int, seed: int = 0) -> tuple[np.ndarray, Task]:
    """The trajectories of :func:`knots` (same arguments).

    Returns:
        (q in rad of shape (P, N + 1, 3), the task).
    """
    arrays, task = knots(n_traj, samples, seed)
    return blended_path(task.times, *arrays), task


def _max_rel_diff(got, reference) -> float:
    return float(max(
        np.max(np.abs(got.work - reference.work) / np.abs(reference.work)),
        np.max(np.abs(got.peak_torque - reference.peak_torque) / np.abs(reference.peak_torque))))


def run_benchmark(sizes: tuple[int, ...] = (20, 200, 1000), samples: int = 2001,
                  repeats: int = 5, naive_trajectories: int = 2, seed: int = 0,
                  ga: bool = True, rne_joints: tuple[int, ...] = (2, 3, 6),
                  spatial: bool = True,
                  say: Callable[[str], None] | None = say_stderr) -> dict:
    """Time the evaluators on batches of ``sizes`` trajectories of ``samples`` samples.

    Args:
        sizes: batch sizes P to time the numpy and fused paths on.
        samples: N + 1, samples per trajectory.
        repeats: timed calls per measurement (the median is kept), after one warm-up.
        naive_trajectories: P for the naive per-sample loop (slow: keep it small).
        seed: seed of the random genomes (and of the GA).
        ga: also time GA generations (:func:`run_ga_benchmark`) for the same sizes.
        rne_joints: the J to time the recursive Newton-Euler kernel on (:func:`benchmark_rne`,
            with P the largest of ``sizes``, on 1 and 2 threads); empty to skip it.
        spatial: also time the spatial kernel against pinocchio on the UR5
            (:func:`search.runs.bench_spatial.benchmark_spatial`, on P x (N + 1) states of the
            largest P, at most ``MAX_SAMPLES``).
        say: where each phase announces itself (None: nowhere).

    Returns:
        A JSON-serialisable dict: ``machine`` (see :func:`machine_info`), ``samples``,
        ``repeats``, ``naive`` (P, seconds, samples_per_s), ``rows`` (one per size: P, seconds and
        samples/s of ``numpy``, ``fused_1`` (one thread), ``fused_all`` (all numba threads), the
        ratios ``fused_1_over_numpy``, ``fused_all_over_numpy``, ``all_over_1``, and
        ``max_rel_diff`` of the fused objectives from numpy's; and for the generation:
        ``generate`` (numpy's blended_path alone), ``generate_fused_1`` (it plus ``fused_1``),
        ``knots_1`` and ``knots_all`` (the knots kernel), the ratios
        ``knots_1_over_generate_fused_1`` and ``knots_all_over_1``, ``knots_max_rel_diff`` from
        numpy's objectives and ``knots_equal_fused``; and for the exact states:
        ``dense_samples`` (P x S nodes), seconds and samples/s of ``dense_numpy`` (the numpy
        path), ``dense_1`` and ``dense_all`` (the compiled kernel, paper's arm), ``dense_rne_1``
        and ``dense_rne_all`` (a general arm), the samples/s ratios ``dense_1_over_fused_1``,
        ``dense_all_over_fused_1``, ``dense_rne_1_over_fused_1``, the time ratios
        ``dense_1_over_numpy`` and ``dense_all_over_1``, and ``dense_max_rel_diff`` and
        ``dense_rne_max_rel_diff`` from the numpy path; the same for the via-spline family:
        ``via_samples``, ``via_numpy``, ``via_1``, ``via_all``, ``via_rne_1`` (the general
        arm), ``via_1_over_fused_1``, ``via_rne_1_over_fused_1``, ``via_1_over_numpy``,
        ``via_max_rel_diff``, ``via_rne_max_rel_diff``; and the CPU time of the one-thread
        calls, which a loaded machine does not blur (:func:`search.runs.bench_rne.
        least_thread_times`): ``fused_1_cpu_s``, ``dense_1_cpu_s``, ``dense_rne_1_cpu_s``,
        ``via_1_cpu_s``, ``via_rne_1_cpu_s`` and the samples/s ratios
        ``dense_1_cpu_over_fused_1`` and so on), ``ga`` (see :func:`run_ga_benchmark`;
        empty when ``ga`` is False), ``rne`` (see :func:`benchmark_rne`; None without numba or
        ``rne_joints``), ``spatial`` (see :func:`search.runs.bench_spatial.benchmark_spatial`;
        None when ``spatial`` is False), and ``extra_timings``, an empty dict of name -> seconds for timings
        measured elsewhere.
    """
    if samples < 4 or repeats < 1 or naive_trajectories < 1 or min(sizes, default=0) < 1:
        raise ValueError(f"need samples >= 4, repeats >= 1 and batch sizes >= 1; got "
                         f"samples={samples}, repeats={repeats}, sizes={tuple(sizes)}, "
                         f"naive_trajectories={naive_trajectories}")
    arm = Arm.paper()
    result: dict = {"machine": machine_info(), "samples": samples, "repeats": repeats,
                    "samples_definition": "P * (N + 1): every trajectory sample counted once",
                    "rows": [], "extra_timings": {}}
    q, task = trajectories(naive_trajectories, samples, seed)
    _tell(say, f"bench: the naive per-sample loop, P = {naive_trajectories} trajectories of "
               f"{samples} samples...")
    seconds = _median_time(lambda: naive_evaluate(q, task.dt, arm), max(1, min(repeats, 3)))
    result["naive"] = {"P": naive_trajectories, "seconds": seconds,
                       "samples_per_s": q.shape[0] * q.shape[1] / seconds}
    for n_traj in sizes:
        _tell(say, f"bench: numpy, fused and knots evaluators, P = {n_traj} trajectories "
                   f"(median of {repeats} calls each)...")
        result["rows"].append(_time_evaluators(n_traj, samples, repeats, seed, arm,
                                               result["machine"]["numba_threads"]))
    result["ga"] = run_ga_benchmark(sizes, samples, repeats, seed, say) if ga else []
    result["rne"] = None
    if closed_form_kernels.numba_available() and rne_joints:
        n_traj = max(sizes)
        _tell(say, f"bench: recursive Newton-Euler kernel, J = {', '.join(map(str, rne_joints))}, "
                   f"P = {n_traj} trajectories, 1 and 2 threads, and the paper's arm against "
                   f"the closed form...")
        result["rne"] = benchmark_rne(n_traj, samples, repeats, joints=tuple(rne_joints),
                                      seed=seed)
    result["spatial"] = None
    if spatial:
        states = min(max(sizes) * samples, MAX_SAMPLES)
        _tell(say, f"bench: the spatial kernel against pinocchio's rneaInParallel on the UR5, "
                   f"{states} states, one thread...")
        result["spatial"] = benchmark_spatial(states, repeats, seed)
    return result


def _time_evaluators(n_traj: int, samples: int, repeats: int, seed: int, arm: Arm,
                     threads: int | None) -> dict:
    """One row of :func:`run_benchmark`: every evaluator on P = ``n_traj`` trajectories (the
    fused and knots kernels on 1 and ``threads`` threads, when numba is there)."""
    arrays, task = knots(n_traj, samples, seed)
    q = blended_path(task.times, *arrays)
    count = q.shape[0] * q.shape[1]
    row: dict = {"P": n_traj, "samples": count}
    row["numpy_s"] = _median_time(lambda: evaluate_numpy(q, task.dt, arm), repeats)
    row["generate_s"] = _median_time(lambda: blended_path(task.times, *arrays), repeats)
    have_numba = closed_form_kernels.numba_available()
    family, genomes, dense_task = exact_state_genomes(n_traj, task, seed)
    via, via_genomes, _ = exact_state_genomes(n_traj, task, seed, ViaSpline())
    general = rne_arm(3)
    row["dense_samples"] = node_samples(family, genomes, dense_task)
    row["via_samples"] = node_samples(via, via_genomes, dense_task)
    row["dense_numpy_s"] = _median_time(lambda: _numpy_path(family, genomes, dense_task, arm),
                                        repeats)
    row["via_numpy_s"] = _median_time(lambda: _numpy_path(via, via_genomes, dense_task, arm),
                                      repeats)
    if have_numba:
        fused, from_knots = closed_form_kernels.evaluate_fused, closed_form_kernels.evaluate_knots
        # Taking turns, so that the ratios of the compiled paths are fair on a shared machine;
        # the one-thread calls among themselves and the parallel ones among themselves: right
        # after a parallel call numba's OpenMP threads spin a while, and on a loaded machine
        # that took the CPU from a one-thread call that followed (it timed the 6 ms of the
        # dense family's one-thread call at 10 ms, and the fused kernel's 61 ms at 70 ms).
        calls = {
            "fused_1_s": lambda: fused(q, task.dt, arm, threads=1),
            "fused_all_s": lambda: fused(q, task.dt, arm, threads=threads),
            "knots_1_s": lambda: from_knots(*arrays, task.times, task.dt, arm, threads=1),
            "knots_all_s": lambda: from_knots(*arrays, task.times, task.dt, arm,
                                              threads=threads),
            "dense_1_s": lambda: family.evaluate(genomes, dense_task, arm, threads=1),
            "dense_all_s": lambda: family.evaluate(genomes, dense_task, arm, threads=threads),
            "dense_rne_1_s": lambda: family.evaluate(genomes, dense_task, general, threads=1),
            "dense_rne_all_s": lambda: family.evaluate(genomes, dense_task, general,
                                                       threads=threads),
            "via_1_s": lambda: via.evaluate(via_genomes, dense_task, arm, threads=1),
            "via_all_s": lambda: via.evaluate(via_genomes, dense_task, arm, threads=threads),
            "via_rne_1_s": lambda: via.evaluate(via_genomes, dense_task, general, threads=1)}
        for one_thread in (True, False):
            row.update(median_times_alternating(
                {name: call for name, call in calls.items()
                 if ("_all_" not in name) == one_thread}, repeats))
        # and the one-thread calls' CPU time, which a loaded machine does not blur
        cpu = least_thread_times({name: calls[name] for name in EXACT_STATE_CPU}, 3 * repeats)
        for name, seconds in cpu.items():
            row[name.replace("_1_s", "_1_cpu_s")] = seconds
        row["generate_fused_1_s"] = row["generate_s"] + row["fused_1_s"]
        reference = evaluate_numpy(q, task.dt, arm)
        got = fused(q, task.dt, arm)
        generated = from_knots(*arrays, task.times, task.dt, arm)
        row["max_rel_diff"] = _max_rel_diff(got, reference)
        row["knots_max_rel_diff"] = _max_rel_diff(generated, reference)
        row["knots_equal_fused"] = bool(
            np.array_equal(generated.work, got.work)
            and np.array_equal(generated.peak_torque, got.peak_torque))
        check = genomes[:DENSE_CHECK_GENOMES]
        row["dense_max_rel_diff"] = exact_state_max_rel_diff(family, check, dense_task, arm)
        row["dense_rne_max_rel_diff"] = exact_state_max_rel_diff(family, check, dense_task,
                                                                 general)
        row["via_max_rel_diff"] = exact_state_max_rel_diff(
            via, via_genomes[:DENSE_CHECK_GENOMES], dense_task, arm)
        row["via_rne_max_rel_diff"] = exact_state_max_rel_diff(
            via, via_genomes[:DENSE_CHECK_GENOMES], dense_task, general)
    for name in ("numpy", "fused_1", "fused_all", "generate_fused_1", "knots_1", "knots_all"):
        if f"{name}_s" in row:
            row[f"{name}_samples_per_s"] = count / row[f"{name}_s"]
    for name in ("dense_numpy", "dense_1", "dense_all", "dense_rne_1", "dense_rne_all"):
        if f"{name}_s" in row:
            row[f"{name}_samples_per_s"] = row["dense_samples"] / row[f"{name}_s"]
    for name in ("via_numpy", "via_1", "via_all", "via_rne_1"):
        if f"{name}_s" in row:
            row[f"{name}_samples_per_s"] = row["via_samples"] / row[f"{name}_s"]
    if have_numba:
        row["fused_1_over_numpy"] = row["numpy_s"] / row["fused_1_s"]
        row["fused_all_over_numpy"] = row["numpy_s"] / row["fused_all_s"]
        row["all_over_1"] = row["fused_1_s"] / row["fused_all_s"]
        row["knots_1_over_generate_fused_1"] = row["generate_fused_1_s"] / row["knots_1_s"]
        row["knots_all_over_1"] = row["knots_1_s"] / row["knots_all_s"]
        fused_rate = row["fused_1_samples_per_s"]
        row["dense_1_over_fused_1"] = row["dense_1_samples_per_s"] / fused_rate
        row["dense_all_over_fused_1"] = row["dense_all_samples_per_s"] / fused_rate
        row["dense_rne_1_over_fused_1"] = row["dense_rne_1_samples_per_s"] / fused_rate
        row["dense_1_over_numpy"] = row["dense_numpy_s"] / row["dense_1_s"]
        row["dense_all_over_1"] = row["dense_1_s"] / row["dense_all_s"]
        row["via_1_over_fused_1"] = row["via_1_samples_per_s"] / fused_rate
        row["via_rne_1_over_fused_1"] = row["via_rne_1_samples_per_s"] / fused_rate
        for name in EXACT_STATE_CPU[1:]:
            samples = row["via_samples" if name.startswith("via") else "dense_samples"]
            cpu = name.replace("_1_s", "_1_cpu")
            row[f"{cpu}_over_fused_1"] = (samples / row[f"{cpu}_s"]) / (
                count / row["fused_1_cpu_s"])
        row["via_1_over_numpy"] = row["via_numpy_s"] / row["via_1_s"]
    return row


def _numpy_path(family, genomes: np.ndarray, task: Task, arm: Arm) -> list:
    """An analytic family's evaluation without its kernel, by chunks of ``CHUNK_SAMPLES`` nodes:
    its quadrature and states in numpy, then
    :func:`search.dynamics.quadrature.evaluate_states_numpy` (the reference)."""
    step = max(1, CHUNK_SAMPLES * genomes.shape[0] // node_samples(family, genomes, task))
    parts = []
    for begin in range(0, genomes.shape[0], step):
        block = genomes[begin:begin + step]
        times, weights = family.quadrature(block, task)
        parts.append(evaluate_states_numpy(*family.states(block, times, task), weights, arm))
    return parts


class _Clock:
    """Wraps callables to add their wall time to named totals (for the GA breakdown)."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}

    def wrap(self, name: str, call: Callable) -> Callable:
        self.totals.setdefault(name, 0.0)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                self.totals[name] += time.perf_counter() - start
        return timed


def _time_generations(problem, config, repeats: int, seed: int,
                      breakdown: bool = False) -> dict:
    """Median wall time of ``step()`` and of the ``Problem.evaluate`` inside it.

    With ``breakdown``, DEAP's operators and ``Algorithm.evaluate`` are wrapped too and the
    median per-generation seconds of each part are returned instead (the wrappers add a little).
    """
    from search.problem import archive as archive_module
    from search.algorithms.ga import GeneticAlgorithm
    from search.runs.runner import one_generation
    clock = _Clock()
    problem = dataclasses.replace(problem)  # a private copy whose evaluate is timed
    object.__setattr__(problem, "evaluate", clock.wrap("evaluate", problem.evaluate))
    algorithm = GeneticAlgorithm(*problem.bounds(), config.algorithm, seed)
    archive = archive_module.Archive(problem.n_genes, (1.0, 1.0))
    if breakdown:
        for name in ("clone", "select", "mate", "mutate"):
            algorithm.toolbox.register(name, clock.wrap(name, getattr(algorithm.toolbox, name)))
        archive.add = clock.wrap("archive", archive.add)
    one_generation(algorithm, problem, archive)
    one_generation(algorithm, problem, archive)  # warm-up
    gc.freeze()       # as search.runs.runner does before a run's loop
    steps, parts, evaluated = [], [], []
    for _ in range(repeats):
        for name in clock.totals:
            clock.totals[name] = 0.0
        before = archive.evaluations
        start = time.perf_counter()
        one_generation(algorithm, problem, archive)
        steps.append(time.perf_counter() - start)
        parts.append(dict(clock.totals))
        evaluated.append(archive.evaluations - before)
    out = {"step_s": statistics.median(steps),
           "evaluate_s": statistics.median(part["evaluate"] for part in parts),
           "evaluate_share": sum(part["evaluate"] for part in parts) / sum(steps),
           "evaluated": statistics.median(evaluated)}
    if breakdown:
        seconds = {name: statistics.median(part[name] for part in parts) for name in clock.totals}
        seconds["archive_and_bookkeeping"] = seconds.pop("archive")
        seconds["other"] = out["step_s"] - sum(seconds.values())
        out["breakdown_s"] = seconds
    return out


def run_ga_benchmark(sizes: tuple[int, ...] = (20, 200, 1000), samples: int = 2001,
                     repeats: int = 5, seed: int = 0,
                     say: Callable[[str], None] | None = say_stderr) -> list[dict]:
    """Time GA generations (see the module docstring) for populations ``sizes``; ``say``
    hears of each population.

    Returns:
        One dict per P: ``P``, ``samples`` (N + 1), ``evaluated`` (individuals evaluated per
        generation), ``one_core`` and ``all_cores`` (``step_s``, ``evaluate_s``,
        ``evaluate_share``, ``samples_per_s``), ``all_over_1``, and ``breakdown_s`` (one core:
        seconds per generation in evaluate, clone, select, mate, mutate, archive_and_bookkeeping
        and other). Empty without numba (the numpy path would take minutes) or when the GA config
        is not found beside the package.
    """
    if not closed_form_kernels.numba_available() or not GA_CONFIG.exists():
        return []
    from search.config import MIN_BLEND_STEPS, ConfigError, load_config
    from search.config.build import build_problem
    rows = []
    for n_traj in sizes:
        overrides = [("algorithm.population", n_traj), ("task.steps", samples - 1)]
        try:
            config, _ = load_config(GA_CONFIG, overrides)
        except ConfigError:  # a coarse grid: raise the shortest blend to 10 of its steps
            config, _ = load_config(GA_CONFIG)
            low, high = config.family.blend_bounds
            shortest = MIN_BLEND_STEPS * config.task.duration / (samples - 1)
            overrides.append(("family.blend_bounds", [max(low, shortest), high]))
            try:
                config, _ = load_config(GA_CONFIG, overrides)
            except ConfigError as error:
                rows.append({"P": n_traj, "samples": samples, "skipped": error.message})
                continue
        problem = build_problem(config)
        _tell(say, f"bench: GA generations of {n_traj} individuals, one core and all cores, "
                   f"then where one core's time goes...")
        row: dict = {"P": n_traj, "samples": samples}
        for label, threads in (("one_core", 1), ("all_cores", None)):
            timing = _time_generations(dataclasses.replace(problem, threads=threads), config,
                                       repeats, seed)
            timing["samples_per_s"] = timing["evaluated"] * samples / timing["step_s"]
            row["evaluated"] = timing.pop("evaluated")
            row[label] = timing
        row["all_over_1"] = row["one_core"]["step_s"] / row["all_cores"]["step_s"]
        row["breakdown_s"] = _time_generations(dataclasses.replace(problem, threads=1), config,
                                               repeats, seed, breakdown=True)["breakdown_s"]
        rows.append(row)
    return rows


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
              "fused_all": f"fused, {threads} threads",
              "generate_fused_1": "numpy generation + fused, 1 thread",
              "knots_1": "knots kernel (generation inside), 1 thread",
              "knots_all": f"knots kernel (generation inside), {threads} threads",
              "dense_1": "exact states: dense family compiled, 1 thread (P x S nodes)",
              "dense_all": f"exact states: dense family compiled, {threads} threads (P x S "
                           "nodes)"}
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
        lines += ["", "| P | numpy generation (ms) | knots kernel 1 thread / (numpy generation "
                      "+ fused 1 thread) | knots all threads / 1 thread | knots max rel. diff. "
                      "from numpy | knots == fused, bit for bit |",
                  "|---:|---:|---:|---:|---:|---|"]
        for row in ratio_rows:
            lines.append(f"| {row['P']} | {row['generate_s'] * 1e3:.1f} | "
                         f"{row['knots_1_over_generate_fused_1']:.2f}x | "
                         f"{row['knots_all_over_1']:.2f}x | {row['knots_max_rel_diff']:.1e} | "
                         f"{'yes' if row['knots_equal_fused'] else 'NO'} |")
    dense_rows = [row for row in result["rows"] if "dense_1_over_fused_1" in row]
    if dense_rows:
        lines += ["", "Exact states: the dense family on its own quadrature, P genomes x S nodes "
                      "(end nodes included) a call; samples/s compared with the fused kernel's "
                      "on 1 thread (P x (N + 1) samples)", "",
                  "| P | samples | numpy path: ms | compiled, 1 thread: ms | samples/s | / fused "
                  f"1 thread | compiled, {threads} threads: ms | samples/s | / fused 1 thread "
                  "| compiled / numpy, 1 thread | max rel. diff. from numpy |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for row in dense_rows:
            lines.append(
                f"| {row['P']} | {row['dense_samples']} | {row['dense_numpy_s'] * 1e3:.1f} | "
                f"{row['dense_1_s'] * 1e3:.1f} | {row['dense_1_samples_per_s']:.3g} | "
                f"{row['dense_1_over_fused_1']:.2f}x | {row['dense_all_s'] * 1e3:.1f} | "
                f"{row['dense_all_samples_per_s']:.3g} | {row['dense_all_over_fused_1']:.2f}x | "
                f"{row['dense_1_over_numpy']:.1f}x | {row['dense_max_rel_diff']:.1e} |")
        lines += ["", "The same on a general arm (RNE: 3 links, vertical plane, payload)", "",
                  "| P | compiled, 1 thread: ms | samples/s | / fused 1 thread (closed form, "
                  f"paper's arm) | compiled, {threads} threads: ms | samples/s | max rel. diff. "
                  "from numpy |", "|---:|---:|---:|---:|---:|---:|---:|"]
        for row in dense_rows:
            lines.append(
                f"| {row['P']} | {row['dense_rne_1_s'] * 1e3:.1f} | "
                f"{row['dense_rne_1_samples_per_s']:.3g} | "
                f"{row['dense_rne_1_over_fused_1']:.2f}x | {row['dense_rne_all_s'] * 1e3:.1f} | "
                f"{row['dense_rne_all_samples_per_s']:.3g} | "
                f"{row['dense_rne_max_rel_diff']:.1e} |")
    if dense_rows:
        lines += ["", "The via-spline family (spline) likewise, on the paper's arm: its quadrature "
                      "(cuts at ramps and via crossings, genome by genome) inside the kernel too",
                  "", "| P | samples | numpy path: ms | compiled, 1 thread: ms | samples/s | / fused "
                  f"1 thread | compiled, {threads} threads: ms | samples/s | compiled / numpy, 1 "
                  "thread | max rel. diff. from numpy |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for row in dense_rows:
            lines.append(
                f"| {row['P']} | {row['via_samples']} | {row['via_numpy_s'] * 1e3:.1f} | "
                f"{row['via_1_s'] * 1e3:.1f} | {row['via_1_samples_per_s']:.3g} | "
                f"{row['via_1_over_fused_1']:.2f}x | {row['via_all_s'] * 1e3:.1f} | "
                f"{row['via_all_samples_per_s']:.3g} | {row['via_1_over_numpy']:.1f}x | "
                f"{row['via_max_rel_diff']:.1e} |")
        lines += ["", "The via-spline family on the general arm (RNE: 3 links, vertical plane, "
                      "payload)", "", "| P | compiled, 1 thread: ms | samples/s | / fused 1 thread "
                      "(closed form, paper's arm) | max rel. diff. from numpy |",
                  "|---:|---:|---:|---:|---:|"]
        for row in dense_rows:
            lines.append(
                f"| {row['P']} | {row['via_rne_1_s'] * 1e3:.1f} | "
                f"{row['via_rne_1_samples_per_s']:.3g} | {row['via_rne_1_over_fused_1']:.2f}x | "
                f"{row['via_rne_max_rel_diff']:.1e} |")
    cpu_rows = [row for row in result["rows"] if "via_rne_1_cpu_over_fused_1" in row]
    if cpu_rows:
        lines += ["", "The exact-state paths by CPU time on one thread (the least of "
                      f"{3 * result['repeats']} calls each, taking turns: what a call costs on "
                      "one core, however loaded the machine), samples/s over the fused kernel's "
                      "likewise", "",
                  "| P | fused 1 thread: ms | dense | dense, general arm | via-spline | "
                  "via-spline, general arm |", "|---:|---:|---:|---:|---:|---:|"]
        for row in cpu_rows:
            lines.append(f"| {row['P']} | {row['fused_1_cpu_s'] * 1e3:.1f} | " + " | ".join(
                f"{row[f'{name}_1_cpu_s'] * 1e3:.1f} ms, {row[f'{name}_1_cpu_over_fused_1']:.2f}x"
                for name in ("dense", "dense_rne", "via", "via_rne")) + " |")
    ga_rows = result.get("ga") or []
    timed = [row for row in ga_rows if "skipped" not in row]
    if ga_rows:
        lines += ["", f"GA generation (GeneticAlgorithm.step() of {GA_CONFIG.name}, population P, "
                      f"N + 1 = {result['samples']}; share = time in Problem.evaluate, i.e. "
                      "trajectory generation + evaluation; samples/s = individuals evaluated x "
                      "(N + 1) / generation time)", "",
                  "| P | evaluated | ms, 1 core | share, 1 core | samples/s, 1 core "
                  f"| ms, {threads} threads | share, {threads} threads | samples/s, {threads} "
                  "threads | all / 1 |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for row in ga_rows:
            if "skipped" in row:
                lines.append(f"| {row['P']} | skipped: {row['skipped']} | | | | | | | |")
                continue
            one, every = row["one_core"], row["all_cores"]
            lines.append(f"| {row['P']} | {row['evaluated']:g} | {one['step_s'] * 1e3:.1f} | "
                         f"{one['evaluate_share']:.0%} | {one['samples_per_s']:.3g} | "
                         f"{every['step_s'] * 1e3:.1f} | {every['evaluate_share']:.0%} | "
                         f"{every['samples_per_s']:.3g} | {row['all_over_1']:.2f}x |")
    if timed:
        parts = list(timed[0]["breakdown_s"])
        lines += ["", "Where a 1-core GA generation goes (ms; instrumented pass, so the total "
                      "is a little above the table's)", "",
                  "| P | " + " | ".join(parts) + " |", "|---:|" + "---:|" * len(parts)]
        for row in timed:
            lines.append(f"| {row['P']} | " + " | ".join(
                f"{row['breakdown_s'][part] * 1e3:.2f}" for part in parts) + " |")
    if result.get("rne"):
        lines += ["", format_rne_benchmark(result["rne"])]
    if result.get("spatial"):
        lines += ["", format_spatial_benchmark(result["spatial"])]
    if result.get("extra_timings"):
        lines += ["", "| extra timing | time (s) |", "|---|---:|"]
        lines += [f"| {name} | {seconds:.4g} |"
                  for name, seconds in result["extra_timings"].items()]
    return "\n".join(lines) + "\n"


def run_large(count: int = 100_000, samples: int = 2001, seed: int = 0,
              say: Callable[[str], None] | None = say_stderr) -> dict:
    """Evaluate ``count`` random genomes of the GA config in one ``Problem.evaluate`` call
    (announced through ``say``).

    Returns:
        ``count``, ``samples``, ``seconds`` and ``peak_rss_mb``: this process's peak resident
        memory (``getrusage``) afterwards, which bounds the call's own.
    """
    import resource

    from search.config import load_config
    from search.config.build import build_problem
    shortest = max(0.1, 10 * 20.0 / (samples - 1))  # the 10-step blend minimum on this grid
    config, _ = load_config(GA_CONFIG, [("task.steps", samples - 1),
                                        ("family.blend_bounds", [shortest, 10.0])])
    problem = build_problem(config)
    low, high = problem.bounds()
    genomes = np.random.default_rng(seed).uniform(low, high, size=(count, low.size))
    problem.evaluate(genomes[:2])  # compile or load the kernels first
    _tell(say, f"bench: {count} trajectories x {samples} samples in one Problem.evaluate...")
    began = time.perf_counter()
    problem.evaluate(genomes)
    seconds = time.perf_counter() - began
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"count": count, "samples": samples, "seconds": seconds,
            "peak_rss_mb": peak_kb / 1024}
