"""The dense-spline family (:class:`DenseSpline`, ``dense``): each joint a cubic spline in time.

Its knots' times crowd towards t = 0 and t = T, where a low-work motion's pushes happen; its genes
are the joints' accelerations at the knots, which CMA-ES can drive (knot angles 0.2 s apart
cannot). Like :class:`search.trajectories.spline.ViaSpline` it gives exact states at any time and
integrates its work on its own Gauss-Legendre quadrature; :mod:`search.trajectories.spline` says
why there are two such families and how their gene bounds scale with the task,
:mod:`search.trajectories.protocol` what each family gives.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from search.dynamics.evaluation import Evaluation
from search.dynamics.arm import Arm
from search.dynamics.quadrature import gauss_legendre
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


def _knot_integrals(knot_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and angle changes at the knots of a piecewise-linear acceleration, from rest.

    Returns:
        (V, Q), each of shape (M, M) for M knots: with accelerations m at the knots (linear in
        between), the velocity at knot k is V[k] @ m and the angle change since t_0 is Q[k] @ m.
    """
    h = np.diff(knot_times)
    n = knot_times.size
    velocity, angle = np.zeros((n, n)), np.zeros((n, n))
    unit = np.eye(n)
    for k in range(n - 1):  # a loop over knots, once per call
        velocity[k + 1] = velocity[k] + h[k] * (unit[k] + unit[k + 1]) / 2
        angle[k + 1] = angle[k] + h[k] * velocity[k] + h[k] ** 2 * (unit[k] / 3 + unit[k + 1] / 6)
    return velocity, angle


