"""A search problem: robot + task + trajectory family, with objectives for whole generations.

Objectives: two totals of the measures of :mod:`search.dynamics.measures`, named by ``objectives``
(``search.dynamics.measures.OBJECTIVES``): by default the paper's pair, absolute work W against peak
torque. The first is the energy measure a run minimises (absolute work, positive work or the
squared-torque integral), the second the other axis of a front.

Constraints are kept beside the objectives, never folded into them: :class:`Objectives` holds
the objectives as computed and a violation per genome (0 where feasible), and the algorithms
apply Deb's rules to the pair (``search.algorithms.constraints``). The constraints:

* torque limits: per joint, max_t |Gamma_i| <= tau_max_i, the tighter of the robot's
  ``torque_limits`` and the run's ``torque_limit`` where both are given;
* joint limits (the robot's ``joint_limits``): low_i <= theta_i <= high_i at every sample of the
  task's grid (of the finer grid, for a re-evaluation with ``refine``);
* velocity limits (the robot's ``velocity_limits``): |thetadot_i| <= v_max_i at the same samples:
  the forward differences (theta_{k+1} - theta_k) / dt, k = 0..N-1, of the via-point families,
  the exact speeds of the analytic ones;
* non-finite torques.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np

from search.dynamics.inverse import (Evaluation, closed_form_applies, evaluate, measures, sampled_history, torque_history, torques)
from search.trajectories.protocol import (Family, KnotFamily, family_bounds, initial_genome,
                                          is_analytic, local_directions)
from search.dynamics.closed_form_kernels import evaluate_knots, numba_available
from search.dynamics.measures import DEFAULT_OBJECTIVES, OBJECTIVES, Measures, weighted_measures
from search.dynamics.arm import Arm
from search.trajectories.dense import DenseSpline, dense_node_values, dense_plan
from search.trajectories.spline import ViaSpline, evaluate_on_grid, via_node_values
from search.dynamics.quadrature import CHUNK_SAMPLES as STATE_CHUNK_SAMPLES, trapezoid_weights
from search.dynamics.task import Task

#: Samples per chunk of trajectories generated and evaluated at once (64 MiB of angles at J = 3).
CHUNK_SAMPLES = 1 << 21

#: The objectives computed by every evaluator (the others need all measures).
_BASIC = frozenset({"absolute_work", "peak_torque"})


@dataclass(frozen=True)
class Objectives:
    """Objectives of a generation of P genomes.

    Attributes:
        evaluation: per-joint absolute work W_i (J) and peak torques max_t |Gamma_i| (Nm), (P, J)
            each, as computed (whatever the objectives).
        violation: how far each genome is from feasible, shape (P,): the torque-limit excess
            sum_i max(0, peak_i - limit_i) in Nm plus the joint-limit excess
            sum_i max(0, max_t theta_i - high_i) + max(0, low_i - min_t theta_i) in rad plus
            the velocity-limit excess sum_i max(0, max_t |thetadot_i| - v_max_i) in rad/s; 0
            where feasible, infinite where the evaluation is not finite.
        measures: every measure (absolute and positive work, squared torque, peak torque), (P, J)
            each, when the objectives need more than W and the peaks; else None.
        names: the two objectives (keys of ``search.dynamics.measures.OBJECTIVES``): ``first``
            and ``second`` below are their values.
        nodes: the objectives' integrands at their nodes (:meth:`Problem.node_values`), for
            the algorithms that ask for them (``needs_nodes``); else None.
    """

    evaluation: Evaluation
    violation: np.ndarray
    measures: Measures | None = None
    names: tuple[str, str] = DEFAULT_OBJECTIVES
    nodes: "NodeValues | None" = None

    # cached_property: the runner, the archive and the algorithm each read these once per
    # generation; a frozen dataclass keeps them in its __dict__ like any attribute.
    @cached_property
    def feasible(self) -> np.ndarray:
        return _read_only(self.violation == 0)

    def total(self, name: str) -> np.ndarray:
        """The total of objective ``name`` as computed (feasible or not), shape (P,): a sum over
        joints, a maximum for ``peak_torque``."""
        if self.measures is not None:
            return self.measures.objective(name)
        if name == "absolute_work":
            return self.evaluation.total_work
        if name == "peak_torque":
            return self.evaluation.max_peak_torque
        raise ValueError(f"objective {name!r} needs every measure; these objectives hold only "
                         f"work and peaks")

    @cached_property
    def first(self) -> np.ndarray:
        """The first objective as computed (by default the total absolute work W in J), shape
        (P,): what single-objective searches minimise; meaningful where ``feasible``, +inf where
        the evaluation is not finite."""
        return self._finite(self.total(self.names[0]))

    @cached_property
    def second(self) -> np.ndarray:
        """The second objective as computed (by default max_i max_t |Gamma_i| in Nm), shape
        (P,), +inf where the evaluation is not finite."""
        return self._finite(self.total(self.names[1]))

    def matrix(self) -> np.ndarray:
        """(first, second objective) as shape (P, 2), for multi-objective selection; the
        violation decides between infeasible genomes, not these values."""
        return np.stack([self.first, self.second], axis=1)

    @staticmethod
    def _finite(values: np.ndarray) -> np.ndarray:
        # NaN (a diverged evaluation) would make every comparison false; +inf orders it last.
        return _read_only(np.where(np.isnan(values), np.inf, values))


@dataclass(frozen=True)
class NodeValues:
    """The integrands of the objectives at the nodes they sum over, for gradient-based steps.

    W_i = sum_s weights_s |power_si| and peak_i = max_s |torque_si| are the objectives exactly
    as :meth:`Problem.evaluate` computes them (the family's quadrature; for the via-point
    families the paper's forward differences on the task's grid, weights dt).

    Attributes:
        power: Gamma_i qd_i in W, shape (P, S, J).
        torque: Gamma_i in Nm, shape (P, S, J).
        angle: theta_i in rad, shape (P, S, J).
        weights: quadrature weights in s, shape (P, S) (zero for nodes that count only in the
            peak).
        torque_limits: the problem's per-joint limits on |Gamma_i| in Nm, (J,) (inf: none), or
            None.
        joint_limits: the robot's (low, high) angle of each joint in rad, (J, 2), or None.
        speed: thetadot_i in rad/s at the same nodes, shape (P, S, J) (the via-point families':
            the forward differences the torques use).
        speed_limits: the robot's limits on |thetadot_i| in rad/s, (J,) (inf: none), or None.
        angle_range, speed_range: where the limits are checked on the task's grid (the exact
            states of an analytic family, joint or velocity limits given): the least and the
            greatest angle (speed) over each node's cell, the grid's samples nearer to that
            node than to any other, and the node itself, each (low, high) of shape (P, S, J);
            None: at the nodes alone (the via-point families' nodes are the grid). A step that
            keeps every cell's extremes within the limits keeps the grid's samples there.
    """

    power: np.ndarray
    torque: np.ndarray
    angle: np.ndarray
    weights: np.ndarray
    torque_limits: np.ndarray | None = None
    joint_limits: np.ndarray | None = None
    speed: np.ndarray | None = None
    speed_limits: np.ndarray | None = None
    angle_range: tuple[np.ndarray, np.ndarray] | None = None
    speed_range: tuple[np.ndarray, np.ndarray] | None = None


def cell_extremes(node_times: np.ndarray, node_values: np.ndarray, sample_times: np.ndarray,
                  sample_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest value over each node's cell: the samples nearer to the node than
    to any other node (by time), and the node itself.

    Args:
        node_times: increasing node times in s, (S,) shared or (P, S) per genome.
        node_values: values at the nodes, (P, S, J).
        sample_times: increasing sample times in s, (N,).
        sample_values: values at the samples, (P, N, J).

    Returns:
        (low, high), each (P, S, J).
    """
    n_traj, n_nodes, n_joints = node_values.shape
    low, high = node_values.copy(), node_values.copy()
    if sample_times.size == 0 or n_nodes == 0:
        return low, high
    # Every genome's nodes on one time axis, genome p's times shifted by p steps wider than all
    # the times, so that one search finds each sample's nearest node among its own genome's.
    node_times = np.broadcast_to(node_times, (n_traj, n_nodes))
    earliest = min(float(node_times.min()), float(sample_times.min()))
    latest = max(float(node_times.max()), float(sample_times.max()))
    shift = (2.0 * (latest - earliest) + 1.0) * np.arange(n_traj)[:, None]
    middles = ((node_times[:, 1:] + node_times[:, :-1]) / 2 + shift).ravel()
    found = np.searchsorted(middles, (sample_times[None, :] + shift).ravel())
    # found counts the n_nodes - 1 middles of each earlier genome; its flat node index is
    # found + p (n_nodes per genome).
    cell = found + np.repeat(np.arange(n_traj), sample_times.size)
    starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])     # cells are contiguous
    owners = cell[starts]
    samples = sample_values.reshape(-1, n_joints)
    low_flat, high_flat = low.reshape(-1, n_joints), high.reshape(-1, n_joints)
    with np.errstate(invalid="ignore"):
        low_flat[owners] = np.minimum(low_flat[owners],
                                      np.minimum.reduceat(samples, starts, axis=0))
        high_flat[owners] = np.maximum(high_flat[owners],
                                       np.maximum.reduceat(samples, starts, axis=0))
    return low, high


