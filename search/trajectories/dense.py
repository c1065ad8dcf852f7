"""The dense-spline family (:class:`DenseSpline`, ``dense``): each joint a cubic spline in time.

Its knots' times crowd towards t = 0 and t = T, where a low-work motion's pushes happen; its genes
are the joints' accelerations at the knots, which CMA-ES can drive (knot angles 0.2 s apart
cannot). Like :class:`search.trajectories.spline.ViaSpline` it gives exact states at any time and
integrates its work on its own Gauss-Legendre quadrature; :mod:`search.trajectories.spline` says
why there are two such families and how their gene bounds scale with the task,
:mod:`search.trajectories.protocol` what each family gives.

Evaluation (:func:`evaluate_dense`): what does not depend on a genome (knot times, the knots'
integrals, the end-condition inverse, the quadrature's nodes with their knot interval and offset)
is built once per (family, task), :func:`dense_plan`; a compiled kernel then takes each genome
from its genes to its knot cubics and, node by node, to its states, written to a scratch array
of a few kB that stays in cache; the dynamics and the measures follow in the same pass, for the
paper's model by the closed form, for any other planar arm by RNE (the shared bodies
``_rows_work_peak`` of :mod:`search.dynamics.closed_form_kernels` and
:mod:`search.dynamics.rne_kernels`, which take the sines and cosines of all the nodes at once,
on the CPU's vector lanes: one by one they were about a third of a node's time). A spatial
arm's states go by chunks to its own generated kernel (:mod:`search.dynamics.spatial_kernels`).
:func:`dense_node_values` is the same pass keeping the nodes' angles, speeds and torques (for
``slp``, :meth:`search.problem.problem.Problem.evaluate_with_nodes`), on a spatial arm the
compiled states then the arm's kernel keeping its torques.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from search.dynamics import rne_kernels, spatial_kernels
from search.dynamics.arm import Arm
from search.dynamics.closed_form_kernels import numba_available, read_only, run_kernel
from search.dynamics.evaluation import Evaluation
from search.dynamics.quadrature import CHUNK_SAMPLES, gauss_legendre
from search.dynamics.spatial import SpatialArm
from search.dynamics.task import Task
from search.trajectories.spline import (curvature_map, evaluate_chunked, path_points, swing_scale,
                                        time_law)


def dense_knot_times(duration: float, knots: int, end_density: float) -> np.ndarray:
    """Knot times from 0 to T, crowded towards both ends, shape (knots + 2,).

    t_k = T w(k / (knots + 1)) with w(u) = u - lambda sin(2 pi u) / (2 pi): the spacing grows
    smoothly from (1 - lambda) T / (knots + 1) at the ends to (1 + lambda) T / (knots + 1) in
    the middle, lambda = (r - 1) / (r + 1) for the ratio r = ``end_density``.
    """
    lam = (end_density - 1.0) / (end_density + 1.0)
    u = np.linspace(0.0, 1.0, knots + 2)
    return duration * (u - lam * np.sin(2 * np.pi * u) / (2 * np.pi))


def gene_map(n_knots: int, jumps: bool) -> tuple[np.ndarray, np.ndarray]:
    """Which of a joint's acceleration genes sit at each knot interval's two ends.

    Args:
        n_knots: M, knots with the ends.
        jumps: False: one acceleration per knot, shared by the intervals on either side
            (G = M genes a joint, a C2 motion); True: two per interval, its start and its
            end, so the acceleration may jump at a knot (G = 2 (M - 1), a C1 motion).

    Returns:
        (left, right), int arrays of shape (M - 1,): the genes at the start and the end of
        each interval, indices into a joint's G genes.
    """
    if jumps:
        left = 2 * np.arange(n_knots - 1)
        return left, left + 1
    return np.arange(n_knots - 1), np.arange(1, n_knots)


def _knot_integrals(knot_times: np.ndarray, left: np.ndarray, right: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and angle changes at the knots of a piecewise-linear acceleration, from rest.

    Args:
        knot_times: M knot times in s.
        left, right: :func:`gene_map`'s genes at the intervals' ends.

    Returns:
        (V, Q), each of shape (M, G) for G genes a joint: with accelerations m at the genes
        (linear on each interval from m[left[k]] to m[right[k]]), the velocity at knot k is
        V[k] @ m and the angle change since t_0 is Q[k] @ m.
    """
    n = knot_times.size
    h = np.diff(knot_times)
    unit = np.eye(int(right.max()) + 1)
    velocity, angle = np.zeros((n, unit.shape[0])), np.zeros((n, unit.shape[0]))
    for k in range(n - 1):  # a loop over knots, once per call
        start, end = unit[left[k]], unit[right[k]]
        velocity[k + 1] = velocity[k] + h[k] * (start + end) / 2
        angle[k + 1] = angle[k] + h[k] * velocity[k] + h[k] ** 2 * (start / 3 + end / 6)
    return velocity, angle