def acceleration_basis(knot_times: np.ndarray, x: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matrices from knot accelerations to angle change, velocity and acceleration at times x.

    The acceleration is linear between knots (so the motion is a C2 cubic spline), the motion
    starts at rest at t_0 and times beyond the last knot continue its last piece.

    Args:
        knot_times: increasing knot times in s, shape (M,).
        x: evaluation times in s, shape (...,).

    Returns:
        (B0, B1, B2), each of shape (..., M): q(x) - q(t_0) = B0 @ m, qd(x) = B1 @ m,
        qdd(x) = B2 @ m for knot accelerations m.
    """
    velocity, angle = _knot_integrals(knot_times)
    unit = np.eye(knot_times.size)
    x = np.asarray(x, dtype=float)
    index = np.clip(np.searchsorted(knot_times, x, side="right") - 1, 0, knot_times.size - 2)
    h = (knot_times[index + 1] - knot_times[index])[..., None]
    tau = (x - knot_times[index])[..., None]
    left, right = unit[index], unit[index + 1]
    slope = (right - left) / h                              # d qdd / dt on the piece
    b2 = left + slope * tau
    b1 = velocity[index] + left * tau + slope * tau**2 / 2
    b0 = angle[index] + velocity[index] * tau + left * tau**2 / 2 + slope * tau**3 / 6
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

    Attributes:
        knots: interior knots per joint.
        end_density: ratio of the middle knot spacing to the end spacing.
        accel_swing: half-width of the bounds, see above.
        min_interval_steps: the fewest time steps of the task's grid in the shortest knot
            interval (the family's own quadrature does not need them; grid-based cross-checks
            on the task's grid do).
        quadrature_order: Gauss-Legendre nodes per knot interval.
    """

    knots: int = 24
    end_density: float = 8.0
    accel_swing: float = 8.0
    min_interval_steps: int = 2
    quadrature_order: int = 6
    name: str = field(default="dense", compare=False)

    def __post_init__(self) -> None:
        if self.knots < 1:
            raise ValueError("knots must be at least 1")
        if self.end_density < 1:
            raise ValueError("end_density must be at least 1")

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""
        return (self.knots + 2) * n_joints

    def gene_names(self, n_joints: int) -> list[str]:
        return [f"knot{k}_accel_theta{i + 1}" for k in range(self.knots + 2)
                for i in range(n_joints)]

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

    def bounds(self, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each of shape (D,), from the task's postures and T."""
        h = np.diff(self.knot_times(task))
        spacing = np.concatenate([h[:1], (h[:-1] + h[1:]) / 2, h[-1:]])
        half = self.accel_swing * swing_scale(task) / (task.duration * spacing)
        half = np.repeat(half, task.n_joints)
        return -half, half

    def initial_genome(self, task: Task, path: np.ndarray | None = None) -> np.ndarray:
        """The knot accelerations of a smooth motion along the straight line (or ``path``).

        The motion: the cubic spline through the path's postures at the knot times, under a
        trapezoidal time law with linear ramps of T/20 (so it starts and stops smoothly).

        Args:
            task: the task.
            path: optional postures (M, J) in rad, at equally spaced values of the path
                parameter, traversed at constant parameter speed (e.g. a geodesic sampled at
                equal times); None for the straight line.

        Returns:
            The genome, shape (D,), clipped to the bounds.
        """
        times = self.knot_times(task)
        ramp = np.full((1, task.n_joints), task.duration / 20)
        shape = np.ones((1, task.n_joints, 2))
        progress = time_law(times, task.duration, ramp, ramp, shape, shape)[0][0, :, 0]
        angles = path_points(path, task, progress)
        angles[[0, -1]] = task.start, task.end
        low, high = self.bounds(task)
        return np.clip((curvature_map(times, "clamped") @ angles).ravel(), low, high)

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """Named parameters of a batch of genomes (P, D).

        Returns:
            ``knot_times`` (M,) in s, M = knots + 2, ends included; ``knot_accelerations``
            (P, M, J) in rad/s^2, the genes plus the affine correction; ``correction`` (P, 2, J),
            its (alpha in rad/s^2, beta in rad/s^3); ``knot_velocities`` (P, M, J) in rad/s and
            ``knot_angles`` (P, M, J) in rad of the resulting motion.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        n_traj, n_joints = genomes.shape[0], task.n_joints
        times = self.knot_times(task)
        accel = genomes.reshape(n_traj, times.size, n_joints)
        velocity, angle = _knot_integrals(times)
        duration = times[-1]
        # alpha + beta t added to the accelerations adds alpha T + beta T^2/2 to the final
        # velocity and alpha T^2/2 + beta T^3/6 to the final angle: solve for rest at the end.
        system = np.array([[duration, duration**2 / 2], [duration**2 / 2, duration**3 / 6]])
        residual = np.stack([-velocity[-1] @ accel, task.displacement - angle[-1] @ accel],
                            axis=1)                                           # (P, 2, J)
        correction = np.einsum("ab,pbj->paj", np.linalg.inv(system), residual)
        accel = accel + correction[:, :1] + correction[:, 1:] * times[None, :, None]
        return {"knot_times": times, "knot_accelerations": accel, "correction": correction,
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
        p = self.decode(genomes, task)
        accel = p["knot_accelerations"]
        b0, b1, b2 = acceleration_basis(p["knot_times"], times)
        q, qd, qdd = (_apply_basis(b, accel) for b in (b0, b1, b2))
        return np.asarray(task.start) + q, qd, qdd

    def quadrature(self, genomes: np.ndarray, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Nodes and weights (S,), shared by all genomes: ``quadrature_order`` Gauss-Legendre
        nodes on every knot interval, plus the knots (weight zero)."""
        return gauss_legendre(self.knot_times(task), self.quadrature_order)

    def evaluate(self, genomes: np.ndarray, task: Task, robot: Arm) -> Evaluation:
        """Work (P, J) in J and peak torques (P, J) in Nm on the family's own quadrature."""
        return evaluate_chunked(self, genomes, task, robot)

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles on the task's grid, shape (P, N + 1, J), for the grid evaluators."""
        return self.states(genomes, task.times, task)[0]

