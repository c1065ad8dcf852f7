"""The via-point spline family (:class:`ViaSpline`, ``spline``), and the splines, time laws and
quadrature helpers it shares with the dense family (:mod:`search.trajectories.dense`).

Both analytic families (``search.trajectories.protocol.AnalyticFamily``) give exact angles,
velocities and accelerations at any time (``states``), start and end at rest at the task's
postures exactly, and come with their own quadrature rule (``quadrature``): a composite
Gauss-Legendre rule cut at every breakpoint of the trajectory
(:func:`search.dynamics.quadrature.gauss_legendre`). Their objective (``evaluate``) is therefore
the work integral itself, resolved inside every phase however short, not a sum over a time grid
that a sharp push could slip between.

Why two families. A low-work motion on a long manoeuvre is a short push, a torque-free coast
along a geodesic of the inertia metric, and a short stop. The coast needs a smooth path; the
push and the stop need each joint to have its own timing (a shared time law pushes every joint
along the path tangent at once, and some joint then brakes while the others push). The spline
here is a cubic spline path through K via points, followed by each joint with its own time law:
a speed profile that ramps up over a searched duration with a searched shape, cruises, and ramps
down (a trapezoid when the shape genes are 1). The dense family makes every joint a cubic spline
in time through many knots crowded towards t = 0 and t = T, where the pushes happen.

Gene bounds scale with the task, never with a joint's own displacement (which starves joints
that move little): via angles may swing ``swing`` times the largest joint displacement D away
from the straight line, knot accelerations may change a joint's velocity by a multiple of D / T,
and durations are fractions of T with a floor of a few time steps of the task's grid (the
shortest feature a family can make, so that grid-based cross-checks resolve it too). Genomes
are (P, D) arrays in the gene order of ``gene_names``; angles in rad, durations in s.

What each family gives, with shapes and units: :mod:`search.trajectories.protocol`.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from search.dynamics import rne_kernels, spatial_kernels
from search.dynamics.arm import Arm
from search.dynamics.closed_form_kernels import numba_available, read_only, run_kernel
from search.dynamics.evaluation import Evaluation
from search.dynamics.quadrature import (CHUNK_SAMPLES, evaluate_states, gauss_legendre,
                                        reference_rule)
from search.dynamics.spatial import SpatialArm
from search.dynamics.task import Task

# --------------------------------------------------------------------------------------------
# Cubic splines, batched
# --------------------------------------------------------------------------------------------


def curvature_map(knots: np.ndarray, ends: str) -> np.ndarray:
    """The matrix M with m = M y: second derivatives of the cubic spline through values y.

    Args:
        knots: increasing knot abscissae, shape (K + 1,), K >= 1.
        ends: "clamped" (first derivative zero at both ends), "natural" (second derivative
            zero at both ends) or "not-a-knot" (third derivative continuous at the second and
            the last-but-one knot, so a cubic is its own spline; needs K >= 3).

    Returns:
        M, shape (K + 1, K + 1), in 1/unit(knots)^2.
    """
    h = np.diff(knots)
    n = knots.size
    lhs = np.zeros((n, n))
    rhs = np.zeros((n, n))  # rhs @ y is the right-hand side
    for k in range(1, n - 1):  # continuity of the first derivative at interior knots
        lhs[k, k - 1:k + 2] = h[k - 1] / 6, (h[k - 1] + h[k]) / 3, h[k] / 6
        rhs[k, k - 1:k + 2] = 1 / h[k - 1], -1 / h[k - 1] - 1 / h[k], 1 / h[k]
    if ends == "clamped":  # f'(x_0) = 0 and f'(x_K) = 0
        lhs[0, :2] = h[0] / 3, h[0] / 6
        rhs[0, :2] = -1 / h[0], 1 / h[0]
        lhs[-1, -2:] = h[-1] / 6, h[-1] / 3
        rhs[-1, -2:] = 1 / h[-1], -1 / h[-1]
    elif ends == "natural":
        lhs[0, 0] = lhs[-1, -1] = 1.0
    elif ends == "not-a-knot":  # third derivative continuous at the second and last-but-one knot
        if n < 4:
            raise ValueError("a not-a-knot spline needs at least 4 knots")
        lhs[0, :3] = h[1], -(h[0] + h[1]), h[0]
        lhs[-1, -3:] = h[-1], -(h[-2] + h[-1]), h[-2]
    else:
        raise ValueError(f"unknown spline end condition {ends!r}")
    return np.linalg.solve(lhs, rhs)


@functools.lru_cache(maxsize=32)
def _shared_curvature_map(knots: tuple[float, ...], ends: str) -> np.ndarray:
    """:func:`curvature_map` of the knots, computed once per (knots, ends), read-only."""
    return read_only(curvature_map(np.array(knots), ends))


def _piece_weights(knots: np.ndarray, x: np.ndarray):
    """Where each x falls among the knots, and the weights of the cubic-spline formula there.

    f(x) = cA y_k + cB y_k+1 + cmA m_k + cmB m_k+1 on piece k = ``index`` (x outside the knots
    uses the end pieces' cubics), and likewise for f' and f''.

    Returns:
        (index, value, slope, curvature): index of shape x.shape; each of the last three a
        4-tuple (for y_k, y_k+1, m_k, m_k+1) of arrays of shape x.shape.
    """
    index = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, knots.size - 2)
    h = knots[index + 1] - knots[index]
    a = (knots[index + 1] - x) / h
    b = 1.0 - a
    value = (a, b, (a**3 - a) * h**2 / 6, (b**3 - b) * h**2 / 6)
    slope = (-1 / h, 1 / h, -(3 * a**2 - 1) * h / 6, (3 * b**2 - 1) * h / 6)
    zero = np.zeros_like(a)
    curvature = (zero, zero, a, b)
    return index, value, slope, curvature


def spline_eval(knots: np.ndarray, values: np.ndarray, x: np.ndarray, ends: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic splines through (knots, values), each evaluated at its own points.

    Args:
        knots: increasing knot abscissae, shape (K + 1,), shared by all splines.
        values: knot values, shape (P, K + 1, J): P x J splines.
        x: evaluation points, shape (P, S, J) (spline (p, j) at x[p, :, j]).
        ends: end condition, see :func:`curvature_map`.

    Returns:
        (f, f', f''), each of shape (P, S, J), derivatives with respect to x.
    """
    curvature = np.einsum("kl,plj->pkj", _shared_curvature_map(tuple(knots), ends), values)
    index, *terms = _piece_weights(knots, x)
    gathered = (np.take_along_axis(values, index, axis=1),
                np.take_along_axis(values, index + 1, axis=1),
                np.take_along_axis(curvature, index, axis=1),
                np.take_along_axis(curvature, index + 1, axis=1))
    return tuple(sum(c * g for c, g in zip(term, gathered)) for term in terms)


# --------------------------------------------------------------------------------------------
# Per-joint time laws
# --------------------------------------------------------------------------------------------


def _ramp(x: np.ndarray, start_slope: np.ndarray, end_slope: np.ndarray):
    """The normalised speed ramp phi (cubic Hermite, phi(0) = 0, phi(1) = 1), its integral, slope.

    phi(x) = (3x^2 - 2x^3) + alpha (x^3 - 2x^2 + x) + beta (x^3 - x^2), alpha = phi'(0) and
    beta = phi'(1): alpha = beta = 1 is the linear ramp of a trapezoidal speed profile, alpha =
    2, beta = 0 a push that is strongest at once and fades smoothly, alpha < 0 a start that first
    moves backwards.

    Returns:
        (integral_0^x phi, phi(x), phi'(x)), each of the broadcast shape.
    """
    # phi = c1 x + c2 x^2 + c3 x^3 in Horner form (the Hermite basis expanded)
    c1, c2, c3 = start_slope, 3 - 2 * start_slope - end_slope, start_slope + end_slope - 2
    phi = x * (c1 + x * (c2 + x * c3))
    integral = x * x * (c1 / 2 + x * (c2 / 3 + x * (c3 / 4)))
    dphi = c1 + x * (2 * c2 + x * (3 * c3))
    return integral, phi, dphi


def _ramp_area(start_slope: np.ndarray, end_slope: np.ndarray) -> np.ndarray:
    """integral_0^1 phi = 1/2 + (alpha - beta) / 12 (see :func:`_ramp`)."""
    return 0.5 + (start_slope - end_slope) / 12


def time_law(t: np.ndarray, duration: float, accel: np.ndarray, decel: np.ndarray,
             accel_shape: np.ndarray, decel_shape: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-joint progress s_i(t) from 0 at rest to 1 at rest: ramp up, cruise, ramp down.

    s_i' = v_i phi(t / a_i) on [0, a_i], v_i on [a_i, T - d_i], v_i phi((T - t) / d_i) on
    [T - d_i, T], with the ramp phi of :func:`_ramp`; the cruise speed v_i makes s_i(T) = 1.

    Args:
        t: times in s, shape (S,) or (P, S).
        duration: T in s.
        accel, decel: ramp durations a_i, d_i in s, shape (P, J), a_i + d_i < T.
        accel_shape, decel_shape: (alpha, beta) of each ramp, shape (P, J, 2); the decel ramp is
            the mirror image in time of a ramp with these shape genes.

    Returns:
        (s, s', s''), each of shape (P, S, J), in 1, 1/s, 1/s^2.
    """
    t = np.asarray(t, dtype=float)
    t = (t[None] if t.ndim == 1 else t)[:, :, None]
    a, d = accel[:, None, :], decel[:, None, :]
    sa = [accel_shape[:, None, :, k] for k in (0, 1)]
    sd = [decel_shape[:, None, :, k] for k in (0, 1)]
    area_a, area_d = _ramp_area(*sa), _ramp_area(*sd)
    speed = 1.0 / (duration - a * (1 - area_a) - d * (1 - area_d))
    ia, pa, dpa = _ramp(np.clip(t / a, 0.0, 1.0), *sa)
    idd, pd, dpd = _ramp(np.clip((duration - t) / d, 0.0, 1.0), *sd)
    in_accel, in_decel = t < a, t > duration - d
    s = np.where(in_accel, speed * a * ia,
                 np.where(in_decel, 1.0 - speed * d * idd, speed * (a * area_a + t - a)))
    ds = speed * np.where(in_accel, pa, np.where(in_decel, pd, 1.0))
    dds = speed * np.where(in_accel, dpa / a, np.where(in_decel, -dpd / d, 0.0))
    return s, ds, dds


# --------------------------------------------------------------------------------------------
# Shared helpers
# --------------------------------------------------------------------------------------------


def swing_scale(task: Task) -> float:
    """The angle scale of the bounds: the largest joint displacement in rad."""
    scale = float(np.abs(task.displacement).max())
    if scale == 0.0:
        raise ValueError("the task does not move any joint; there is nothing to search")
    return scale


def _line(task: Task, fractions: np.ndarray) -> np.ndarray:
    """Postures on the straight line at the given fractions of the way, shape (..., J)."""
    return np.asarray(task.start) + np.asarray(fractions)[..., None] * task.displacement


def path_points(path: np.ndarray | None, task: Task, fractions: np.ndarray) -> np.ndarray:
    """Postures at the given fractions along a sampled path (or the straight line), (K, J).

    Args:
        path: postures in rad, shape (M, J), at equally spaced values of the path's parameter
            from the start to the end posture, traversed at constant parameter speed (such as a
            geodesic sampled at equal times); None for the straight line.
    """
    if path is None:
        return _line(task, fractions)
    path = np.asarray(path, dtype=float)
    grid = np.linspace(0.0, 1.0, path.shape[0])
    return np.stack([np.interp(fractions, grid, path[:, i]) for i in range(path.shape[1])],
                    axis=-1)


def evaluate_chunked(family, genomes: np.ndarray, task: Task, robot: Arm) -> Evaluation:
    """Work and peaks of genomes on the family's own quadrature, chunked over genomes."""
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    n_nodes = family.quadrature(genomes[:1], task)[0].shape[-1]  # the same for every genome
    step = max(1, CHUNK_SAMPLES // n_nodes)
    works, peaks = [], []
    for start in range(0, genomes.shape[0], step):
        block = genomes[start:start + step]
        times, weights = family.quadrature(block, task)
        evaluation = evaluate_states(*family.states(block, times, task), weights, robot)
        works.append(evaluation.work)
        peaks.append(evaluation.peak_torque)
    return Evaluation(work=np.concatenate(works), peak_torque=np.concatenate(peaks))


def evaluate_on_grid(family, genomes: np.ndarray, task: Task, robot: Arm,
                     factor: int = 10) -> Evaluation:
    """Work and peaks on a uniform grid ``factor`` times finer than the task's (trapezoid rule).

    The independent check of a family's own quadrature: exact states, a plain grid.

    Args:
        family: a family of this module.
        genomes: shape (P, D).
        task: the task; its grid is refined ``factor`` times.
        robot: the arm.
        factor: refinement of the task's grid.

    Returns:
        An :class:`~search.dynamics.inverse.Evaluation`, arrays of shape (P, J).
    """
    fine = task.refined(factor)
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    step = max(1, CHUNK_SAMPLES // (fine.steps + 1))
    works, peaks = [], []
    for start in range(0, genomes.shape[0], step):
        states = family.states(genomes[start:start + step], fine.times, task)
        evaluation = evaluate_states(*states, fine.dt, robot)
        works.append(evaluation.work)
        peaks.append(evaluation.peak_torque)
    return Evaluation(work=np.concatenate(works), peak_torque=np.concatenate(peaks))


# --------------------------------------------------------------------------------------------
# The families
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ViaSpline:
    """A cubic spline path through K via points, each joint on its own ramp-cruise-ramp time law.

    Joint i follows q_i(t) = c_i(s_i(t)): c_i is the cubic spline (``path_ends``: not-a-knot by
    default, so a smooth path's curvature at the ends is kept) through the start angle, the K via
    angles at equally spaced values u_k of the path parameter u in (0, 1), and the end angle;
    s_i is the time law of :func:`time_law`: ramp up over a_i, cruise, ramp down over d_i. With
    equal time genes for all joints the motion follows the spline path; different ramps let the
    joints start and stop in sequence, and a ramp shape alpha < 0 lets a joint first move
    against its path (a kick that sets up the others' push).

    Gene layout (length (K + 6) J, as ``gene_names``):

    * K x J via angles in rad, via-major (via 1: joints 1..J, via 2: ...); bounds: the straight
      line at u_k, plus or minus ``swing`` times the largest joint displacement;
    * J ramp-up durations a_i, then J ramp-down durations d_i, in s; bounds
      [``min_phase_steps`` dt, ``max_phase_fraction`` T];
    * J ramp-up alphas, J ramp-up betas, J ramp-down alphas, J ramp-down betas (the ramp shape
      of :func:`_ramp`; alpha = beta = 1 is a trapezoidal speed profile); bounds
      ``shape_bounds``.

    The shortest ramp, ``min_phase_steps`` steps of the task's grid, is the shortest feature of
    a motion: the family's own quadrature resolves any ramp, and this floor keeps the motions
    also resolvable by grid-based cross-checks (forward differences on the task's grid).

    Attributes:
        via_points: K (at least 2 for a not-a-knot path).
        swing: half-width of the via bounds, in units of the largest joint displacement.
        min_phase_steps: the shortest ramp, in time steps of the task's grid.
        max_phase_fraction: the longest ramp, as a fraction of T (below 1/2).
        shape_bounds: (low, high) of the ramp shape genes; high - low <= 6 keeps every ramp's
            area in [0, 1], so the cruise speed stays finite.
        quadrature_pieces: equal pieces of [0, T] for the quadrature, ...
        ramp_pieces: ... and equal pieces of every ramp (both cut at every ramp end).
        quadrature_order: Gauss-Legendre nodes per piece.
        path_ends: end condition of the path splines, "not-a-knot" or "natural".
    """

    via_points: int = 6
    swing: float = 1.0
    min_phase_steps: int = 10
    max_phase_fraction: float = 0.45
    shape_bounds: tuple[float, float] = (-3.0, 3.0)
    quadrature_pieces: int = 16
    ramp_pieces: int = 4
    quadrature_order: int = 6
    path_ends: str = "not-a-knot"
    name: str = field(default="spline", compare=False)

    def __post_init__(self) -> None:
        if self.path_ends not in ("not-a-knot", "natural"):
            raise ValueError("path_ends must be 'not-a-knot' or 'natural'")
        if self.via_points < (2 if self.path_ends == "not-a-knot" else 1):
            raise ValueError("via_points must be at least 2 (1 for a natural spline)")
        if not 0 < self.max_phase_fraction < 0.5:
            raise ValueError("max_phase_fraction must lie in (0, 1/2)")
        low, high = self.shape_bounds
        # The ramp's area 1/2 + (alpha - beta)/12 must stay in [0, 1] so the cruise speed is
        # finite for every pair of ramps shorter than T/2.
        if not low <= high or high - low > 6:
            raise ValueError("shape_bounds must satisfy low <= high <= low + 6")

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""
        return (self.via_points + 6) * n_joints

    def gene_names(self, n_joints: int) -> list[str]:
        names = [f"via{k + 1}_theta{i + 1}" for k in range(self.via_points)
                 for i in range(n_joints)]
        for what in ("accel_duration", "decel_duration"):
            names += [f"{what}_theta{i + 1}" for i in range(n_joints)]
        for what in ("accel_alpha", "accel_beta", "decel_alpha", "decel_beta"):
            names += [f"{what}_theta{i + 1}" for i in range(n_joints)]
        return names

    def via_parameters(self) -> np.ndarray:
        """Path parameters u_k of the via points, shape (K,)."""
        return np.arange(1, self.via_points + 1) / (self.via_points + 1)

    def bounds(self, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each of shape (D,), from the task's postures and T."""
        n_joints = task.n_joints
        centre = _line(task, self.via_parameters()).ravel()
        half = self.swing * swing_scale(task)
        shortest = self.min_phase_steps * task.dt
        longest = self.max_phase_fraction * task.duration
        if shortest >= longest:
            raise ValueError(f"the task's grid is too coarse: {self.min_phase_steps} steps of "
                             f"{task.dt} s exceed {self.max_phase_fraction} T")
        low = np.concatenate([centre - half, np.full(2 * n_joints, shortest),
                              np.full(4 * n_joints, self.shape_bounds[0])])
        high = np.concatenate([centre + half, np.full(2 * n_joints, longest),
                               np.full(4 * n_joints, self.shape_bounds[1])])
        return low, high

    def initial_genome(self, task: Task, path: np.ndarray | None = None) -> np.ndarray:
        """Via points on the straight line (or on ``path``), linear ramps of T/20, shape (D,).

        Args:
            task: the task.
            path: optional postures (M, J) in rad along a path from start to end, at equally
                spaced values of its parameter and traversed at constant parameter speed (e.g.
                a geodesic sampled at equal times); via k is taken at parameter u_k.
        """
        low, high = self.bounds(task)
        n_joints = task.n_joints
        via = path_points(path, task, self.via_parameters()).ravel()
        ramps = np.full(2 * n_joints, task.duration / 20)
        shapes = np.ones(4 * n_joints)
        return np.clip(np.concatenate([via, ramps, shapes]), low, high)

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """Named parameters of a batch of genomes (P, D).

        Returns:
            ``via_parameters`` (K,) path parameters u_k; ``via_angles`` (P, K, J) rad;
            ``accel_duration`` and ``decel_duration`` (P, J) s; ``accel_shape`` and
            ``decel_shape`` (P, J, 2) as (alpha, beta); ``cruise_speed`` (P, J) in 1/s, the
            rate of the path parameter while cruising.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        n_traj, n_joints = genomes.shape[0], task.n_joints
        n_via = self.via_points * n_joints
        timing = genomes[:, n_via:n_via + 2 * n_joints].reshape(n_traj, 2, n_joints)
        shapes = genomes[:, n_via + 2 * n_joints:].reshape(n_traj, 4, n_joints)
        accel_shape = np.stack([shapes[:, 0], shapes[:, 1]], axis=-1)
        decel_shape = np.stack([shapes[:, 2], shapes[:, 3]], axis=-1)
        accel, decel = timing[:, 0], timing[:, 1]
        cruise = 1.0 / (task.duration - accel * (1 - _ramp_area(shapes[:, 0], shapes[:, 1]))
                        - decel * (1 - _ramp_area(shapes[:, 2], shapes[:, 3])))
        return {
            "via_parameters": self.via_parameters(),
            "via_angles": genomes[:, :n_via].reshape(n_traj, self.via_points, n_joints),
            "accel_duration": accel, "decel_duration": decel,
            "accel_shape": accel_shape, "decel_shape": decel_shape,
            "cruise_speed": cruise,
        }

    def states(self, genomes: np.ndarray, times: np.ndarray, task: Task
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact angles, velocities and accelerations of a batch of genomes.

        Args:
            genomes: shape (P, D).
            times: sample times in s within [0, T], shape (S,) or (P, S).
            task: the task.

        Returns:
            (q, qd, qdd), each of shape (P, S, J), in rad, rad/s, rad/s^2.
        """
        p = self.decode(genomes, task)
        n_traj = p["via_angles"].shape[0]
        ends = np.broadcast_to(np.asarray(task.start), (n_traj, 1, task.n_joints))
        finals = np.broadcast_to(np.asarray(task.end), (n_traj, 1, task.n_joints))
        values = np.concatenate([ends, p["via_angles"], finals], axis=1)
        knots = np.concatenate([[0.0], self.via_parameters(), [1.0]])
        s, ds, dds = time_law(times, task.duration, p["accel_duration"], p["decel_duration"],
                              p["accel_shape"], p["decel_shape"])
        c, dc, ddc = spline_eval(knots, values, s, self.path_ends)
        return c, dc * ds, ddc * ds**2 + dc * dds

    def knot_crossings(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """When each joint passes each via point: the first t with s_i(t) = u_k, shape (P, K J).

        There the path's third derivative jumps, so the torque has a corner; a peak on a corner
        between two nodes would go unseen. Found on a grid of 8 ``quadrature_pieces`` cells by
        linear interpolation of s_i in the first cell that brackets u_k (s_i is smooth, so the
        time is off by about s''/s' dt^2/8, a few 1e-4 s); 0 where s_i never reaches u_k.
        """
        p = self.decode(genomes, task)
        grid = np.linspace(0.0, task.duration, 8 * self.quadrature_pieces + 1)
        s = time_law(grid, task.duration, p["accel_duration"], p["decel_duration"],
                     p["accel_shape"], p["decel_shape"])[0]                   # (P, G + 1, J)
        gap = s[:, :, None, :] - self.via_parameters()[None, None, :, None]   # (P, G + 1, K, J)
        brackets = (gap[:, :-1] <= 0) & (gap[:, 1:] > 0)
        first = np.argmax(brackets, axis=1)                                    # (P, K, J)
        before = np.take_along_axis(gap, first[:, None], axis=1)[:, 0]
        after = np.take_along_axis(gap, first[:, None] + 1, axis=1)[:, 0]
        step = grid[1] - grid[0]
        crossing = grid[first] + step * before / (before - after)
        return np.where(brackets.any(axis=1), crossing, 0.0).reshape(crossing.shape[0], -1)

    def quadrature(self, genomes: np.ndarray, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Nodes and weights of each genome's work integral, each of shape (P, S).

        The time axis is cut into ``quadrature_pieces`` equal pieces, every joint's ramps into
        ``ramp_pieces`` equal pieces (ramp ends are where accelerations may jump; inside a
        short ramp a joint's power may change sign, a kink the subdivision keeps local), and at
        every via crossing (:meth:`knot_crossings`); each piece gets ``quadrature_order``
        Gauss-Legendre nodes and end nodes (:func:`search.dynamics.quadrature.gauss_legendre`).
        """
        p = self.decode(genomes, task)
        n_traj = p["accel_duration"].shape[0]
        grid = np.broadcast_to(np.linspace(0.0, task.duration, self.quadrature_pieces + 1),
                               (n_traj, self.quadrature_pieces + 1))
        fractions = np.arange(1, self.ramp_pieces + 1) / self.ramp_pieces
        ups = (p["accel_duration"][:, :, None] * fractions).reshape(n_traj, -1)
        downs = task.duration - (p["decel_duration"][:, :, None] * fractions).reshape(n_traj, -1)
        cuts = np.concatenate([grid, ups, downs, self.knot_crossings(genomes, task)], axis=1)
        return gauss_legendre(np.sort(np.clip(cuts, 0.0, task.duration), axis=1),
                              self.quadrature_order)

    def evaluate(self, genomes: np.ndarray, task: Task, robot: Arm,
                 threads: int | None = None) -> Evaluation:
        """Work (P, J) in J and peak torques (P, J) in Nm on the family's own quadrature.

        With numba, the quadrature's nodes and the states are generated inside a compiled
        kernel that also computes the torques and the measures (:func:`evaluate_via`). Without
        numba, :meth:`states` and
        :func:`search.dynamics.quadrature.evaluate_states`, the reference (the two agree to
        ~1e-13 relative). ``threads``: numba threads (None: numba's default); the results do
        not depend on it.
        """
        if not numba_available():
            return evaluate_chunked(self, genomes, task, robot)
        return evaluate_via(self, genomes, task, robot, threads=threads)

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles on the task's grid, shape (P, N + 1, J), for the grid evaluators."""
        return self.states(genomes, task.times, task)[0]


# --------------------------------------------------------------------------------------------
# The via-point spline's quadrature and states generated inside the kernel
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ViaPlan:
    """What the evaluation of any genome of a via-spline family on a task shares: built once.

    Arrays are read-only; K via points, Q = ``quadrature_pieces``, R = ``ramp_pieces``.

    Attributes:
        knots: (K + 2,), the path parameters 0, u_1..u_K, 1.
        curvature_map: (K + 2, K + 2), :func:`curvature_map` of the knots (``path_ends``).
        grid: (Q + 1,) in s, the equal pieces of [0, T] the quadrature cuts at.
        fractions: (R,), the cuts inside each ramp as fractions of its length.
        crossing_grid: (8 Q + 1,) in s, the grid :meth:`ViaSpline.knot_crossings` searches.
        rule_nodes, rule_weights: (rule_size(order),) each, :func:`search.dynamics.quadrature.
            reference_rule`.
        pieces: (2, K + 1), each path piece i's 1 / h_i and h_i / 6 (h_i = u_{i+1} - u_i),
            for its cubic in power form (:func:`_path_cubics`).
    """

    knots: np.ndarray
    curvature_map: np.ndarray
    grid: np.ndarray
    fractions: np.ndarray
    crossing_grid: np.ndarray
    rule_nodes: np.ndarray
    rule_weights: np.ndarray
    pieces: np.ndarray


@functools.lru_cache(maxsize=32)
def via_plan(family: ViaSpline, task: Task) -> ViaPlan:
    """The :class:`ViaPlan` of a family on a task, computed on first use and then reused (a
    memo of a pure function of its frozen, hashable arguments; it depends on T alone)."""
    knots = np.concatenate([[0.0], family.via_parameters(), [1.0]])
    h = np.diff(knots)
    return ViaPlan(*(read_only(a) for a in (
        knots, curvature_map(knots, family.path_ends),
        np.linspace(0.0, task.duration, family.quadrature_pieces + 1),
        np.arange(1, family.ramp_pieces + 1) / family.ramp_pieces,
        np.linspace(0.0, task.duration, 8 * family.quadrature_pieces + 1),
        *reference_rule(family.quadrature_order),
        np.stack([1 / h, h / 6]))))


#: Rows of the time-law array (24, J) the via kernels compute for each genome
#: (:func:`_genome_law`), each joint's time law as they take it: 0 a, 1 d (s), 2 the cruise
#: speed v (1/s), 3 a (area_a - 1) (s: s = v (t + this) while cruising), 4-11 the accel ramp's
#: c1, c2, c3 (see :func:`_ramp`), c1 / 2, c2 / 3, c3 / 4, 2 c2, 3 c3, 12-19 the decel ramp's,
#: 20 1 / a, 21 1 / d (1/s), 22 v a, 23 v d (1).
TIME_LAW_ROWS = 24


def evaluate_via(family: ViaSpline, genomes: np.ndarray, task: Task, robot: Arm,
                 threads: int | None = None) -> Evaluation:
    """Work and peak torques of via-spline genomes, quadrature and states compiled (numba).

    What :func:`evaluate_chunked` computes, in one compiled pass per genome: its time laws
    (:data:`TIME_LAW_ROWS`, with the reciprocals of the ramp durations) and its path splines
    in power form piece by piece, the cuts of :meth:`ViaSpline.quadrature` (the equal pieces,
    the ramps' pieces, the via crossings of :meth:`ViaSpline.knot_crossings`, sorted), the
    rule of :func:`search.dynamics.quadrature.gauss_legendre` on each piece, each joint's state
    at each node (:func:`time_law`, :func:`spline_eval`) into the genome's scratch rows, then
    the torques (closed form on the paper's model, RNE on any other planar arm) and the
    running work and peak, as the dense family's kernel (:mod:`search.trajectories.dense`). A
    spatial arm's states go by chunks to its own kernel. Genome-independent arrays come from
    :func:`via_plan`. The same values as the numpy path to ~1e-14 relative (reciprocals and
    the power form round otherwise); the results do not depend on ``threads``.

    Args:
        family: the via-spline family.
        genomes: (P, D). Never written to.
        task: the task.
        robot: the arm, J = the task's joints.
        threads: numba threads for this call (None: numba's default; 1: the calling thread).

    Returns:
        An :class:`Evaluation`: work (P, J) in J and peak_torque (P, J) in Nm.

    Raises:
        ImportError: numba is not installed.
        ValueError: genomes of another length, an arm of another J, or threads out of range.
    """
    genomes = _checked_via(family, genomes, task, robot)
    plan = via_plan(family, task)
    if isinstance(robot, SpatialArm):
        return _evaluate_via_spatial(family, genomes, task, robot, plan, threads)
    work, peak, *_ = run_kernel(_via_parallel, _via_serial,
                                _via_arguments(family, genomes, task, plan)
                                + rne_kernels.dynamics_arguments(robot) + (False,), threads)
    return Evaluation(work=work, peak_torque=peak)


def via_node_values(family: ViaSpline, genomes: np.ndarray, task: Task, robot: Arm,
                    threads: int | None = None) -> tuple[Evaluation, np.ndarray, np.ndarray,
                                                         np.ndarray, np.ndarray]:
    """:func:`evaluate_via` and, from the same pass, the nodes' weights, states and torques.

    On a spatial arm the nodes, weights and states come from the compiled kernel without its
    dynamics, then the arm's generated kernel computes the work, the peaks and the torques
    together (:func:`search.dynamics.spatial_kernels.evaluate_states_with_torques`).

    Returns:
        (the evaluation, weights in s of shape (P, S), angles q in rad, speeds qd in rad/s and
        torques in Nm, each (P, S, J)) at the nodes of :meth:`ViaSpline.quadrature`: what
        ``family.states`` there and :func:`search.dynamics.inverse.torques` give, to rounding,
        and the evaluation's own integrands (its work is the weighted sum of |torque qd| in
        node order, bit for bit).

    Raises:
        ImportError: numba is not installed.
        ValueError: as :func:`evaluate_via`.
    """
    genomes = _checked_via(family, genomes, task, robot)
    plan = via_plan(family, task)
    if isinstance(robot, SpatialArm):
        # The nodes and states compiled (the kernel without its dynamics), then the arm's own
        # kernel keeping its torques: the states and sums of _evaluate_via_spatial.
        *_, weights, angle, speed, acceleration = run_kernel(
            _via_parallel, _via_serial,
            _via_arguments(family, genomes, task, plan) + _states_only(task.n_joints) + (True,),
            threads)
        result, torque = spatial_kernels.evaluate_states_with_torques(
            angle, speed, acceleration, weights, robot, threads=threads)
        return result, weights, angle, speed, torque
    work, peak, weights, angle, speed, torque = run_kernel(
        _via_parallel, _via_serial, _via_arguments(family, genomes, task, plan)
        + rne_kernels.dynamics_arguments(robot) + (True,), threads)
    return Evaluation(work=work, peak_torque=peak), weights, angle, speed, torque


def _checked_via(family: ViaSpline, genomes: np.ndarray, task: Task, robot: Arm) -> np.ndarray:
    """Genomes as a float (P, D) array fit for the family's kernels, or the error."""
    if not numba_available():
        raise ImportError("search.trajectories.spline's compiled evaluation needs numba; "
                          "ViaSpline.evaluate falls back to numpy without it")
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    n_joints = task.n_joints
    if genomes.ndim != 2 or genomes.shape[1] != family.n_genes(n_joints):
        raise ValueError(f"genomes must have shape (P, {family.n_genes(n_joints)}), got "
                         f"{genomes.shape}")
    if robot.n_joints != n_joints:
        raise ValueError(f"states of {n_joints} joints for a {robot.n_joints}-link arm")
    return genomes


def _via_arguments(family: ViaSpline, genomes: np.ndarray, task: Task, plan: ViaPlan) -> tuple:
    """The via kernels' arguments before the dynamics': the genomes, the postures, T, then the
    plan's arrays (each genome's time laws and path splines are computed in the kernel)."""
    return (read_only(genomes), read_only(np.asarray(task.start)),
            read_only(np.asarray(task.end)), float(task.duration), plan.curvature_map,
            plan.knots, plan.grid, plan.fractions, plan.crossing_grid, plan.rule_nodes,
            plan.rule_weights, plan.pieces)


def _evaluate_via_spatial(family: ViaSpline, genomes: np.ndarray, task: Task, robot,
                          plan: ViaPlan, threads: int | None) -> Evaluation:
    """:func:`evaluate_via` on a spatial arm: the states by chunks of genomes (the kernel
    without its dynamics), then the arm's own compiled kernel
    (:func:`search.dynamics.quadrature.evaluate_states`)."""
    n_traj, n_joints = genomes.shape[0], task.n_joints
    n_nodes = ((plan.grid.size + 2 * n_joints * plan.fractions.size + family.via_points * n_joints
                - 1) * plan.rule_nodes.size)
    step = max(1, CHUNK_SAMPLES // n_nodes)
    no_arm = _states_only(n_joints)
    works, peaks = [], []
    for begin in range(0, n_traj, step):   # chunks bound the states' memory
        *_, weights, q, qd, qdd = run_kernel(
            _via_parallel, _via_serial,
            _via_arguments(family, genomes[begin:begin + step], task, plan) + no_arm + (True,),
            threads)
        part = evaluate_states(q, qd, qdd, weights, robot, threads=threads)
        works.append(part.work)
        peaks.append(part.peak_torque)
    if not works:
        return Evaluation(work=np.empty((0, n_joints)), peak_torque=np.empty((0, n_joints)))
    return Evaluation(work=np.concatenate(works), peak_torque=np.concatenate(peaks))


#: The via kernels' ``mode`` that skips the dynamics (0 and 1: the closed form and RNE, see
#: ``search.dynamics.rne_kernels.dynamics_arguments``); the kept "torques" are then qdd.
STATES_ONLY = 2


def _states_only(n_joints: int) -> tuple:
    """The via kernels' dynamics arguments for :data:`STATES_ONLY`: no arm, the states alone."""
    return (STATES_ONLY, np.zeros(8), read_only(np.zeros((5, n_joints))), 0.0, 0.0, 0.0)


if numba_available():
    from numba import njit, prange

    from search.dynamics.closed_form_kernels import (BLOCK, ROWS, _keep_nodes, _outputs,
                                                     _rows_work_peak as closed_rows_work_peak,
                                                     _store)
    from search.dynamics.rne_kernels import (_rows_work_peak as rne_rows_work_peak,
                                             _store_sums)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _clip(x, low, high):  # pragma: no cover - compiled
        """np.clip(x, low, high) of one float (NaN stays NaN)."""
        if x < low:
            return low
        if x > high:
            return high
        return x

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _genome_law(genomes, p, n_via, duration, law):  # pragma: no cover - compiled
        """Genome p's time laws into law (:data:`TIME_LAW_ROWS`, J): the genes as
        :meth:`ViaSpline.decode` reads them, the speed and areas by the operations of
        :func:`time_law`, the ramps' coefficients by :func:`_ramp`'s."""
        n = law.shape[1]
        for j in range(n):
            a = genomes[p, n_via + j]
            d = genomes[p, n_via + n + j]
            alpha_a = genomes[p, n_via + 2 * n + j]
            beta_a = genomes[p, n_via + 3 * n + j]
            alpha_d = genomes[p, n_via + 4 * n + j]
            beta_d = genomes[p, n_via + 5 * n + j]
            area_a = 0.5 + (alpha_a - beta_a) / 12
            area_d = 0.5 + (alpha_d - beta_d) / 12
            speed = 1.0 / (duration - a * (1 - area_a) - d * (1 - area_d))
            law[0, j] = a
            law[1, j] = d
            law[2, j] = speed
            law[3, j] = a * (area_a - 1)
            for first, start_slope, end_slope in ((4, alpha_a, beta_a), (12, alpha_d, beta_d)):
                c1 = start_slope
                c2 = 3 - 2 * start_slope - end_slope
                c3 = start_slope + end_slope - 2
                law[first, j] = c1
                law[first + 1, j] = c2
                law[first + 2, j] = c3
                law[first + 3, j] = c1 / 2
                law[first + 4, j] = c2 / 3
                law[first + 5, j] = c3 / 4
                law[first + 6, j] = 2 * c2
                law[first + 7, j] = 3 * c3
            law[20, j] = 1.0 / a
            law[21, j] = 1.0 / d
            law[22, j] = speed * a
            law[23, j] = speed * d

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _genome_path(genomes, p, start, end, curvature_map, values,
                     curvature):  # pragma: no cover - compiled
        """Genome p's path splines: the knot values (K + 2, J) (start, vias, end, in rad) and
        their curvatures, curvature_map @ values."""
        n = values.shape[1]
        n_knots = values.shape[0]
        for j in range(n):
            values[0, j] = start[j]
            values[n_knots - 1, j] = end[j]
            for k in range(n_knots - 2):
                values[k + 1, j] = genomes[p, k * n + j]
        for k in range(n_knots):
            for j in range(n):
                total = 0.0
                for i in range(n_knots):
                    total += curvature_map[k, i] * values[i, j]
                curvature[k, j] = total

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _ramp_at(x, c1, c2, c3, c1_half, c2_third, c3_quarter, c2_twice,
                 c3_thrice):  # pragma: no cover - compiled
        """:func:`_ramp` of one x: (integral, phi, phi'), from the ramp's coefficients."""
        phi = x * (c1 + x * (c2 + x * c3))
        integral = x * x * (c1_half + x * (c2_third + x * c3_quarter))
        dphi = c1 + x * (c2_twice + x * c3_thrice)
        return integral, phi, dphi

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _joint_law(law, j):  # pragma: no cover - compiled
        """Joint j's column of law (:data:`TIME_LAW_ROWS`) as a tuple: scalars in the loops."""
        return (law[0, j], law[1, j], law[2, j], law[3, j], law[4, j], law[5, j], law[6, j],
                law[7, j], law[8, j], law[9, j], law[10, j], law[11, j], law[12, j], law[13, j],
                law[14, j], law[15, j], law[16, j], law[17, j], law[18, j], law[19, j],
                law[20, j], law[21, j], law[22, j], law[23, j])

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _law_at(t, duration, joint):  # pragma: no cover - compiled
        """A joint's (s, s', s'') at time t (s): :func:`time_law`, only the phase t is in
        computed, with the reciprocals of the ramp durations (joint: :func:`_joint_law`'s)."""
        (a, d, speed, offset, a1, a2, a3, a4, a5, a6, a7, a8, b1, b2, b3, b4, b5, b6, b7, b8,
         inverse_a, inverse_d, speed_a, speed_d) = joint
        if t < a:
            integral, phi, dphi = _ramp_at(_clip(t * inverse_a, 0.0, 1.0), a1, a2, a3, a4, a5,
                                           a6, a7, a8)
            return speed_a * integral, speed * phi, speed * (dphi * inverse_a)
        if t > duration - d:
            integral, phi, dphi = _ramp_at(_clip((duration - t) * inverse_d, 0.0, 1.0), b1, b2,
                                           b3, b4, b5, b6, b7, b8)
            return 1.0 - speed_d * integral, speed * phi, -(speed * (dphi * inverse_d))
        return speed * (t + offset), speed, 0.0

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _progress_at(t, duration, joint):  # pragma: no cover - compiled
        """s alone of :func:`_law_at`."""
        (a, d, speed, offset, _, _, _, a4, a5, a6, _, _, _, _, _, b4, b5, b6, _, _,
         inverse_a, inverse_d, speed_a, speed_d) = joint
        if t < a:
            x = _clip(t * inverse_a, 0.0, 1.0)
            return speed_a * (x * x * (a4 + x * (a5 + x * a6)))
        if t > duration - d:
            x = _clip((duration - t) * inverse_d, 0.0, 1.0)
            return 1.0 - speed_d * (x * x * (b4 + x * (b5 + x * b6)))
        return speed * (t + offset)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _piece(x, knots):  # pragma: no cover - compiled
        """numpy's searchsorted(knots, x, "right") - 1 clipped to the pieces 0..K of the K + 2
        path knots (0, u_1..u_K, 1, equally spaced): a guess from the spacing, then corrected
        (NaN: piece 0, as the search)."""
        last = knots.shape[0] - 2
        guess = x * (last + 1)
        i = 0
        if guess >= last:
            i = last
        elif guess > 0.0:
            i = int(guess)
        while i > 0 and knots[i] > x:
            i -= 1
        while i < last and knots[i + 1] <= x:
            i += 1
        return i

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _path_cubics(values, curvature, pieces, cubics):  # pragma: no cover - compiled
        """Each joint's path spline piece by piece in power form, into cubics (J, K + 1, 4):
        c(x) = c0 + c1 tau + c2 tau^2 + c3 tau^3, tau = x - u_i on piece i, from the knot
        values and curvatures (K + 2, J) (the cubic of :func:`spline_eval`'s formula)."""
        for j in range(cubics.shape[0]):
            for i in range(cubics.shape[1]):
                y0 = values[i, j]
                m0 = curvature[i, j]
                m1 = curvature[i + 1, j]
                cubics[j, i, 0] = y0
                cubics[j, i, 1] = (values[i + 1, j] - y0) * pieces[0, i] \
                    - (2.0 * m0 + m1) * pieces[1, i]
                cubics[j, i, 2] = 0.5 * m0
                cubics[j, i, 3] = (m1 - m0) * pieces[0, i] / 6.0

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _path_at(x, knots, cubics, j):  # pragma: no cover - compiled
        """Joint j's path spline and its first two derivatives at parameter x, from its
        :func:`_path_cubics` (the piece: numpy's searchsorted, right side, clipped)."""
        i = _piece(x, knots)
        tau = x - knots[i]
        c1 = cubics[j, i, 1]
        c2 = cubics[j, i, 2]
        c3 = cubics[j, i, 3]
        return (cubics[j, i, 0] + tau * (c1 + tau * (c2 + tau * c3)),
                c1 + tau * (2.0 * c2 + tau * (3.0 * c3)), 2.0 * c2 + tau * (6.0 * c3))

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _joint_at(t, duration, joint, knots, cubics, j):  # pragma: no cover - compiled
        """Joint j's (q, qd, qdd) at time t: its path at its progress, as
        :meth:`ViaSpline.states` (joint: its :func:`_joint_law`)."""
        s, ds, dds = _law_at(t, duration, joint)
        c, dc, ddc = _path_at(s, knots, cubics, j)
        return c, dc * ds, ddc * ds * ds + dc * dds

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _via_cuts(law, duration, knots, grid, fractions, crossing_grid,
                  cuts):  # pragma: no cover - compiled
        """One genome's quadrature cuts into cuts, sorted: :meth:`ViaSpline.quadrature`'s
        breakpoints (the equal pieces, the ramps' pieces, the via crossings of
        :meth:`ViaSpline.knot_crossings`: for each via, the first cell of the crossing grid
        where s_j goes from <= u_k to > u_k, in one pass over the cells); law:
        :func:`_genome_law`'s."""
        n_joints = law.shape[1]
        n_via = knots.shape[0] - 2
        n_frac = fractions.shape[0]
        cuts[:grid.shape[0]] = grid
        at = grid.shape[0]
        for j in range(n_joints):
            for r in range(n_frac):
                cuts[at] = law[0, j] * fractions[r]
                cuts[at + n_joints * n_frac] = duration - law[1, j] * fractions[r]
                at += 1
        at += n_joints * n_frac
        step = crossing_grid[1] - crossing_grid[0]
        for j in range(n_joints):
            for k in range(n_via):
                cuts[at + k * n_joints + j] = -1.0   # not found yet (0: never reached)
            joint = _joint_law(law, j)
            before_progress = _progress_at(crossing_grid[0], duration, joint)
            first = 0   # the first via at or above before_progress (n_via: none; NaN: 0)
            while first < n_via and knots[first + 1] < before_progress:
                first += 1
            for g in range(crossing_grid.shape[0] - 1):
                after_progress = _progress_at(crossing_grid[g + 1], duration, joint)
                k = first   # the vias in [before, after) cross in this cell
                while k < n_via and knots[k + 1] < after_progress:
                    if cuts[at + k * n_joints + j] < 0:
                        before = before_progress - knots[k + 1]
                        after = after_progress - knots[k + 1]
                        cuts[at + k * n_joints + j] = (crossing_grid[g]
                                                       + step * before / (before - after))
                    k += 1
                before_progress = after_progress
                while first < n_via and knots[first + 1] < before_progress:
                    first += 1
                while first > 0 and knots[first] >= before_progress:
                    first -= 1
            for k in range(n_via):
                if cuts[at + k * n_joints + j] < 0:
                    cuts[at + k * n_joints + j] = 0.0
        for i in range(cuts.shape[0]):   # clipped, then sorted by insertion: a few dozen cuts,
            cut = _clip(cuts[i], 0.0, duration)   # and numba's np.sort costs seconds to compile
            at = i
            while at > 0 and cuts[at - 1] > cut:
                cuts[at] = cuts[at - 1]
                at -= 1
            cuts[at] = cut

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _via_walk(genomes, start, end, duration, curvature_map, knots, grid, fractions,
                  crossing_grid, rule_nodes, rule_weights, pieces, mode, coefficients, links,
                  payload_mass, payload_inertia, gravity, p, scratch, cubics, rows, nodes, work,
                  peak, kept_weights, angle, speed, torque):  # pragma: no cover - compiled
        """Genome p's work and peaks into row p of work, peak (P, J): its time laws and path
        splines (into scratch, (TIME_LAW_ROWS + 2 (K + 2), J), and cubics, (J, K + 1, 4), see
        :func:`_path_cubics`), its cuts, nodes and weights
        (into nodes (3, S + 1)), its states there (into the scratch rows,
        ``closed_form_kernels.ROWS``, J, S), then the dynamics and the sums (``mode`` 0: the
        closed form's ``_rows_work_peak``, 1: the RNE's, :data:`STATES_ONLY`: none); and where
        kept_weights (P', S) and angle, speed, torque (P', S, J) have rows (P' = P), the nodes'
        weights, q, qd and torques (qdd for STATES_ONLY) into row p of them."""
        n_knots = knots.shape[0]
        law = scratch[:TIME_LAW_ROWS]
        values = scratch[TIME_LAW_ROWS:TIME_LAW_ROWS + n_knots]
        curvature = scratch[TIME_LAW_ROWS + n_knots:]
        _genome_law(genomes, p, (n_knots - 2) * start.shape[0], duration, law)
        _genome_path(genomes, p, start, end, curvature_map, values, curvature)
        _path_cubics(values, curvature, pieces, cubics)
        n = start.shape[0]
        cuts = nodes[2, :grid.shape[0] + (2 * fractions.shape[0] + n_knots - 2) * n]
        _via_cuts(law, duration, knots, grid, fractions, crossing_grid, cuts)
        m = 0
        for b in range(cuts.shape[0] - 1):
            left = cuts[b]
            half = 0.5 * (cuts[b + 1] - left)
            for r in range(rule_nodes.shape[0]):
                nodes[0, m] = left + half * (rule_nodes[r] + 1.0)
                nodes[1, m] = half * rule_weights[r]
                m += 1
        for j in range(n):
            joint = _joint_law(law, j)
            for s in range(m):
                rows[0, j, s], rows[1, j, s], rows[2, j, s] = _joint_at(
                    nodes[0, s], duration, joint, knots, cubics, j)
        if mode == 0:
            sums = closed_rows_work_peak(rows, nodes[1], m, coefficients)
            _store(sums, 1.0, p, work, peak)
        elif mode == 1:
            _store_sums(rne_rows_work_peak(rows, nodes[1], m, links, payload_mass,
                                           payload_inertia, gravity), n, p, work, peak)
        else:
            for j in range(n):
                for s in range(m):
                    rows[5, j, s] = rows[2, j, s]
        if angle.shape[0]:
            _keep_nodes(rows, m, p, angle, speed, torque)
            for s in range(m):
                kept_weights[p, s] = nodes[1, s]

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _via_nodes(n_joints, knots, grid, fractions, rule_nodes):  # pragma: no cover - compiled
        """(S, the nodes of every genome, and its cuts)."""
        n_cuts = grid.shape[0] + 2 * n_joints * fractions.shape[0] + (knots.shape[0] - 2) * n_joints
        return (n_cuts - 1) * rule_nodes.shape[0], n_cuts

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _via_scratch(n, m, n_cuts, n_knots):  # pragma: no cover - compiled
        """Empty (scratch, cubics, rows, nodes) for :func:`_via_walk`."""
        return (np.empty((TIME_LAW_ROWS + 2 * n_knots, n)), np.empty((n, n_knots - 1, 4)),
                np.empty((ROWS, n, m)), np.empty((3, max(m, n_cuts))))

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _via_parallel(genomes, start, end, duration, curvature_map, knots, grid, fractions,
                      crossing_grid, rule_nodes, rule_weights, pieces, mode, coefficients, links,
                      payload_mass, payload_inertia, gravity, keep):  # pragma: no cover - compiled
        """(work, peak), each (P, J), of via-spline genomes (P, D), and with ``keep`` the
        nodes' weights (P, S) and q, qd, torques (P, S, J) ((0, ...) without): blocks of
        genomes a task."""
        n_traj, n = genomes.shape[0], start.shape[0]
        m, n_cuts = _via_nodes(n, knots, grid, fractions, rule_nodes)
        work, peak, angle, speed, torque = _outputs(n_traj, n, m, keep)
        kept_weights = np.empty((angle.shape[0], m))
        for block in prange((n_traj + BLOCK - 1) // BLOCK):
            scratch, cubics, rows, nodes = _via_scratch(n, m, n_cuts, knots.shape[0])
            first = np.int64(block) * BLOCK  # prange's index is unsigned: one walker signature
            for p in range(first, min(first + BLOCK, n_traj)):
                _via_walk(genomes, start, end, duration, curvature_map, knots, grid, fractions,
                          crossing_grid, rule_nodes, rule_weights, pieces, mode, coefficients,
                          links, payload_mass, payload_inertia, gravity, p, scratch, cubics, rows,
                          nodes, work, peak, kept_weights, angle, speed, torque)
        return work, peak, kept_weights, angle, speed, torque

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _via_serial(genomes, start, end, duration, curvature_map, knots, grid, fractions,
                    crossing_grid, rule_nodes, rule_weights, pieces, mode, coefficients, links,
                    payload_mass, payload_inertia, gravity, keep):  # pragma: no cover - compiled
        """:func:`_via_parallel` on the calling thread only: fork safe."""
        n_traj, n = genomes.shape[0], start.shape[0]
        m, n_cuts = _via_nodes(n, knots, grid, fractions, rule_nodes)
        work, peak, angle, speed, torque = _outputs(n_traj, n, m, keep)
        kept_weights = np.empty((angle.shape[0], m))
        scratch, cubics, rows, nodes = _via_scratch(n, m, n_cuts, knots.shape[0])
        for p in range(n_traj):
            _via_walk(genomes, start, end, duration, curvature_map, knots, grid, fractions,
                      crossing_grid, rule_nodes, rule_weights, pieces, mode, coefficients, links,
                      payload_mass, payload_inertia, gravity, p, scratch, cubics, rows, nodes,
                      work, peak, kept_weights, angle, speed, torque)
        return work, peak, kept_weights, angle, speed, torque
