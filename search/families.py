"""Trajectory families: the paper's four fixed techniques and the genome-driven families.

Every generator is batch first: it returns joint angles of shape (P, N + 1, J) in rad on the
task's time grid, with no Python loop over trajectories or samples.

Blended via-point paths
-----------------------
The linear, bilinear and multi-segment trajectories share one construction. Take the piecewise
linear path through knots (tau_0, theta_0), ..., (tau_M, theta_M), held constant before tau_0 and
after tau_M, with tau_0 = b/2 and tau_M = T - b/2, and average it over a sliding window of width b
(the blend duration). Each corner becomes a parabolic blend of duration b centred on its knot, so:

* the motion starts at rest at t = 0 and arrives at rest at t = T, at the exact end postures;
* the accelerations are bounded (piecewise constant), the velocities continuous;
* with no interior knot it is the classic linear segment with parabolic blends, and with
  b = T/2 it is exactly the paper's a+a- technique (eq. 7 with p = 1/2);
* an interior corner is cut (the path passes near, not through, an interior knot), as in
  Craig's via-point scheme.

The window average of the path is computed in closed form from its antiderivative.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .spline import DenseSpline, ViaSpline
from .task import Task


def _ramp_integral(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Antiderivative, from -inf, of the ramp clip(x, a, b) - a (a < b), elementwise."""
    u = np.clip(x, a, b)
    return 0.5 * (u - a) ** 2 + (b - a) * np.maximum(x - b, 0.0)


def blended_path(t: np.ndarray, knot_times: np.ndarray, knot_values: np.ndarray,
                 blend: np.ndarray) -> np.ndarray:
    """Window-averaged piecewise-linear paths (see the module docstring).

    Args:
        t: sample times in s, shape (N + 1,).
        knot_times: increasing knot times in s, shape (P, M + 1); the first is blend/2, the last
            T - blend/2.
        knot_values: joint angles at the knots in rad, shape (P, M + 1, J).
        blend: blend duration b in s, shape (P,).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    half = (0.5 * blend)[:, None]
    later, earlier = t[None, :] + half, t[None, :] - half
    q = np.repeat(knot_values[:, :1, :], t.shape[0], axis=1)
    for j in range(knot_times.shape[1] - 1):  # loop over segments (few), never over samples
        a, b = knot_times[:, j:j + 1], knot_times[:, j + 1:j + 2]
        slope = (knot_values[:, j + 1] - knot_values[:, j]) / (b - a)  # (P, J) rad/s
        fraction = (_ramp_integral(later, a, b) - _ramp_integral(earlier, a, b)) / (2 * half)
        q += fraction[:, :, None] * slope[:, None, :]
    return q


def _straight(task: Task, shape: np.ndarray) -> np.ndarray:
    """theta_0 + s(t) (theta_F - theta_0) for a normalised time law s of shape (N + 1,)."""
    return (np.asarray(task.start) + shape[:, None] * task.displacement)[None]


def accel_decel(task: Task) -> np.ndarray:
    """The paper's a+a- technique (eq. 7, p = 1/2): constant acceleration, then deceleration.

    Returns:
        Joint angles in rad, shape (1, N + 1, J).
    """
    s = task.times / task.duration
    return _straight(task, np.where(s <= 0.5, 2 * s**2, 1 - 2 * (1 - s) ** 2))


def cos_var(task: Task) -> np.ndarray:
    """The paper's cos_var technique (eq. 8). Returns shape (1, N + 1, J) in rad."""
    return _straight(task, 0.5 * (1 - np.cos(np.pi * task.times / task.duration)))