def acceleration_basis(knot_times: np.ndarray, x: np.ndarray, jumps: bool = False
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matrices from knot accelerations to angle change, velocity and acceleration at times x.

    The acceleration is linear between knots (so the motion is a C2 cubic spline; with
    ``jumps``, from each interval's own start value to its own end value, a C1 one), the
    motion starts at rest at t_0 and times beyond the last knot continue its last piece. At a
    knot itself the interval after it holds.

    Args:
        knot_times: increasing knot times in s, shape (M,).
        x: evaluation times in s, shape (...,).
        jumps: two accelerations per interval (G = 2 (M - 1), see :func:`gene_map`) instead
            of one per knot (G = M).

    Returns:
        (B0, B1, B2), each of shape (..., G): q(x) - q(t_0) = B0 @ m, qd(x) = B1 @ m,
        qdd(x) = B2 @ m for the G accelerations m.
    """
    left, right = gene_map(knot_times.size, jumps)
    return _basis(knot_times, *_knot_integrals(knot_times, left, right), x, left, right)


def _knot_offsets(knot_times: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The knot interval k of each time x (the last interval beyond the last knot) and the
    offset tau = x - t_k in s, each of x's shape."""
    index = np.clip(np.searchsorted(knot_times, x, side="right") - 1, 0, knot_times.size - 2)
    return index, x - knot_times[index]


def _basis(knot_times: np.ndarray, velocity: np.ndarray, angle: np.ndarray, x: np.ndarray,
           left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`acceleration_basis` given the knots' :func:`_knot_integrals` (V, Q), of shape
    (M, G), and the :func:`gene_map`: bases of shape (..., G)."""
    unit = np.eye(velocity.shape[1])
    x = np.asarray(x, dtype=float)
    index, tau = _knot_offsets(knot_times, x)
    h = (knot_times[index + 1] - knot_times[index])[..., None]
    tau = tau[..., None]
    start, end = unit[left[index]], unit[right[index]]
    slope = (end - start) / h                               # d qdd / dt on the piece
    b2 = start + slope * tau
    b1 = velocity[index] + start * tau + slope * tau**2 / 2
    b0 = angle[index] + velocity[index] * tau + start * tau**2 / 2 + slope * tau**3 / 6
    return b0, b1, b2


def _apply_basis(basis: np.ndarray, values: np.ndarray) -> np.ndarray:
    """basis (S, M) or (P, S, M) applied to knot values (P, M, J): shape (P, S, J)."""
    if basis.ndim == 3:
        return basis @ values
    n_traj, n_knots, n_joints = values.shape
    flat = basis @ values.transpose(1, 0, 2).reshape(n_knots, n_traj * n_joints)  # one BLAS call
    return flat.reshape(-1, n_traj, n_joints).transpose(1, 0, 2)


@dataclass(frozen=True)
class DenseSpline:
    """Each joint a C2 cubic spline in time through many knots, crowded at the ends of the motion.

    The genes are the joints' accelerations at the knots (``knots`` interior knots plus t = 0
    and t = T, times from :func:`dense_knot_times`); the acceleration is linear between knots,
    so each joint's angle is a cubic spline through its knot angles, with continuous
    accelerations and torques. Integrated from rest at the start posture, a genome's
    accelerations generally do not end at rest at the end posture: the unique acceleration
    profile affine in time, alpha_i + beta_i t, is added to every joint's accelerations so that
    it does (so the 2 J gene directions alpha + beta t_k are redundant: genomes that differ by
    one decode to the same motion, which CMA-ES does not mind). A feature of the motion can be
    no shorter than the shortest knot interval, about (1 - lambda) T / (``knots`` + 1) (T / 109
    with the defaults, see :func:`dense_knot_times`); the task's grid must sample it at least
    ``min_interval_steps`` times (see :meth:`knot_times`).

    Why accelerations and not knot angles: the torque, hence the work, is driven by the
    accelerations. Perturbing one knot angle changes the accelerations around it by the angle
    over the squared knot spacing, so knot-angle genes 0.2 s apart near the ends are thousands
    of times more sensitive than those 1.5 s apart in the middle, and independent perturbations
    of neighbours make wild accelerations; CMA-ES then crawls. A knot acceleration changes the
    velocity by (acceleration x spacing) after the knot, a local and evenly scaled effect; with
    bounds proportional to 1 / spacing, a gene's full range means the same velocity change
    whatever the knot.

    Gene layout (length (``knots`` + 2) x J): accelerations in rad/s^2, knot-major (knot 0 at
    t = 0: joints 1..J, knot 1: ...). Bounds: plus or minus ``accel_swing`` D / (T h_k), with D
    the largest joint displacement and h_k the mean length of the knot intervals next to knot
    k: a gene at its bound changes the joint's velocity by about ``accel_swing`` D / T, that many
    times the mean speed of the joint that moves most.

    With ``jumps`` each knot interval has its own accelerations at its two ends, so the
    acceleration (and the torque) may jump at a knot, as the bang-bang torques of a motion that
    holds a peak limit do: a C1 motion of twice the genes (interval-major: interval 0's start
    accelerations, joints 1..J, then its end accelerations, then interval 1's ...), each bounded
    by plus or minus ``accel_swing`` D / (T h_k) for its interval's length h_k. The affine
    correction is added at each gene's time (the interval's start or end).

    Attributes:
        knots: interior knots per joint.
        end_density: ratio of the middle knot spacing to the end spacing.
        accel_swing: half-width of the bounds, see above.
        min_interval_steps: the fewest time steps of the task's grid in the shortest knot
            interval (the family's own quadrature does not need them; grid-based cross-checks
            on the task's grid do).
        quadrature_order: Gauss-Legendre nodes per knot interval.
        jumps: accelerations free to jump at the knots (two genes per interval and joint).
    """

    knots: int = 24
    end_density: float = 8.0
    accel_swing: float = 8.0
    min_interval_steps: int = 2
    quadrature_order: int = 6
    jumps: bool = False
    name: str = field(default="dense", compare=False)

    def __post_init__(self) -> None:
        if self.knots < 1:
            raise ValueError("knots must be at least 1")
        if self.end_density < 1:
            raise ValueError("end_density must be at least 1")

    def genes_per_joint(self) -> int:
        """G: a joint's acceleration genes, knots + 2 (one a knot) or 2 (knots + 1) (jumps)."""
        return 2 * (self.knots + 1) if self.jumps else self.knots + 2

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""
        return self.genes_per_joint() * n_joints

    def gene_names(self, n_joints: int) -> list[str]:
        if self.jumps:
            return [f"interval{k}_{end}_accel_theta{i + 1}" for k in range(self.knots + 1)
                    for end in ("start", "end") for i in range(n_joints)]
        return [f"knot{k}_accel_theta{i + 1}" for k in range(self.knots + 2)
                for i in range(n_joints)]

    def gene_times(self, task: Task) -> np.ndarray:
        """Each of a joint's G genes' time in s, shape (G,): its knot, or with ``jumps`` its
        interval's start or end."""
        times = self.knot_times(task)
        left, right = gene_map(times.size, self.jumps)
        at = np.empty(self.genes_per_joint())
        at[left], at[right] = times[:-1], times[1:]
        return at

    def knot_times(self, task: Task) -> np.ndarray:
        """All knot times in s, ends included, shape (knots + 2,), from T alone.

        The layout depends on the duration only, never on the task's grid, so a genome is the
        same motion on any grid (``trajectories`` on a refined task is the same trajectory,
        sampled finer). A grid that samples the shortest interval fewer than
        ``min_interval_steps`` times is refused.
        """
        times = dense_knot_times(task.duration, self.knots, self.end_density)
        shortest = float(np.diff(times).min())
        if shortest < self.min_interval_steps * task.dt * (1 - 1e-9):
            raise ValueError(f"the shortest knot interval, {shortest:.3g} s, is under "
                             f"{self.min_interval_steps} steps of the task's grid ({task.dt} s): "
                             "use fewer knots, a lower end_density or a finer grid")
        return times

    def bounds(self, task: Task, rest_accelerations: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each of shape (D,), from the task's postures and T.

        Args:
            task: the task.
            rest_accelerations: optional per-joint accelerations in rad/s^2, shape (J,), that a
                motion must be able to reach at its ends: with gravity, |A(q)^-1 G(q)| at the
                rest postures (the acceleration of the arm let go, which a motion whose torques
                stay below the weight's must approach at t = 0 and T). A joint whose end knots'
                bound is lower has all its bounds widened by the same factor, so its genes keep
                the same shape along the motion; None (or zeros): the bounds above alone.
        """
        h = np.diff(self.knot_times(task))
        spacing = (np.repeat(h, 2) if self.jumps else
                   np.concatenate([h[:1], (h[:-1] + h[1:]) / 2, h[-1:]]))
        half = self.accel_swing * swing_scale(task) / (task.duration * spacing)
        widen = np.ones(task.n_joints)
        if rest_accelerations is not None:
            widen = np.maximum(1.0, np.asarray(rest_accelerations, dtype=float)
                               / min(half[0], half[-1]))
        half = (half[:, None] * widen[None, :]).ravel()
        return -half, half

    def initial_genome(self, task: Task, path: np.ndarray | None = None,
                       smooth: bool = False) -> np.ndarray:
        """The knot accelerations of a smooth motion along the straight line (or ``path``).

        The motion: the cubic spline through the path's postures at the knot times, under a
        trapezoidal time law with linear ramps of T/20 (so it starts and stops smoothly), or
        with ``smooth`` the quintic rest-to-rest law u = 10 tau^3 - 15 tau^4 + 6 tau^5,
        tau = t / T (peak acceleration 5.8 D / T^2 against the trapezoid's 21 D / T^2: a start
        for the lowest peak torque, and for arms whose torque limits the trapezoid's pushes
        break; on the 4-link example of ``configs/four_link_front.yaml`` the straight line's
        peak torque is 1.3 Nm with it, 5.7 Nm with the trapezoid).

        Args:
            task: the task.
            path: optional postures (M, J) in rad, at equally spaced values of the path
                parameter, traversed at constant parameter speed (e.g. a geodesic sampled at
                equal times); None for the straight line.
            smooth: the quintic time law instead of the trapezoid.

        Returns:
            The genome, shape (D,), clipped to the bounds.
        """
        times = self.knot_times(task)
        if smooth:
            tau = times / task.duration
            progress = tau**3 * (10 - 15 * tau + 6 * tau**2)
        else:
            ramp = np.full((1, task.n_joints), task.duration / 20)
            shape = np.ones((1, task.n_joints, 2))
            progress = time_law(times, task.duration, ramp, ramp, shape, shape)[0][0, :, 0]
        angles = path_points(path, task, progress)
        angles[[0, -1]] = task.start, task.end
        low, high = self.bounds(task)
        accelerations = curvature_map(times, "clamped") @ angles                  # (M, J)
        if self.jumps:   # the same C2 spline: each interval's two ends' accelerations
            accelerations = np.stack([accelerations[:-1], accelerations[1:]], axis=1)
        return np.clip(accelerations.ravel(), low, high)

    def local_directions(self, task: Task) -> np.ndarray:
        """Gene directions that each change the motion only near one knot: shape (D, K).

        Each is one joint's acceleration genes (rad/s^2) of a bump of its angle at rest at both
        ends (so the end correction leaves it alone), over a few knot intervals; together they
        span the family's motions (the genes less the two directions a joint the correction
        removes), so a step in them changes a node's state only through the few bumps over its
        interval, and a linearisation in them is sparse (on the 4-link example 11% of its
        entries; a cold linear program of slp solved 5 to 7 times faster than in the genes, a
        warm-started one of a run about twice).

        C2 (column k J + i): the knot accelerations of joint i's clamped cubic B-spline N_{k+2}
        (knots: the family's, the ends fourfold) of unit coefficient, over four knot intervals,
        M - 2 a joint (M knots). With ``jumps`` (columns (2 k + b) J + i): the two
        orthonormal accelerations of intervals k and k + 1 (4 genes) whose integral and first
        moment vanish (rest after them), 2 (M - 2) a joint.
        """
        times = self.knot_times(task)
        per_joint = self._jump_bumps(times) if self.jumps else self._spline_bumps(times)
        n_joints = task.n_joints
        directions = np.zeros((per_joint.shape[0] * n_joints, per_joint.shape[1] * n_joints))
        for i in range(n_joints):
            directions[i::n_joints, i::n_joints] = per_joint
        return directions

    @staticmethod
    def _spline_bumps(times: np.ndarray) -> np.ndarray:
        """A joint's C2 bumps (see :meth:`local_directions`): shape (M, M - 2)."""
        from scipy.interpolate import BSpline
        knot_vector = np.concatenate([[times[0]] * 3, times, [times[-1]] * 3])
        count = times.size + 2
        return np.stack([BSpline(knot_vector, np.eye(count)[k], 3).derivative(2)(times)
                         for k in range(2, count - 2)]).T

    @staticmethod
    def _jump_bumps(times: np.ndarray) -> np.ndarray:
        """A joint's bumps with jumps (see :meth:`local_directions`): shape (G, 2 (M - 2)).

        On an interval of length h from t0 the acceleration m0 + (m1 - m0) s / h integrates
        to h (m0 + m1) / 2 and its moment about c to h (m0 + m1) (t0 - c) / 2
        + h^2 (m0 + 2 m1) / 6: both zero over the two intervals is rest after them."""
        left, right = gene_map(times.size, True)
        h, start = np.diff(times), times[:-1]
        bumps = np.zeros((2 * (times.size - 1), 2 * (times.size - 2)))
        for k in range(times.size - 2):
            pair = slice(k, k + 2)                                    # intervals k, k + 1
            offset = h[pair] * (start[pair] - times[k + 1]) / 2       # moments about t_{k+1}
            constraint = np.array([np.repeat(h[pair] / 2, 2),
                                   np.ravel(np.column_stack([offset + h[pair] ** 2 / 6,
                                                             offset + h[pair] ** 2 / 3]))])
            null = np.linalg.svd(constraint)[2][2:]                   # (2, 4), orthonormal
            genes = [left[k], right[k], left[k + 1], right[k + 1]]
            bumps[np.ix_(genes, [2 * k, 2 * k + 1])] = null.T
        return bumps

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """Named parameters of a batch of genomes (P, D).

        Returns:
            ``knot_times`` (M,) in s, M = knots + 2, ends included; ``knot_accelerations``
            (P, M, J) in rad/s^2, the genes plus the affine correction (with ``jumps``:
            ``interval_accelerations`` (P, M - 1, 2, J), each interval's at its start and end,
            instead); ``correction`` (P, 2, J),
            its (alpha in rad/s^2, beta in rad/s^3); ``knot_velocities`` (P, M, J) in rad/s and
            ``knot_angles`` (P, M, J) in rad of the resulting motion.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        n_traj, n_joints = genomes.shape[0], task.n_joints
        plan = dense_plan(self, task)
        times, velocity, angle = plan.knot_times, plan.knot_velocity, plan.knot_angle
        accel, correction = self._accelerations(genomes, task)
        values = ({"interval_accelerations": accel.reshape(n_traj, times.size - 1, 2, n_joints)}
                  if self.jumps else {"knot_accelerations": accel})
        return {"knot_times": times.copy(), **values, "correction": correction,
                "knot_velocities": np.einsum("kl,plj->pkj", velocity, accel),
                "knot_angles": np.asarray(task.start) + np.einsum("kl,plj->pkj", angle, accel)}

    def states(self, genomes: np.ndarray, times: np.ndarray, task: Task
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact angles, velocities and accelerations of a batch of genomes.

        Args:
            genomes: shape (P, D).
            times: sample times in s within [0, T], shape (S,) (shared) or (P, S).
            task: the task.

        Returns:
            (q, qd, qdd), each of shape (P, S, J), in rad, rad/s, rad/s^2.
        """
        plan = dense_plan(self, task)
        accel = self._accelerations(genomes, task)[0]
        times = np.asarray(times, dtype=float)
        if times.shape == (task.steps + 1,) and np.array_equal(times, task.times):
            bases = grid_bases(self, task)      # the task's grid: every generation's
        else:
            bases = _basis(plan.knot_times, plan.knot_velocity, plan.knot_angle, times,
                           plan.left, plan.right)
        q, qd, qdd = (_apply_basis(b, accel) for b in bases)
        return np.asarray(task.start) + q, qd, qdd

    def _accelerations(self, genomes: np.ndarray, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """The genes plus the affine correction at the genes' times, (P, G, J) in rad/s^2, and
        that correction (alpha in rad/s^2, beta in rad/s^3), (P, 2, J): the one that ends the
        motion at rest at the end posture."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        plan = dense_plan(self, task)
        accel = genomes.reshape(genomes.shape[0], -1, task.n_joints)
        residual = np.stack([-plan.knot_velocity[-1] @ accel,
                             task.displacement - plan.knot_angle[-1] @ accel], axis=1)
        correction = np.einsum("ab,pbj->paj", plan.end_inverse, residual)
        return (accel + correction[:, :1] + correction[:, 1:] * plan.gene_times[None, :, None],
                correction)

    def quadrature(self, genomes: np.ndarray, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Nodes and weights (S,), shared by all genomes: ``quadrature_order`` Gauss-Legendre
        nodes on every knot interval, plus the knots (weight zero)."""
        return gauss_legendre(self.knot_times(task), self.quadrature_order)

    def evaluate(self, genomes: np.ndarray, task: Task, robot: Arm,
                 threads: int | None = None) -> Evaluation:
        """Work (P, J) in J and peak torques (P, J) in Nm on the family's own quadrature.

        With numba, in one compiled pass per genome (:func:`evaluate_dense`); without, by
        :meth:`states` at the :meth:`quadrature`'s nodes and
        :func:`search.dynamics.quadrature.evaluate_states`, the reference (the two agree to
        ~1e-13 relative). ``threads``: numba threads (None: numba's default); the results do
        not depend on it.
        """
        if not numba_available():
            return evaluate_chunked(self, genomes, task, robot)
        return evaluate_dense(self, genomes, task, robot, threads=threads)

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles on the task's grid, shape (P, N + 1, J), for the grid evaluators."""
        return self.states(genomes, task.times, task)[0]



# --------------------------------------------------------------------------------------------
# The compiled evaluation: a plan per (family, task), then one pass per genome
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DensePlan:
    """What the evaluation of any genome of a dense family on a task shares: built once.

    M = knots + 2 knots, S = (M - 1) rule_size(quadrature_order) nodes. Arrays are read-only.

    Attributes:
        knot_times: (M,) in s, :meth:`DenseSpline.knot_times`.
        knot_velocity, knot_angle: (M, G) each, the knots' (V, Q) of :func:`_knot_integrals`
            for G = :meth:`DenseSpline.genes_per_joint` genes a joint.
        gene_times: (G,) in s, :meth:`DenseSpline.gene_times`.
        left, right: (M - 1,) int64 each, :func:`gene_map`'s genes at each interval's ends.
        end_inverse: (2, 2), the inverse of the end-condition system: the affine correction
            alpha + beta t (alpha in rad/s^2, beta in rad/s^3) of accelerations that end at
            velocity v and angle change c away from rest at the end posture is
            end_inverse @ (-v, D - c).
        nodes, weights: (S,) each in s, :meth:`DenseSpline.quadrature`.
        node_interval: (S,) int64, the knot interval k of each node.
        node_powers: (S, 3), (tau, tau^2 / 2, tau^3 / 6) in s, s^2, s^3 of each node's offset
            tau = t - t_k: the node's state is the local cubic
            q = q_k + v_k tau + a_k tau^2/2 + slope_k tau^3/6.
    """

    knot_times: np.ndarray
    knot_velocity: np.ndarray
    knot_angle: np.ndarray
    gene_times: np.ndarray
    left: np.ndarray
    right: np.ndarray
    end_inverse: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    node_interval: np.ndarray
    node_powers: np.ndarray


@functools.lru_cache(maxsize=32)
def dense_plan(family: DenseSpline, task: Task) -> DensePlan:
    """The :class:`DensePlan` of a family on a task, computed on first use and then reused.

    A memo of a pure function of its (frozen, hashable) arguments: the plan depends on the
    family's knots, end density and quadrature order and on the task's duration and grid (the
    grid for :meth:`DenseSpline.knot_times`'s check), never on a genome.
    """
    times = family.knot_times(task)
    left, right = gene_map(times.size, family.jumps)
    velocity, angle = _knot_integrals(times, left, right)
    duration = times[-1]
    # alpha + beta t added to the accelerations adds alpha T + beta T^2/2 to the final
    # velocity and alpha T^2/2 + beta T^3/6 to the final angle: solve for rest at the end.
    system = np.array([[duration, duration**2 / 2], [duration**2 / 2, duration**3 / 6]])
    nodes, weights = gauss_legendre(times, family.quadrature_order)
    interval, tau = _knot_offsets(times, nodes)
    powers = np.stack([tau, tau**2 / 2, tau**3 / 6], axis=1)
    return DensePlan(knot_times=read_only(times), knot_velocity=read_only(velocity),
                     knot_angle=read_only(angle), gene_times=read_only(family.gene_times(task)),
                     left=read_only(left, np.int64), right=read_only(right, np.int64),
                     end_inverse=read_only(np.linalg.inv(system)), nodes=read_only(nodes),
                     weights=read_only(weights),
                     node_interval=read_only(interval, np.int64),
                     node_powers=read_only(powers))


@functools.lru_cache(maxsize=8)
def grid_bases(family: DenseSpline, task: Task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The angle, velocity and acceleration bases (N + 1, G) of :func:`_basis` on the task's
    grid, read-only: a memo like :func:`dense_plan` (the problem's joint-limit check asks for
    the states there every generation)."""
    plan = dense_plan(family, task)
    return tuple(read_only(b) for b in _basis(plan.knot_times, plan.knot_velocity,
                                               plan.knot_angle, task.times, plan.left,
                                               plan.right))


def evaluate_dense(family: DenseSpline, genomes: np.ndarray, task: Task, robot: Arm,
                   threads: int | None = None) -> Evaluation:
    """Work and peak torques of dense-family genomes, in one compiled pass per genome (numba).

    What ``evaluate_states(*family.states(genomes, nodes, task), weights, robot)`` computes on
    the family's quadrature: with the genome-independent part from :func:`dense_plan`, each
    genome's knot accelerations get their affine correction, the knot velocities and angles
    come by the recurrence of :func:`_knot_integrals`, and at each node the local cubic gives
    (q, qd, qdd), into the genome's scratch rows; the torques (closed form on the paper's
    model, RNE on any other planar arm) and the running work and peak follow, with no
    (P, S, J) array. On a spatial arm the states of a chunk of genomes (``CHUNK_SAMPLES``
    nodes) go to its compiled RNE (:func:`search.dynamics.rne_kernels.
    evaluate_states_rne_fused`). The same values as the numpy path to ~1e-13 relative (the knot
    states are summed in another order, sin and cos rounded otherwise). Genomes are spread over
    threads in blocks, each computed by one thread in node order: the results do not depend on
    ``threads``.

    Args:
        family: the dense family.
        genomes: (P, D), D = family.n_genes(J). Never written to.
        task: the task.
        robot: the arm, J = the task's joints.
        threads: numba threads for this call (None: numba's default; 1: the calling thread).

    Returns:
        An :class:`Evaluation`: work (P, J) in J and peak_torque (P, J) in Nm.

    Raises:
        ImportError: numba is not installed.
        ValueError: genomes of another length, an arm of another J, or threads out of range.
    """
    genomes = _checked(family, genomes, task, robot)
    n_joints = task.n_joints
    plan = dense_plan(family, task)
    arguments = _motion_arguments(plan, genomes, task)
    if isinstance(robot, SpatialArm):
        # A spatial arm: the states by chunks of genomes, then its own compiled kernel.
        step = max(1, CHUNK_SAMPLES // plan.nodes.size)
        works, peaks = [], []
        for begin in range(0, genomes.shape[0], step):
            states = run_kernel(_dense_states_parallel, _dense_states_serial,
                                (arguments[0][begin:begin + step],) + arguments[1:], threads)
            part = rne_kernels.evaluate_states_rne_fused(*states, plan.weights, robot,
                                                         threads=threads)
            works.append(part.work)
            peaks.append(part.peak_torque)
        if not works:
            return Evaluation(work=np.empty((0, n_joints)), peak_torque=np.empty((0, n_joints)))
        return Evaluation(work=np.concatenate(works), peak_torque=np.concatenate(peaks))
    work, peak, *_ = run_kernel(_dense_parallel, _dense_serial,
                                arguments + (plan.weights,) + rne_kernels.dynamics_arguments(robot)
                                + (False,), threads)
    return Evaluation(work=work, peak_torque=peak)


def dense_node_values(family: DenseSpline, genomes: np.ndarray, task: Task, robot: Arm,
                      threads: int | None = None) -> tuple[Evaluation, np.ndarray, np.ndarray,
                                                           np.ndarray]:
    """:func:`evaluate_dense` and, from the same pass, the states and torques at the nodes.

    On a spatial arm the states of all genomes at the nodes come from the compiled states
    kernel, then the arm's generated kernel computes the work, the peaks and the torques
    together (:func:`search.dynamics.spatial_kernels.evaluate_states_with_torques`).

    Returns:
        (the evaluation, angles q in rad, speeds qd in rad/s, torques in Nm), the last three
        of shape (P, S, J) at the nodes of :meth:`DenseSpline.quadrature` (weights
        ``dense_plan(family, task).weights``): what ``family.states`` there and
        :func:`search.dynamics.inverse.torques` give, to rounding, and the evaluation's own
        integrands (the work is the weighted sum of |torque qd| in node order, bit for bit).

    Raises:
        ImportError: numba is not installed.
        ValueError: as :func:`evaluate_dense`.
    """
    genomes = _checked(family, genomes, task, robot)
    plan = dense_plan(family, task)
    arguments = _motion_arguments(plan, genomes, task)
    if isinstance(robot, SpatialArm):
        # The states at the nodes compiled, then the arm's own kernel keeping its torques: the
        # states and sums of evaluate_dense's spatial path (each genome alone, so the same bits
        # whatever its chunks).
        angle, speed, acceleration = run_kernel(_dense_states_parallel, _dense_states_serial,
                                                arguments, threads)
        result, torque = spatial_kernels.evaluate_states_with_torques(
            angle, speed, acceleration, plan.weights, robot, threads=threads)
        return result, angle, speed, torque
    work, peak, angle, speed, torque = run_kernel(
        _dense_parallel, _dense_serial,
        arguments + (plan.weights,) + rne_kernels.dynamics_arguments(robot) + (True,), threads)
    return Evaluation(work=work, peak_torque=peak), angle, speed, torque


def _motion_arguments(plan: DensePlan, genomes: np.ndarray, task: Task) -> tuple:
    """The compiled kernels' arguments that give each genome's motion at the plan's nodes
    (the states kernels take these alone; the evaluation kernels then the weights and the
    arm's)."""
    return (read_only(genomes), plan.knot_times, plan.gene_times, plan.left, plan.right,
            read_only(plan.knot_velocity[-1]), read_only(plan.knot_angle[-1]), plan.end_inverse,
            read_only(np.asarray(task.start)), read_only(task.displacement),
            plan.node_interval, plan.node_powers)


def _checked(family: DenseSpline, genomes: np.ndarray, task: Task, robot: Arm) -> np.ndarray:
    """Genomes as a float (P, D) array fit for the family's kernels, or the error."""
    if not numba_available():
        raise ImportError("search.trajectories.dense's compiled evaluation needs numba; "
                          "DenseSpline.evaluate falls back to numpy without it")
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    n_joints = task.n_joints
    if genomes.ndim != 2 or genomes.shape[1] != family.n_genes(n_joints):
        raise ValueError(f"genomes must have shape (P, {family.n_genes(n_joints)}), got "
                         f"{genomes.shape}")
    if robot.n_joints != n_joints:
        raise ValueError(f"states of {n_joints} joints for a {robot.n_joints}-link arm")
    return genomes


if numba_available():
    from numba import njit, prange

    from search.dynamics.closed_form_kernels import (BLOCK, ROWS, _keep_nodes, _outputs,
                                                     _rows_work_peak as closed_rows_work_peak,
                                                     _store)
    from search.dynamics.rne_kernels import (_rows_work_peak as rne_rows_work_peak,
                                             _store_sums)

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _knot_cubics(genomes, p, n, knot_times, gene_times, left, right, end_velocity, end_angle,
                     end_inverse, start, displacement):  # pragma: no cover - compiled
        """Genome p's motion as local cubics: (M - 1, n, 4) of (q_k in rad, v_k in rad/s,
        a_k in rad/s^2, slope_k in rad/s^3) per knot interval k and joint: the genes plus the
        affine correction (as :meth:`DenseSpline.decode`), the knot velocities and angles by the
        recurrence of :func:`_knot_integrals`."""
        m = knot_times.shape[0]
        g = gene_times.shape[0]
        accel = np.empty((g, n))
        for k in range(g):
            for j in range(n):
                accel[k, j] = genomes[p, k * n + j]
        cubic = np.empty((m - 1, n, 4))
        for j in range(n):
            end_v = 0.0
            end_c = 0.0
            for k in range(g):
                end_v += end_velocity[k] * accel[k, j]
                end_c += end_angle[k] * accel[k, j]
            residual_v = -end_v
            residual_c = displacement[j] - end_c
            alpha = end_inverse[0, 0] * residual_v + end_inverse[0, 1] * residual_c
            beta = end_inverse[1, 0] * residual_v + end_inverse[1, 1] * residual_c
            for k in range(g):
                accel[k, j] = accel[k, j] + alpha + beta * gene_times[k]
            velocity = 0.0
            change = 0.0
            for k in range(m - 1):
                h = knot_times[k + 1] - knot_times[k]
                a0 = accel[left[k], j]
                a1 = accel[right[k], j]
                cubic[k, j, 0] = start[j] + change
                cubic[k, j, 1] = velocity
                cubic[k, j, 2] = a0
                cubic[k, j, 3] = (a1 - a0) / h
                change = change + h * velocity + h**2 * (a0 / 3 + a1 / 6)
                velocity = velocity + h * (a0 + a1) / 2
        return cubic

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _cubic_at(cubic, k, j, t1, t2, t3):  # pragma: no cover - compiled
        """(q, qd, qdd) of joint j on interval k at the node of powers (t1, t2, t3) (see
        :class:`DensePlan`)."""
        q0 = cubic[k, j, 0]
        v = cubic[k, j, 1]
        a = cubic[k, j, 2]
        slope = cubic[k, j, 3]
        return q0 + v * t1 + a * t2 + slope * t3, v + a * t1 + slope * t2, a + slope * t1

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _dense_walk(genomes, p, knot_times, gene_times, left, right, end_velocity, end_angle,
                    end_inverse, start, displacement, node_interval, node_powers, weights, mode,
                    coefficients, links, payload_mass, payload_inertia, gravity, rows, work, peak,
                    angle, speed, torque):  # pragma: no cover - compiled
        """Genome p's work and peaks into row p of work, peak (P, J): its states at the nodes
        into the scratch rows (``closed_form_kernels.ROWS``, J, S), then the dynamics and the
        sums there (``mode`` 0: the closed form's ``_rows_work_peak``, 1: the RNE's); and,
        where angle, speed, torque (P', S, J) have rows (P' = P), the nodes' q, qd and torques
        into row p of them."""
        n = start.shape[0]
        cubic = _knot_cubics(genomes, p, n, knot_times, gene_times, left, right, end_velocity,
                             end_angle, end_inverse, start, displacement)
        m = node_interval.shape[0]
        for j in range(n):
            for s in range(m):
                rows[0, j, s], rows[1, j, s], rows[2, j, s] = _cubic_at(
                    cubic, node_interval[s], j, node_powers[s, 0], node_powers[s, 1],
                    node_powers[s, 2])
        if mode == 0:
            sums = closed_rows_work_peak(rows, weights, m, coefficients)
            _store(sums, 1.0, p, work, peak)
        else:
            _store_sums(rne_rows_work_peak(rows, weights, m, links, payload_mass,
                                           payload_inertia, gravity), n, p, work, peak)
        if angle.shape[0]:
            _keep_nodes(rows, m, p, angle, speed, torque)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _dense_parallel(genomes, knot_times, gene_times, left, right, end_velocity, end_angle,
                        end_inverse, start, displacement, node_interval, node_powers, weights,
                        mode, coefficients, links, payload_mass, payload_inertia, gravity,
                        keep):  # pragma: no cover - compiled
        """(work, peak), each (P, J), of dense genomes (P, D), and with ``keep`` the nodes' q,
        qd and torques, each (P, S, J) ((0, S, J) without): blocks of genomes a task."""
        n_traj, n, m = genomes.shape[0], start.shape[0], node_interval.shape[0]
        work, peak, angle, speed, torque = _outputs(n_traj, n, m, keep)
        for block in prange((n_traj + BLOCK - 1) // BLOCK):
            rows = np.empty((ROWS, n, m))
            first = np.int64(block) * BLOCK  # prange's index is unsigned: one walker signature
            for p in range(first, min(first + BLOCK, n_traj)):
                _dense_walk(genomes, p, knot_times, gene_times, left, right, end_velocity,
                            end_angle, end_inverse, start, displacement, node_interval,
                            node_powers, weights, mode, coefficients, links, payload_mass,
                            payload_inertia, gravity, rows, work, peak, angle, speed, torque)
        return work, peak, angle, speed, torque

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _dense_serial(genomes, knot_times, gene_times, left, right, end_velocity, end_angle,
                      end_inverse, start, displacement, node_interval, node_powers, weights, mode,
                      coefficients, links, payload_mass, payload_inertia, gravity,
                      keep):  # pragma: no cover - compiled
        """:func:`_dense_parallel` on the calling thread only: fork safe."""
        n_traj, n, m = genomes.shape[0], start.shape[0], node_interval.shape[0]
        work, peak, angle, speed, torque = _outputs(n_traj, n, m, keep)
        rows = np.empty((ROWS, n, m))
        for p in range(n_traj):
            _dense_walk(genomes, p, knot_times, gene_times, left, right, end_velocity, end_angle,
                        end_inverse, start, displacement, node_interval, node_powers, weights,
                        mode, coefficients, links, payload_mass, payload_inertia, gravity, rows,
                        work, peak, angle, speed, torque)
        return work, peak, angle, speed, torque

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _dense_states_walk(genomes, p, knot_times, gene_times, left, right, end_velocity,
                           end_angle, end_inverse, start, displacement, node_interval, node_powers,
                           q, qd, qdd):  # pragma: no cover - compiled
        """Genome p's states at the plan's nodes into row p of q, qd, qdd (P, S, J)."""
        n = q.shape[2]
        cubic = _knot_cubics(genomes, p, n, knot_times, gene_times, left, right, end_velocity,
                             end_angle, end_inverse, start, displacement)
        for s in range(node_interval.shape[0]):
            k = node_interval[s]
            t1 = node_powers[s, 0]
            t2 = node_powers[s, 1]
            t3 = node_powers[s, 2]
            for j in range(n):
                q[p, s, j], qd[p, s, j], qdd[p, s, j] = _cubic_at(cubic, k, j, t1, t2, t3)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _dense_states_parallel(genomes, knot_times, gene_times, left, right, end_velocity,
                               end_angle, end_inverse, start, displacement, node_interval,
                               node_powers):  # pragma: no cover - compiled
        """(q, qd, qdd), each (P, S, J), of dense genomes (P, D) at the plan's nodes."""
        shape = (genomes.shape[0], node_interval.shape[0], start.shape[0])
        q, qd, qdd = np.empty(shape), np.empty(shape), np.empty(shape)
        for row in prange(genomes.shape[0]):
            p = np.int64(row)  # prange's index is unsigned: one walker signature
            _dense_states_walk(genomes, p, knot_times, gene_times, left, right, end_velocity,
                               end_angle, end_inverse, start, displacement, node_interval,
                               node_powers, q, qd, qdd)
        return q, qd, qdd

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _dense_states_serial(genomes, knot_times, gene_times, left, right, end_velocity, end_angle,
                             end_inverse, start, displacement, node_interval,
                             node_powers):  # pragma: no cover - compiled
        """:func:`_dense_states_parallel` on the calling thread only: fork safe."""
        shape = (genomes.shape[0], node_interval.shape[0], start.shape[0])
        q, qd, qdd = np.empty(shape), np.empty(shape), np.empty(shape)
        for p in range(genomes.shape[0]):
            _dense_states_walk(genomes, p, knot_times, gene_times, left, right, end_velocity,
                               end_angle, end_inverse, start, displacement, node_interval,
                               node_powers, q, qd, qdd)
        return q, qd, qdd