def _read_only(values: np.ndarray) -> np.ndarray:
    """``values``, no longer writable: a cached array is shared by every reader."""
    values.flags.writeable = False
    return values


def _limits(*limits: tuple[float, ...] | None) -> np.ndarray | None:
    """The tightest of several per-joint limits (None: no limit), or None if none is given."""
    given = [np.asarray(limit, dtype=float) for limit in limits if limit is not None]
    return np.minimum.reduce(given) if given else None


@dataclass(frozen=True)
class Problem:
    """What a search optimises.

    Attributes:
        robot: the arm (1 to 6 links; its joint and torque limits are constraints).
        task: the manoeuvre and its grid.
        family: maps genomes (P, D) to trajectories (P, N + 1, J)
            (``search.trajectories.protocol``).
        torque_limit: per-joint limits on |Gamma_i| in Nm, or None; combined with the robot's
            ``torque_limits`` (the tighter applies).
        threads: evaluator threads (None: all cores); results do not depend on it.
        objectives: the two objectives, keys of ``search.dynamics.measures.OBJECTIVES``.
    """

    robot: Arm
    task: Task
    family: Family
    torque_limit: tuple[float, ...] | None = None
    threads: int | None = None
    objectives: tuple[str, str] = field(default=DEFAULT_OBJECTIVES)

    def __post_init__(self) -> None:
        names = tuple(self.objectives)
        if len(names) != 2 or any(name not in OBJECTIVES for name in names):
            raise ValueError(f"objectives must be two of {', '.join(OBJECTIVES)}, got {names}")
        object.__setattr__(self, "objectives", names)

    @property
    def analytic(self) -> bool:
        """True for families with exact states and a quadrature of their own (spline, dense);
        False for the others (the via-point families), evaluated on the task's grid by the
        paper's forward differences."""
        return is_analytic(self.family)

    @property
    def n_genes(self) -> int:
        return self.family.n_genes(self.task.n_joints)

    @property
    def gene_names(self) -> list[str]:
        return self.family.gene_names(self.task.n_joints)

    @property
    def torque_limits(self) -> np.ndarray | None:
        """Per-joint limits on max_t |Gamma_i| in Nm, shape (J,): the tighter of the robot's and
        ``torque_limit`` (inf for a joint neither limits); None when neither gives any."""
        return _limits(self.torque_limit, self.robot.torque_limits)

    @property
    def velocity_limits(self) -> np.ndarray | None:
        """The robot's limits on |thetadot_i| in rad/s, shape (J,) (inf: none), or None."""
        limits = getattr(self.robot, "velocity_limits", None)
        return None if limits is None else np.array(limits, dtype=float)

    @property
    def _samples_checked(self) -> bool:
        """Whether a constraint is checked on the angles or speeds at the grid's samples."""
        return self.robot.joint_limits is not None or self.velocity_limits is not None

    @property
    def needs_measures(self) -> bool:
        """Whether an objective needs more than absolute work and peak torques."""
        return not set(self.objectives) <= _BASIC

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each (D,); the analytic families' scale with the task,
        and with gravity the dense family's reach the accelerations of the arm let go at the
        rest postures (:meth:`rest_accelerations`)."""
        if isinstance(self.family, DenseSpline) and self.robot.has_gravity:
            return self.family.bounds(self.task, self.rest_accelerations())
        return family_bounds(self.family, self.task)

    def step_directions(self) -> np.ndarray | None:
        """The family's local gene directions (``local_directions``, if it has them) in
        normalised genes (gene - low) / span, each column scaled to a largest change of 1:
        shape (D, K); None for a family without them (the genes themselves are the
        directions)."""
        directions = local_directions(self.family, self.task)
        if directions is None:
            return None
        low, high = self.bounds()
        span = np.where(high > low, high - low, 1.0)
        normalised = directions / span[:, None]
        return normalised / np.abs(normalised).max(axis=0)

    def direction_nodes(self, directions: np.ndarray | None) -> np.ndarray | None:
        """Which of the objectives' nodes each of the step directions (D, K) changes: shape
        (K, S), True where a step along direction k changes node s's angle, speed or torque
        (:meth:`node_values`; a node's torque depends on its own state only). Measured once,
        by one step of 1e-3 along each direction from the straight line: a change below
        ``1e-8`` of the direction's largest is rounding (the dense family's bumps leave
        the motion exactly as it was outside their four knot intervals). None for None."""
        if directions is None:
            return None
        low, high = self.bounds()
        span = np.where(high > low, high - low, 1.0)
        start = (self.initial_genome() - low) / span
        stencil = np.vstack([start, start + 1e-3 * directions.T])
        nodes = self.node_values(low + stencil * span)
        changed = np.zeros((directions.shape[1], nodes.angle.shape[1]), dtype=bool)
        for values in (v for v in (nodes.angle, nodes.speed, nodes.torque) if v is not None):
            change = np.abs(values[1:] - values[0]).max(axis=2)               # (K, S)
            changed |= change > 1e-8 * change.max(axis=1, keepdims=True)
        return changed

    def rest_accelerations(self) -> np.ndarray:
        """|A(q)^-1 G(q)| per joint in rad/s^2, the larger at the start and end postures, shape
        (J,): how fast the arm, held at rest by its weight's torques G, would accelerate if let
        go. With gravity a motion whose peak torque is below the weight's must start (and end)
        with accelerations of this order: the time scale is the arm's, not the task's."""
        n_joints = self.task.n_joints
        postures = np.stack([self.task.start, self.task.end]).astype(float)     # (2, J)
        q = np.repeat(postures[:, None, :], n_joints + 1, axis=1)              # (2, J + 1, J)
        qdd = np.zeros_like(q)
        qdd[:, 1:] = np.eye(n_joints)
        with np.errstate(all="ignore"):
            tau = torques(q, np.zeros_like(q), qdd, self.robot)               # (2, J + 1, J)
        weight = tau[:, 0]                                                       # G(q), (2, J)
        inertia = np.swapaxes(tau[:, 1:] - weight[:, None, :], 1, 2)             # A(q), (2, J, J)
        return np.abs(np.linalg.solve(inertia, weight[..., None])[..., 0]).max(axis=0)

    def initial_genome(self, smooth: bool = False) -> np.ndarray:
        """A sensible genome to start a local search from: the straight line; with ``smooth``,
        for the families that have one (dense), under a smooth time law of low peak
        acceleration (:meth:`search.trajectories.dense.DenseSpline.initial_genome`)."""
        if smooth and isinstance(self.family, DenseSpline):
            return self.family.initial_genome(self.task, smooth=True)
        return initial_genome(self.family, self.task)

    def geodesic_genome(self, say: Callable[[str], None] | None = None) -> np.ndarray | None:
        """A start for the lowest work, for the families that have one (dense) on arms without
        gravity (else None): the geodesic of the arm's kinetic-energy metric (``search
        bound``'s, the path of the lowest-work motion's torque-free coast) under the smooth
        time law of :meth:`initial_genome`. On a large move that path lies far from the
        straight line (a held-out 3-link arm moving 110, 70 and 90 deg in 5 s: slp's lowest
        work from the straight line ended at 1.10x the collocation optimum, from this 1.01x).
        With gravity the lowest-work motion is no coast along it (the potential energy pays
        for part of the motion, and many motions do about the net work): on the Panda example
        its lowest work was 0.5 % lower from it, but the front that went on from there was up
        to 7 % worse in its middle."""
        if not isinstance(self.family, DenseSpline) or self.robot.has_gravity:
            return None
        if say is not None:      # a few seconds on a 4-link arm
            say("the geodesic of the arm's metric (the lowest-work stage's second start) ...")
        from search.dynamics.bound import arm_geodesic
        geodesic = arm_geodesic(self.robot, tuple(self.task.start), tuple(self.task.end))
        return self.family.initial_genome(self.task, path=geodesic.path, smooth=True)

    def decode(self, genomes: np.ndarray) -> dict[str, np.ndarray]:
        """The named parameters of genomes (P, D): the family's own ``decode``."""
        return self.family.decode(np.atleast_2d(np.asarray(genomes, dtype=float)), self.task)

    def trajectories(self, genomes: np.ndarray, refine: int = 1) -> np.ndarray:
        """Joint angles (P, N * refine + 1, J) in rad for genomes (P, D)."""
        task = self.task if refine == 1 else self.task.refined(refine)
        return self.family.trajectories(genomes, task)

    def history(self, genome: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`histories` of one genome (D,): arrays of shape (1, N + 1, J)."""
        return self.histories(np.asarray(genome, dtype=float)[None])

    def histories(self, genomes: np.ndarray) -> dict[str, np.ndarray]:
        """Time histories of genomes (P, D) on the task's whole grid, t_k = k dt, k = 0..N: the
        one source of the history CSVs, the figures and the explorer.

        Analytic families (spline, dense): their exact states at the samples. Via-point
        families: the paper's forward differences, the objective's own, completed at k = N-1, N
        by the rest the families end in at T (``search.dynamics.inverse.sampled_history``).

        Returns:
            ``t`` (s, (N + 1,)), and ``q`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2),
            ``torque`` (Nm), ``power`` (W), each (P, N + 1, J).
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        if not self.analytic:
            return sampled_history(self.trajectories(genomes), self.task.dt, self.robot)
        q, qd, qdd = self.family.states(genomes, self.task.times, self.task)
        torque = torques(q, qd, qdd, self.robot)
        return {"t": self.task.times, "q": q, "qd": qd, "qdd": qdd, "torque": torque,
                "power": torque * qd}

    def node_values(self, genomes: np.ndarray) -> NodeValues:
        """The objectives' integrands at their nodes for genomes (P, D) (:class:`NodeValues`).

        The dense and via-spline families, with numba: from their compiled pass
        (:meth:`_compiled_nodes`, the evaluation's own torques); otherwise the family's
        quadrature and states in numpy, then :func:`search.dynamics.inverse.torques` (the same
        values to rounding)."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        compiled = self._compiled_nodes(genomes)
        if compiled is not None:
            return compiled[1]
        with np.errstate(all="ignore"):
            if self.analytic:
                times, weights = self.family.quadrature(genomes, self.task)
                q, qd, qdd = self.family.states(genomes, times, self.task)
                torque = torques(q, qd, qdd, self.robot)
                weights = np.broadcast_to(weights, q.shape[:2])
                power, angle, speed = torque * qd, q, qd
            else:
                history = torque_history(self.trajectories(genomes), self.task.dt, self.robot)
                power, torque, angle = history["power"], history["torque"], history["q"]
                speed = history["qd"]
                weights = np.full(angle.shape[:2], self.task.dt)
        return self._node_values(power, torque, angle, speed, weights)

    def _node_values(self, power: np.ndarray, torque: np.ndarray, angle: np.ndarray,
                     speed: np.ndarray, weights: np.ndarray) -> NodeValues:
        """:class:`NodeValues` of these integrands, with the problem's limits."""
        joint_limits = self.robot.joint_limits
        return NodeValues(power=power, torque=torque, angle=angle, weights=weights,
                          torque_limits=self.torque_limits,
                          joint_limits=None if joint_limits is None else
                          np.array(joint_limits, dtype=float),
                          speed=speed, speed_limits=self.velocity_limits)

    def _compiled_nodes(self, genomes: np.ndarray) -> tuple[Evaluation, NodeValues] | None:
        """Work, peaks and node values of genomes (P, D) from one compiled pass of the dense or
        via-spline family (:func:`search.trajectories.dense.dense_node_values`,
        :func:`search.trajectories.spline.via_node_values`): the same work and peaks as the
        family's ``evaluate``, bit for bit, and its torques at its nodes (on a spatial arm
        the compiled states, then the arm's generated kernel keeping its torques). None where
        there is no such pass: without numba, for another family, or for objectives that need
        every measure."""
        if (self.needs_measures or not numba_available()
                or not isinstance(self.family, (DenseSpline, ViaSpline))):
            return None
        if isinstance(self.family, DenseSpline):
            result, angle, speed, torque = dense_node_values(
                self.family, genomes, self.task, self.robot, threads=self.threads)
            weights = np.broadcast_to(dense_plan(self.family, self.task).weights,
                                      angle.shape[:2])
        else:
            result, weights, angle, speed, torque = via_node_values(
                self.family, genomes, self.task, self.robot, threads=self.threads)
        with np.errstate(all="ignore"):
            power = torque * speed
        return result, self._node_values(power, torque, angle, speed, weights)

    def evaluate_with_nodes(self, genomes: np.ndarray) -> Objectives:
        """:meth:`evaluate` with the node values (``nodes``, :meth:`node_values`) of the same
        genomes: from one compiled pass where the family has one (:meth:`_compiled_nodes`: the
        objectives and the nodes' torques computed once), else by the two calls."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        compiled = self._compiled_nodes(genomes)
        if compiled is None:
            return dataclasses.replace(self.evaluate(genomes), nodes=self.node_values(genomes))
        result, nodes = compiled
        joint_excess = None
        if self._samples_checked:
            with np.errstate(all="ignore"):
                joint_excess, nodes = self._sampled_limits(genomes, nodes)
        return dataclasses.replace(self._objectives(result, None, joint_excess), nodes=nodes)

    def _sampled_limits(self, genomes: np.ndarray, nodes: NodeValues
                        ) -> tuple[np.ndarray, NodeValues]:
        """The joint-limit excess of an analytic family's genomes (P, D) on the task's grid
        (:meth:`_joint_excess_of`), and ``nodes`` with the angles' (and, with velocity limits,
        the speeds') extremes over each node's cell of that grid (``NodeValues.angle_range``,
        ``speed_range``): a motion that rides a limit passes it between the nodes (on the
        Panda example by 0.6 % of a speed limit and 1 mrad of a joint's range), and only the
        grid's samples count."""
        task, speeds = self.task, self.velocity_limits is not None
        q, qd, _ = self.family.states(genomes, task.times, task)
        node_times = self.family.quadrature(genomes, task)[0]       # (S,) or (P, S)
        angle_range = cell_extremes(node_times, nodes.angle, task.times, q)
        speed_range = cell_extremes(node_times, nodes.speed, task.times, qd) if speeds else None
        return (self._joint_excess(q, qd if speeds else None, dt=task.dt),
                dataclasses.replace(nodes, angle_range=angle_range, speed_range=speed_range))

    def evaluate(self, genomes: np.ndarray, refine: int = 1) -> Objectives:
        """Objectives of a whole generation in one vectorized call.

        Via-point families: on the paper's model (closed form), without joint limits and for
        W and peak torque, with numba, the family's knots go to
        :func:`search.dynamics.closed_form_kernels.evaluate_knots`, which generates the angles inside the kernel: the
        same bits as generating them with the family's numpy code and evaluating those, but in
        O(P) memory, whatever P and the grid. Otherwise the family's trajectories are generated
        in chunks of ``CHUNK_SAMPLES`` samples and evaluated by :func:`search.dynamics.inverse.evaluate`
        (closed form or recursive Newton-Euler, as the arm needs) or, for other measures,
        :func:`search.dynamics.measures`; the chunk's angles give the joint-limit check.

        Analytic families (spline, dense): the integrals on the family's own quadrature, which
        resolves every phase of the motion however short (``search.dynamics.quadrature``); with ``refine``,
        the independent check: exact states on a uniform grid ``refine`` times finer than the
        task's (``search.trajectories.spline.evaluate_on_grid``). Joint limits are checked on the family's
        angles at the grid's samples.

        Args:
            genomes: shape (P, D). Never written to.
            refine: evaluate on a grid this many times finer than the task's.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        task = self.task if refine == 1 else self.task.refined(refine)
        joint_excess = None
        every = None
        with np.errstate(all="ignore"):
            if self.analytic:
                if self.needs_measures:
                    every = self._analytic_measures(genomes, refine)
                    result = every.evaluation()
                elif refine == 1:
                    result = self.family.evaluate(genomes, self.task, self.robot,
                                                  threads=self.threads)
                else:
                    result = evaluate_on_grid(self.family, genomes, self.task, self.robot,
                                              factor=refine)
                if self._samples_checked:
                    joint_excess = self._joint_excess_of(genomes, task)
            elif (isinstance(self.family, KnotFamily) and numba_available()
                    and closed_form_applies(self.robot)
                    and not self.needs_measures and not self._samples_checked):
                # The angles are generated inside the kernel from the knots, sample by sample
                # (the same bits as the family's numpy generator): nothing (P, N) sized exists.
                knot_times, knot_values, blend = self.family.knots(genomes, task)
                result = evaluate_knots(knot_times, knot_values, blend, task.times, task.dt,
                                        self.robot, threads=self.threads)
            else:
                result, every, joint_excess = self._generated(genomes, task)
        return self._objectives(result, every, joint_excess)

    def _objectives(self, result: Evaluation, every: Measures | None,
                    joint_excess: np.ndarray | None) -> Objectives:
        """The :class:`Objectives` of an evaluation: its violation from the torque limits, the
        joint-limit excess (None: none checked) and non-finite results."""
        violation = np.where(result.feasible, 0.0, np.inf)
        limits = self.torque_limits
        if limits is not None:
            excess = np.maximum(result.peak_torque - limits, 0.0).sum(1)
            violation = np.where(result.feasible, excess, violation)
        if joint_excess is not None:
            violation = violation + joint_excess
        return Objectives(evaluation=result, violation=violation, measures=every,
                          names=self.objectives)

    def _joint_excess(self, q: np.ndarray, qd: np.ndarray | None = None,
                      dt: float | None = None) -> np.ndarray:
        """The excess over the robot's limits at the samples, shape (P,): over its joint limits
        sum_i max(0, max_t theta_i - high_i) + max(0, low_i - min_t theta_i) in rad, of angles
        q (P, S, J), plus over its velocity limits sum_i max(0, max_t |thetadot_i| - v_max_i)
        in rad/s, of the speeds qd (P, S', J) or, without them, of the forward differences
        (q_{k+1} - q_k) / dt; inf where a value is NaN."""
        excess = np.zeros(q.shape[0])
        with np.errstate(invalid="ignore"):
            if self.robot.joint_limits is not None:
                low, high = np.array(self.robot.joint_limits, dtype=float).T
                excess = excess + (np.maximum(q.max(axis=1) - high, 0.0)
                                   + np.maximum(low - q.min(axis=1), 0.0)).sum(axis=1)
            limits = self.velocity_limits
            if limits is not None:
                if qd is None:
                    qd = np.diff(q, axis=1) / dt
                fastest = np.abs(qd).max(axis=1) if qd.shape[1] else np.zeros(q.shape[::2])
                excess = excess + np.maximum(fastest - limits, 0.0).sum(axis=1)
        return np.where(np.isnan(excess), np.inf, excess)

    def _joint_excess_of(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """:meth:`_joint_excess` of the family's angles (and, for velocity limits, exact speeds:
        an analytic family's) on ``task``'s grid, in chunks."""
        speeds = self.velocity_limits is not None and self.analytic
        # Exact states are three arrays and their intermediates: the smaller chunks of the
        # states' evaluators (search.dynamics.quadrature.CHUNK_SAMPLES).
        step = max(1, (STATE_CHUNK_SAMPLES if speeds else CHUNK_SAMPLES) // (task.steps + 1))
        parts = []
        for start in range(0, genomes.shape[0], step):
            block = genomes[start:start + step]
            if speeds:
                q, qd, _ = self.family.states(block, task.times, task)
                parts.append(self._joint_excess(q, qd))
            else:
                parts.append(self._joint_excess(self.family.trajectories(block, task),
                                                dt=task.dt))
        return np.concatenate(parts or [np.empty(0)])

    def _generated(self, genomes: np.ndarray, task: Task
                   ) -> tuple[Evaluation, Measures | None, np.ndarray | None]:
        """The general path: trajectories generated by the family, in chunks, then evaluated.

        Returns:
            (work and peaks, every measure or None, the joint-limit excess or None).
        """
        # Chunks bound the memory of the trajectories: about CHUNK_SAMPLES x J doubles each.
        step = max(1, CHUNK_SAMPLES // (task.steps + 1))
        parts, excess = [], []
        for start in range(0, genomes.shape[0], step):
            q = self.family.trajectories(genomes[start:start + step], task)
            if self.needs_measures:
                parts.append(measures(q, task.dt, self.robot, threads=self.threads))
            else:
                parts.append(evaluate(q, task.dt, self.robot, threads=self.threads))
            if self._samples_checked:
                excess.append(self._joint_excess(q, dt=task.dt))
        joint_excess = np.concatenate(excess) if excess else None
        if self.needs_measures:
            every = _concatenate_measures(parts, task.n_joints)
            return every.evaluation(), every, joint_excess
        if not parts:
            empty = np.empty((0, task.n_joints))
            return Evaluation(work=empty, peak_torque=empty.copy()), None, joint_excess
        return (Evaluation(work=np.concatenate([p.work for p in parts]),
                           peak_torque=np.concatenate([p.peak_torque for p in parts])),
                None, joint_excess)

    def _analytic_measures(self, genomes: np.ndarray, refine: int) -> Measures:
        """Every measure of an analytic family: on its own quadrature (``refine`` 1) or with the
        trapezoid rule on a grid ``refine`` times finer than the task's, in chunks."""
        task, family = self.task, self.family
        if refine == 1:
            n_nodes = family.quadrature(genomes[:1], task)[0].shape[-1]
        else:
            fine = task.refined(refine)
            n_nodes = fine.steps + 1
            fine_weights = trapezoid_weights(n_nodes, fine.dt)
        step = max(1, STATE_CHUNK_SAMPLES // n_nodes)
        parts = []
        for start in range(0, genomes.shape[0], step):
            block = genomes[start:start + step]
            if refine == 1:
                times, weights = family.quadrature(block, task)
            else:
                times, weights = fine.times, fine_weights
            q, qd, qdd = family.states(block, times, task)
            parts.append(weighted_measures(torques(q, qd, qdd, self.robot), qd, weights))
        return _concatenate_measures(parts, task.n_joints)


def _concatenate_measures(parts: list[Measures], n_joints: int) -> Measures:
    """One :class:`Measures` of several chunks' (each (P_k, J)), in order."""
    names = ("work", "positive_work", "squared_torque", "peak_torque")
    if not parts:
        return Measures(*(np.empty((0, n_joints)) for _ in names))
    return Measures(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in names})
