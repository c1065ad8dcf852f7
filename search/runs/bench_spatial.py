"""Timings of the spatial kernel against pinocchio (``search bench``'s spatial table).

The compiled recursive Newton-Euler of a spatial arm (:mod:`search.dynamics.spatial_kernels`)
and pinocchio's ``rneaInParallel`` on one thread, on the same arm (the 6-joint UR5 of
``configs/robots/ur5.urdf``, with gravity) and the same states: B random (q, qd, qdd), laid out
for pinocchio as (J, B) Fortran arrays and for the kernel as (P, S, J) with P x S = B. Timed:
pinocchio's torques; the kernel's torques alone (:func:`~search.dynamics.spatial_kernels.
torques_fused`); the kernel's torques with the work and peak measures of exact states at
quadrature nodes (:func:`~search.dynamics.spatial_kernels.evaluate_states_rne_fused`, what the
exact-state families call). Medians of alternating calls after a warm-up
(:func:`search.runs.bench_rne.median_times_alternating`), in ns per sample.

Also reported: the time of the first call in this process (compiling the arm's kernel, or
loading it from numba's on-disk cache when an earlier process compiled it: ``cache_hits``), and
the largest relative difference of the kernel's torques from pinocchio's.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from search.runs.bench_rne import median_times_alternating

#: The arm of the benchmark, in the checkout's configs/ beside the package.
UR5_URDF = Path(__file__).resolve().parents[2] / "configs" / "robots" / "ur5.urdf"

#: States per timed call: enough for pinocchio's loop to dominate its call overhead.
MAX_SAMPLES = 200_000


def benchmark_spatial(n_samples: int = MAX_SAMPLES, repeats: int = 5, seed: int = 0,
                      path: Path = UR5_URDF, trajectories: int = 100) -> dict:
    """Time the spatial kernel against pinocchio's ``rneaInParallel`` on one thread.

    Args:
        n_samples: B, the states per call (rounded down to a multiple of ``trajectories``).
        repeats: timed calls per figure (medians), after one warm-up call each.
        seed: seed of the states.
        path: the URDF file (its tip link ``tool0``, as configs/ur5_front.yaml's).
        trajectories: P, the kernel's batch (S = B / P nodes each).

    Returns:
        A JSON-serialisable dict: ``skipped`` (one line) when pinocchio or numba is missing;
        else ``arm``, ``J``, ``samples`` (B), ``P``, ``repeats``, ``first_call_s`` and
        ``cache_hits`` (the kernel's first call: compilation or the on-disk cache),
        ``pinocchio_ns``, ``torques_ns``, ``states_ns`` (per sample), the ratios
        ``pinocchio_over_torques`` and ``pinocchio_over_states`` (how many times faster the
        kernel is), and ``max_rel_diff`` of the kernel's torques from pinocchio's.
    """
    try:
        import pinocchio as pin
    except ImportError:
        return {"skipped": "pinocchio is not installed (pip install -e '.[urdf]')"}
    from search.dynamics import closed_form_kernels, spatial_kernels
    from search.dynamics.urdf import load_urdf

    if not closed_form_kernels.numba_available():
        return {"skipped": "numba is not installed"}
    arm = load_urdf(path, tip_link="tool0")
    model = pin.buildModelFromUrdf(str(path))
    n_joints = arm.n_joints
    per_trajectory = max(1, n_samples // trajectories)
    n_samples = per_trajectory * trajectories
    rng = np.random.default_rng(seed)
    shape = (trajectories, per_trajectory, n_joints)
    q = rng.uniform(-np.pi, np.pi, shape)
    qd = rng.normal(0.0, 1.0, shape)
    qdd = rng.normal(0.0, 3.0, shape)
    weights = np.full(per_trajectory, 1e-3)
    # pinocchio's layout: (J, B), column-major (the transposes of the C-ordered (B, J) views)
    q_pin, qd_pin, qdd_pin = (x.reshape(n_samples, n_joints).T for x in (q, qd, qdd))
    tau = np.zeros((model.nv, n_samples), order="F")
    pool = pin.ModelPool(model, 1)

    began = time.perf_counter()
    spatial_kernels.evaluate_states_rne_fused(q[:1, :2], qd[:1, :2], qdd[:1, :2], weights[:2],
                                              arm, threads=1)
    first_call = time.perf_counter() - began
    kernel = spatial_kernels.compiled(arm).walk
    cache_hits = int(sum(kernel.stats.cache_hits.values()))

    calls = {
        "pinocchio": lambda: pin.rneaInParallel(1, pool, q_pin, qd_pin, qdd_pin, tau),
        "torques": lambda: spatial_kernels.torques_fused(q, qd, qdd, arm, threads=1),
        "states": lambda: spatial_kernels.evaluate_states_rne_fused(q, qd, qdd, weights, arm,
                                                                   threads=1),
    }
    seconds = median_times_alternating(calls, repeats)
    torques = spatial_kernels.torques_fused(q, qd, qdd, arm, threads=1)
    difference = float(np.abs(torques.reshape(n_samples, n_joints).T - tau).max()
                       / np.abs(tau).max())
    ns = {name: value / n_samples * 1e9 for name, value in seconds.items()}
    return {"arm": arm.name, "J": n_joints, "samples": n_samples, "P": trajectories,
            "repeats": repeats, "first_call_s": first_call, "cache_hits": cache_hits,
            "pinocchio_ns": ns["pinocchio"], "torques_ns": ns["torques"],
            "states_ns": ns["states"],
            "pinocchio_over_torques": ns["pinocchio"] / ns["torques"],
            "pinocchio_over_states": ns["pinocchio"] / ns["states"],
            "max_rel_diff": difference}


def format_spatial_benchmark(result: dict) -> str:
    """The result of :func:`benchmark_spatial` as a Markdown table (or its one-line skip)."""
    if "skipped" in result:
        return f"Spatial kernel against pinocchio: skipped ({result['skipped']})"
    first = ("loaded from numba's on-disk cache" if result["cache_hits"] else "compiled")
    lines = [f"Spatial kernel against pinocchio's rneaInParallel, one thread: {result['arm']} "
             f"(J = {result['J']}, gravity), the same {result['samples']} random states "
             f"(kernel: P = {result['P']}), medians of {result['repeats']} alternating calls; "
             f"the kernel's first call {result['first_call_s']:.2f} s ({first})", "",
             "| path | ns/sample | pinocchio / it |", "|---|---:|---:|",
             f"| pinocchio rneaInParallel (torques) | {result['pinocchio_ns']:.1f} | 1 |",
             f"| spatial kernel, torques | {result['torques_ns']:.1f} | "
             f"{result['pinocchio_over_torques']:.1f} |",
             f"| spatial kernel, torques + work + peak (exact states) | "
             f"{result['states_ns']:.1f} | {result['pinocchio_over_states']:.1f} |", "",
             f"max rel. diff. of the kernel's torques from pinocchio's: "
             f"{result['max_rel_diff']:.1e}"]
    return "\n".join(lines)