def via_point_knots(task: Task, via_values: np.ndarray, blend: np.ndarray,
                    segment_weights: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knots of blended paths from the start posture through K via points to the end posture.

    Args:
        task: the task (postures, duration).
        via_values: interior knot angles in rad, shape (P, K, J); K may be 0.
        blend: blend duration in s, shape (P,), each in (0, T/2].
        segment_weights: relative durations of the K + 1 segments between tau_0 = b/2 and
            tau_M = T - b/2, shape (P, K + 1), positive; None means equal durations.

    Returns:
        (knot_times (P, K + 2) in s, knot_values (P, K + 2, J) in rad, blend (P,) in s): the
        arguments of :func:`blended_path`.
    """
    n_traj, n_via, _ = via_values.shape
    start = np.broadcast_to(np.asarray(task.start), (n_traj, 1, task.n_joints))
    end = np.broadcast_to(np.asarray(task.end), (n_traj, 1, task.n_joints))
    values = np.concatenate([start, via_values, end], axis=1)
    if segment_weights is None:
        segment_weights = np.ones((n_traj, n_via + 1))
    cumulative = np.concatenate(
        [np.zeros((n_traj, 1)), np.cumsum(segment_weights, axis=1)], axis=1)
    cumulative /= cumulative[:, -1:]
    first = 0.5 * blend[:, None]
    times = first + cumulative * (task.duration - 2 * first)
    return times, values, np.asarray(blend, dtype=float)


def via_point_path(task: Task, via_values: np.ndarray, blend: np.ndarray,
                   segment_weights: np.ndarray | None = None) -> np.ndarray:
    """Blended paths through via points (see :func:`via_point_knots` for the arguments).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    return blended_path(task.times, *via_point_knots(task, via_values, blend, segment_weights))


def linear(task: Task, blend_duration: float) -> np.ndarray:
    """The paper's linear technique: one segment with parabolic blends. Shape (1, N + 1, J)."""
    return via_point_path(task, np.zeros((1, 0, task.n_joints)), np.array([blend_duration]))


def bilinear(task: Task, midpoint: np.ndarray, blend_duration: float) -> np.ndarray:
    """The paper's bilinear technique: two blended segments through a midpoint at T/2.

    Args:
        midpoint: joint angles at T/2 in rad, shape (J,) or (P, J).

    Returns:
        Joint angles in rad, shape (P, N + 1, J).
    """
    mid = np.atleast_2d(np.asarray(midpoint, dtype=float))
    return via_point_path(task, mid[:, None, :], np.full(mid.shape[0], blend_duration))


@dataclass(frozen=True)
class MultiSegment:
    """K via points at equally spaced (or, optionally, searched) times, joined by blended lines.

    Gene layout of a genome (length ``n_genes``):

    * ``K * J`` via genes, via-major (via 1: joints 1..J, via 2: ...). Gene g of joint i places
      the via point at theta_i(0) + g (theta_i(T) - theta_i(0)), as in the paper's eq. 9, so
      g = 0 is the start angle, g = 1 the end angle, and values outside [0, 1] swing past them;
    * then, if ``blend_bounds`` is set, one gene: the blend duration in s;
    * then, if ``segment_weight_bounds`` is set, K + 1 genes: the relative durations of the
      segments (normalised to fill the time between the blends).

    K = 0 is the paper's linear technique, K = 1 its bilinear one.

    Attributes:
        via_points: K, the number of interior via points.
        via_bounds: (low, high) of every via gene, dimensionless fractions of the displacement.
        blend_duration: the blend duration in s when it is not a gene.
        blend_bounds: (low, high) of the blend gene in s, or None to keep ``blend_duration``.
        segment_weight_bounds: (low, high) of the segment-duration genes, or None for equal
            spacing.
    """

    via_points: int
    via_bounds: tuple[float, float] = (-1.0, 2.0)
    blend_duration: float = 0.64
    blend_bounds: tuple[float, float] | None = None
    segment_weight_bounds: tuple[float, float] | None = None
    name: str = field(default="multisegment", compare=False)

    def n_via_genes(self, n_joints: int) -> int:
        return self.via_points * n_joints

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""
        return (self.n_via_genes(n_joints) + (self.blend_bounds is not None)
                + (self.via_points + 1) * (self.segment_weight_bounds is not None))

    def gene_names(self, n_joints: int) -> list[str]:
        names = [f"via{k + 1}_theta{i + 1}" for k in range(self.via_points)
                 for i in range(n_joints)]
        if self.blend_bounds is not None:
            names.append("blend_duration")
        if self.segment_weight_bounds is not None:
            names += [f"segment{k + 1}_weight" for k in range(self.via_points + 1)]
        return names

    def bounds(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each of shape (D,)."""
        pairs = [self.via_bounds] * self.n_via_genes(n_joints)
        if self.blend_bounds is not None:
            pairs.append(self.blend_bounds)
        if self.segment_weight_bounds is not None:
            pairs += [self.segment_weight_bounds] * (self.via_points + 1)
        low, high = np.array(pairs, dtype=float).reshape(-1, 2).T
        return low, high

    def straight_line_genome(self, n_joints: int) -> np.ndarray:
        """The genome whose via points lie on the straight line: the linear technique."""
        fractions = np.repeat(np.arange(1, self.via_points + 1) / (self.via_points + 1), n_joints)
        extra = []
        if self.blend_bounds is not None:
            extra.append(self.blend_duration)
        if self.segment_weight_bounds is not None:
            extra += [1.0] * (self.via_points + 1)
        return np.concatenate([fractions, extra])

    def knots(self, genomes: np.ndarray, task: Task
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knot times (P, K + 2), knot angles (P, K + 2, J) and blends (P,) of a batch of genomes.

        Args:
            genomes: shape (P, D), see the class docstring for the layout. Never written to.
            task: the task.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        n_joints = task.n_joints
        n_via = self.n_via_genes(n_joints)
        fractions = genomes[:, :n_via].reshape(genomes.shape[0], self.via_points, n_joints)
        via = np.asarray(task.start) + fractions * task.displacement
        column = n_via
        if self.blend_bounds is not None:
            blend = genomes[:, column]
            column += 1
        else:
            blend = np.full(genomes.shape[0], self.blend_duration)
        weights = None
        if self.segment_weight_bounds is not None:
            weights = genomes[:, column:column + self.via_points + 1]
        return via_point_knots(task, via, blend, weights)

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """The named parameters of a batch of genomes (P, D), in SI units.

        Returns:
            ``via_angles`` (P, K, J) rad, ``blend_duration`` (P,) s, ``knot_times`` (P, K + 2)
            s (start and end knots included), ``knot_angles`` (P, K + 2, J) rad, and
            ``blend_windows`` (P, K + 2, 2) s: the interval of each parabolic blend.
        """
        times, values, blend = self.knots(genomes, task)
        half = 0.5 * blend[:, None]
        return {"via_angles": values[:, 1:-1], "blend_duration": blend, "knot_times": times,
                "knot_angles": values,
                "blend_windows": np.stack([times - half, times + half], axis=-1)}

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles for a batch of genomes.

        Args:
            genomes: shape (P, D), see the class docstring for the layout. Never written to.
            task: the task.

        Returns:
            Joint angles in rad, shape (P, N + 1, J).
        """
        return blended_path(task.times, *self.knots(genomes, task))


@dataclass(frozen=True)
class FamilyEntry:
    """A trajectory family as the config names it.

    Attributes:
        keys: the ``family`` keys of a config it reads (besides ``name``); the loader refuses
            any other one given a value of its own.
        build: the family from the config's ``family`` section (a ``FamilyConfig``).
        via_points: its number of via points when the config leaves ``via_points`` null.
    """

    keys: frozenset[str]
    build: Callable[[Any], Any]
    via_points: int | None = None


def _given(**values: Any) -> dict[str, Any]:
    """The keyword arguments the config sets (null keeps the family's own default)."""
    return {k: v for k, v in values.items() if v is not None}


def _via_point_family(config: Any) -> MultiSegment:
    return MultiSegment(via_points=config.via_points, via_bounds=config.via_bounds,
                        blend_duration=config.blend_duration, blend_bounds=config.blend_bounds,
                        segment_weight_bounds=config.segment_weight_bounds, name=config.name)


def _spline_family(config: Any) -> ViaSpline:
    return ViaSpline(**_given(via_points=config.via_points, swing=config.swing,
                              min_phase_steps=config.min_phase_steps,
                              max_phase_fraction=config.max_phase_fraction,
                              shape_bounds=config.shape_bounds))


def _dense_family(config: Any) -> DenseSpline:
    return DenseSpline(**_given(knots=config.knots, end_density=config.end_density,
                                accel_swing=config.accel_swing,
                                min_interval_steps=config.min_phase_steps))


#: The families a config may name (``family.name``): exactly these.
FAMILIES: dict[str, FamilyEntry] = {
    "bilinear": FamilyEntry(frozenset({"via_points", "via_bounds", "blend_duration",
                                       "blend_bounds", "segment_weight_bounds"}),
                            _via_point_family, via_points=1),
    "multisegment": FamilyEntry(frozenset({"via_points", "via_bounds", "blend_duration",
                                           "blend_bounds", "segment_weight_bounds"}),
                                _via_point_family, via_points=3),
    "spline": FamilyEntry(frozenset({"via_points", "swing", "min_phase_steps",
                                     "max_phase_fraction", "shape_bounds"}),
                          _spline_family, via_points=ViaSpline.via_points),
    "dense": FamilyEntry(frozenset({"knots", "end_density", "accel_swing", "min_phase_steps"}),
                         _dense_family),
}
