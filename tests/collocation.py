"""Reference optima of a task by direct collocation (CasADi + IPOPT): what the searches are
judged against.

For an arm (:class:`search.dynamics.arm.Arm`, any J, payload, gravity, limits) and a task (start
and end postures, duration T, rest at both ends) it solves three optimal-control problems:

* (a) min W, W = sum_i int |Gamma_i qd_i| dt, the total mechanical work;
* (b) min P, P = max_i max_t |Gamma_i|, the peak torque;
* (c) min W subject to |Gamma_i| <= P_limit for every joint and time,

each also subject to the arm's own torque limits and joint limits when it has them, and from
(c) at several limits the optimal front W*(P) between the two ends.

Transcription. The time axis [0, T] is cut into N equal intervals (a mesh). On each interval
every joint's acceleration qdd is linear in time, free to jump at the mesh nodes (so bang-bang
torques are representable); q is then a C1 piecewise cubic whose nodal values (q_k, qd_k) are
decision variables, tied by the exact integrals of qdd (no integration error: the kinematics is
linear). The torques come from the arm's inverse dynamics written symbolically (planar recursive
Newton-Euler, :func:`symbolic_torques`, operation for operation the one of
:mod:`search.dynamics.rne`), evaluated on every interval at its two ends (the one-sided limits)
and at ``GAUSS_POINTS`` Gauss-Legendre nodes. The work integral is the Gauss rule on every
interval of |Gamma_i qd_i|, with |p| = 2 p_plus - p for p_plus >= max(p, 0) minimised (the split
p = p_plus - p_minus, p_plus, p_minus >= 0, with p_minus eliminated). Torque limits hold at all
those points. Variables are scaled (time by T, torques by the peak of a smooth straight-line
motion) so that IPOPT sees numbers of order 1.

Problem (a) has an infimum, not a minimum: its optimum is a push, a torque-free coast along the
geodesic of the kinetic-energy metric and a stop, and the shorter the push the less work, at an
ever higher peak torque. On a mesh the push takes one interval, so min W approaches the infimum
as about 1/N from above and its peak grows as N (unless the arm's own torque limits hold it);
(b) and (c) converge faster (on one link (c) as 1/N^2).

Between its points the optimiser is free: it can shape a torque to touch a limit only at the
points, or let a joint's power change sign between Gauss nodes in the push, where the Gauss rule
then misses work. With 6 nodes this is below about 1 % (3 nodes: 8 % on the paper's min W);
every reported optimum is re-evaluated, and what a real motion achieves is the re-evaluation:
exact states with a 12-node Gauss rule on every interval
(:func:`search.dynamics.quadrature.evaluate_states`) and forward differences on a uniform grid
10 times finer than the task's (:func:`search.dynamics.inverse.evaluate`).

Reliability: the problems are not convex, and on the 4-link arm with its limits the front has
many local optima. On the coarse mesh (N/2 intervals): min peak from two motions, the straight
line in joint space and the geodesic of :mod:`search.dynamics.bound` (also with gravity, as a
path), each with a quintic time law; (c) at a loose limit from both, and (a) from each of those;
every front limit from both motions too, then the limits swept alternately loose to tight and
tight to loose, each from its neighbour's best (the best motion within a tighter limit is a
candidate at the looser one too), at least ``MIN_SWEEPS`` times and until a sweep improves
nothing; (a) and (b) once more from the front's ends. On the main mesh every problem starts from its coarse optimum; the two values are
the refinement check.

Command:

    python tests/collocation.py CONFIG [--set key=value ...] [--peaks N] [--intervals N] [--json]
    python tests/collocation.py CONFIG --refine-min-peak 50,100,200,400 [--gauss-points N]

prints the floor (d^2 / T^2 in the horizontal plane, |V(end) - V(start)| with gravity), min W,
min peak and the front; ``tests/data/optima/*.json`` hold its results for the shipped examples
and for held-out cases (their configs in ``tests/data/optima/cases``).

Units: SI (rad, s, Nm, J).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import sys
import time
from typing import Callable

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from search.dynamics.arm import Arm
from search.dynamics.task import Task

#: Gauss-Legendre nodes per interval for the work integral and the torque limits.
GAUSS_POINTS = 6

#: Intervals of the mesh of the command's main solves (the refinement check uses half as many).
DEFAULT_INTERVALS = 100

#: Limits of the front between min peak and the peak of the min-W solution (geometric).
DEFAULT_PEAKS = 8

#: The loose peak limit of the (c) solve that (a) starts from, in units of the min peak.
LOOSE_LIMIT = 30.0

#: The front's sweeps (see :func:`reference`): at least MIN_SWEEPS, at most MAX_SWEEPS, and
#: none after one that improves no point by more than SWEEP_TOLERANCE (a fraction of W).
MIN_SWEEPS, MAX_SWEEPS = 2, 5
SWEEP_TOLERANCE = 1e-3

#: IPOPT's options: quiet, and the convergence tolerance on the scaled problem.
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                 "ipopt.tol": 1e-7, "ipopt.acceptable_tol": 1e-6, "ipopt.max_iter": 1500,
                 "ipopt.mu_strategy": "adaptive"}


# -- the arm's inverse dynamics, symbolically

def symbolic_torques(arm: Arm, q, qd, qdd):
    """Joint torques Gamma (Nm) of ``arm`` by planar recursive Newton-Euler.

    The recursion of :func:`search.dynamics.rne.inverse_dynamics` (see its module docstring),
    written on scalars so that CasADi symbols (or plain floats) go through it.

    Args:
        q, qd, qdd: J angles (rad), speeds (rad/s), accelerations (rad/s^2), indexable.
        arm: the arm.

    Returns:
        A list of J torques (Nm), of the inputs' type.
    """
    n_joints = arm.n_joints
    lengths, masses, coms, inertias = (list(map(float, row)) for row in arm.link_parameters())
    cos = [ca.cos(q[i]) for i in range(n_joints)]
    sin = [ca.sin(q[i]) for i in range(n_joints)]
    speed, accel = [], []
    for i in range(n_joints):
        speed.append(qd[i] if i == 0 else speed[-1] + qd[i])
        accel.append(qdd[i] if i == 0 else accel[-1] + qdd[i])
    speed_sq = [w * w for w in speed]
    ax = arm.gravity * sin[0]
    ay = arm.gravity * cos[0]
    com_x, com_y = [], []
    for i in range(n_joints):
        if i > 0:
            ux = ax - speed_sq[i - 1] * lengths[i - 1]
            uy = ay + accel[i - 1] * lengths[i - 1]
            ax = cos[i] * ux + sin[i] * uy
            ay = cos[i] * uy - sin[i] * ux
        com_x.append(ax - speed_sq[i] * coms[i])
        com_y.append(ay + accel[i] * coms[i])
    last = n_joints - 1
    fx = arm.payload_mass * (ax - speed_sq[last] * lengths[last])
    fy = arm.payload_mass * (ay + accel[last] * lengths[last])
    moment = arm.payload_inertia * accel[last]
    torque = [None] * n_joints
    for i in range(last, -1, -1):
        if i < last:
            fx, fy = (cos[i + 1] * fx - sin[i + 1] * fy, sin[i + 1] * fx + cos[i + 1] * fy)
        moment = (moment + inertias[i] * accel[i] + coms[i] * masses[i] * com_y[i]
                  + lengths[i] * fy)
        fx = fx + masses[i] * com_x[i]
        fy = fy + masses[i] * com_y[i]
        torque[i] = moment
    return torque


def torque_function(arm: Arm) -> ca.Function:
    """A CasADi function (q, qd, qdd) -> Gamma, each a J-vector (rad, rad/s, rad/s^2, Nm)."""
    q, qd, qdd = (ca.SX.sym(name, arm.n_joints) for name in ("q", "qd", "qdd"))
    return ca.Function("torques", [q, qd, qdd], [ca.vertcat(*symbolic_torques(arm, q, qd, qdd))])


# -- the mesh and the motions on it

def mesh(intervals: int) -> np.ndarray:
    """Node fractions of the duration, 0 = s_0 < ... < s_N = 1: uniform."""
    return np.linspace(0.0, 1.0, intervals + 1)


def gauss_nodes(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (the weights sum to 1)."""
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w


@dataclasses.dataclass(frozen=True, eq=False)
class Motion:
    """A motion with piecewise-linear accelerations on a mesh: q a C1 piecewise cubic.

    Attributes:
        times: mesh nodes t_0 = 0 < ... < t_N = T in s, shape (N + 1,).
        q: angles at the nodes in rad, shape (N + 1, J).
        qd: speeds at the nodes in rad/s, shape (N + 1, J).
        qdd_left: acceleration at the start of every interval (rad/s^2), shape (N, J).
        qdd_right: acceleration at the end of every interval (rad/s^2), shape (N, J).
    """

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd_left: np.ndarray
    qdd_right: np.ndarray

    def states(self, t: np.ndarray, pieces: np.ndarray | None = None
               ) -> tuple[np.ndarray, ...]:
        """Exact q, qd, qdd at times t (s, shape (S,)), each (S, J), from the intervals
        ``pieces`` (S,) names, or by default the interval each time falls in (at a node, the
        one after it)."""
        t = np.asarray(t, dtype=float)
        if pieces is None:
            pieces = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                             len(self.times) - 2)
        k = pieces
        h = (self.times[k + 1] - self.times[k])[:, None]
        s = ((t - self.times[k])[:, None]) / h
        a0, a1 = self.qdd_left[k], self.qdd_right[k]
        q0, v0 = self.q[k], self.qd[k]
        qdd = a0 + (a1 - a0) * s
        qd = v0 + h * (a0 * s + (a1 - a0) * s**2 / 2)
        q = q0 + h * v0 * s + h**2 * (a0 * s**2 / 2 + (a1 - a0) * s**3 / 6)
        return q, qd, qdd


def _smooth_law(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic rest-to-rest time law u(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first
    two derivatives, tau = t / T in [0, 1]."""
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


#: A guess: times t in s, shape (S,) -> q (rad), qd (rad/s), qdd (rad/s^2), each (S, J).
Guess = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def path_guess(path: np.ndarray, duration: float) -> Guess:
    """A motion along a path (vertices (M + 1, J), rad, even in arc length), quintic in time.

    The path is a cubic spline through its vertices in the vertex fraction u in [0, 1]; the
    arm follows it with u = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T.
    """
    spline = CubicSpline(np.linspace(0.0, 1.0, path.shape[0]), path, axis=0)

    def guess(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u, du, ddu = _smooth_law(np.clip(np.asarray(t) / duration, 0.0, 1.0))
        du, ddu = du[:, None] / duration, ddu[:, None] / duration**2
        return (spline(u), spline(u, 1) * du,
                spline(u, 2) * du**2 + spline(u, 1) * ddu)
    return guess


def straight_guess(task: Task) -> Guess:
    """The straight line in joint space, quintic in time."""
    return path_guess(np.stack([task.start, task.end]), task.duration)


def geodesic_guess(arm: Arm, task: Task) -> Guess:
    """The geodesic of the arm's kinetic-energy metric (:func:`search.dynamics.bound.
    geodesic_distance`), quintic in time; with gravity too, as a path."""
    from search.dynamics.bound import geodesic_distance, robot_mass_matrix
    geodesic = geodesic_distance(robot_mass_matrix(arm), task.start, task.end)
    return path_guess(geodesic.path, task.duration)


def motion_guess(motion: Motion) -> Guess:
    """A solved motion (on any mesh) as a guess: its exact states."""
    return motion.states


# -- one optimal-control problem

@dataclasses.dataclass(frozen=True, eq=False)
class Solution:
    """The optimum of one problem on one mesh.

    Attributes:
        problem: "min_work", "min_peak" or "min_work_at_peak".
        peak_limit: P_limit in Nm of "min_work_at_peak", else None.
        intervals: N, the mesh's intervals.
        work: W of the solution in J (the collocation's Gauss rule).
        peak: max_i max |Gamma_i| of the solution in Nm (at the torque points).
        success: whether IPOPT reported an optimum.
        status: IPOPT's return status.
        iterations: IPOPT's iterations.
        seconds: wall time of the solve (the NLP's construction included).
        motion: the solution's motion; ``motion.q`` its angles on the nodes (rad).
    """

    problem: str
    peak_limit: float | None
    intervals: int
    work: float
    peak: float
    success: bool
    status: str
    iterations: int
    seconds: float
    motion: Motion

    @property
    def value(self) -> float:
        """The optimum: W in J, or P in Nm for "min_peak"."""
        return self.peak if self.problem == "min_peak" else self.work

    @property
    def q(self) -> np.ndarray:
        """Angles on the mesh nodes in rad, shape (N + 1, J)."""
        return self.motion.q


PROBLEMS = ("min_work", "min_peak", "min_work_at_peak")


def torque_scale(arm: Arm, task: Task) -> float:
    """The largest |Gamma_i| in Nm of the straight line with the quintic time law: the unit in
    which the NLP sees torques."""
    t = np.linspace(0.0, task.duration, 201)
    q, qd, qdd = straight_guess(task)(t)
    function = torque_function(arm)
    torque = np.array(function(q.T, qd.T, qdd.T))
    return float(max(np.abs(torque).max(), 1e-300))


@dataclasses.dataclass(frozen=True, eq=False)
class Transcription:
    """The NLP of one arm, task, mesh and kind of objective, built once and solved many times
    (from other starts, at other limits).

    Decision vector, column-major: Q (J, N + 1) angles, Wt (J, N + 1) scaled speeds T qd,
    A0 and A1 (J, N) scaled accelerations T^2 qdd at the start and end of every interval, then
    P (the peak over ``scale``) for kind "peak", or p_plus and p_minus (J, N m) for kind "work".
    Constraints: continuity of q and qd at the nodes, then P +- gamma >= 0 (kind "peak") or
    p_plus - p_minus = gamma qd (kind "work"), then the torque limits on gamma; gamma is the
    torque over ``scale`` at every torque point.
    """

    arm: Arm
    task: Task
    kind: str
    intervals: int
    gauss_points: int
    scale: float
    solver: ca.Function
    torques_and_powers: ca.Function
    steps: np.ndarray
    weights: np.ndarray
    n_points: int

    @property
    def n_motion(self) -> int:
        """Entries of the decision vector that describe the motion (Q, Wt, A0, A1)."""
        return 2 * self.arm.n_joints * (2 * self.intervals + 1)

    def padded(self, motion: list[np.ndarray]) -> np.ndarray:
        """A decision vector from the motion's entries (Q, Wt, A0, A1), the others 0."""
        values = np.concatenate([np.ravel(v) for v in motion])
        return np.concatenate([values, np.zeros(self.solver.size1_in(0) - values.size)])


@functools.lru_cache(maxsize=16)
def transcription(arm: Arm, task: Task, kind: str, intervals: int, gauss_points: int,
                  scale: float) -> Transcription:
    """The NLP of kind "peak" (minimise P) or "work" (minimise W), see :class:`Transcription`."""
    n_joints, duration = arm.n_joints, task.duration
    steps = np.diff(mesh(intervals))
    nodes, weights = gauss_nodes(gauss_points)
    points = np.concatenate([[0.0], nodes, [1.0]])   # where torques are evaluated, per interval

    # One interval in scaled time tau = t / T: w = T qd, alpha = T^2 qdd, gamma = Gamma / scale.
    qk, wk, a0, a1 = (ca.SX.sym(name, n_joints) for name in ("q", "w", "a0", "a1"))
    eta = ca.SX.sym("eta")
    torques, powers = [], []
    for index, s in enumerate(points):
        alpha = a0 + (a1 - a0) * s
        w = wk + eta * (a0 * s + (a1 - a0) * s**2 / 2)
        q = qk + eta * wk * s + eta**2 * (a0 * s**2 / 2 + (a1 - a0) * s**3 / 6)
        gamma = ca.vertcat(*symbolic_torques(arm, q, w / duration, alpha / duration**2)) / scale
        torques.append(gamma)
        if 0 < index < len(points) - 1:
            powers.append(gamma * w)
    q_end = qk + eta * wk + eta**2 * (a0 / 3 + a1 / 6)
    w_end = wk + eta * (a0 + a1) / 2
    interval = ca.Function("interval", [qk, wk, a0, a1, eta],
                           [ca.horzcat(*torques), ca.horzcat(*powers), q_end, w_end])
    mapped = interval.map(intervals)

    shapes = [(n_joints, intervals + 1)] * 2 + [(n_joints, intervals)] * 2
    shapes += [(1, 1)] if kind == "peak" else [(n_joints, intervals * gauss_points)]
    x = ca.MX.sym("x", sum(r * c for r, c in shapes))
    parts = _split(x, shapes)
    Q, Wt, A0, A1 = parts[:4]
    gamma, power, q_end, w_end = mapped(Q[:, :-1], Wt[:, :-1], A0, A1, ca.DM(steps).T)
    constraints = [ca.vec(Q[:, 1:] - q_end), ca.vec(Wt[:, 1:] - w_end)]
    gamma_vec = ca.vec(gamma)            # column by column: J torques per point
    if kind == "peak":
        peak = parts[4]
        constraints += [peak - gamma_vec, peak + gamma_vec]
        objective = peak
    else:
        # |p| = 2 max(p, 0) - p: p_plus >= max(p, 0), and at the optimum p_plus = max(p, 0)
        plus = parts[4]
        constraints.append(ca.vec(plus - power))
        # sum over intervals of eta_k sum_g w_g (2 p_plus - p): the work over scale
        quadrature = np.outer(steps, weights).ravel()
        objective = ca.sum1(ca.mtimes(2 * plus - power, ca.DM(quadrature)))
    constraints.append(gamma_vec)
    # expanded into one SX graph: a slower construction, twice faster iterations
    solver = ca.nlpsol("collocation", "ipopt",
                       {"x": x, "f": objective, "g": ca.vertcat(*constraints)},
                       {**IPOPT_OPTIONS, "expand": True})
    # of the whole decision vector (MX functions take whole symbols), the motion's entries used
    torques_and_powers = ca.Function("torques_and_powers", [x], [gamma, power])
    return Transcription(arm=arm, task=task, kind=kind, intervals=intervals,
                         gauss_points=gauss_points, scale=scale, solver=solver,
                         torques_and_powers=torques_and_powers, steps=steps,
                         weights=weights, n_points=len(points))


def solve(arm: Arm, task: Task, problem: str, intervals: int, guess: Guess,
          peak_limit: float | None = None, scale: float | None = None,
          gauss_points: int = GAUSS_POINTS) -> Solution:
    """One of the three problems on a uniform mesh of ``intervals`` intervals.

    Args:
        arm: the arm; its torque limits and joint limits, when it has them, are constraints.
        task: start and end postures (rad) and duration (s); rest at both ends. Its time grid
            is not used.
        problem: "min_work" (a), "min_peak" (b) or "min_work_at_peak" (c).
        intervals: N.
        guess: the starting motion (see :data:`Guess`).
        peak_limit: P_limit in Nm for (c).
        scale: the torque unit of the NLP in Nm (default :func:`torque_scale`).
        gauss_points: Gauss-Legendre nodes per interval.

    Returns:
        A :class:`Solution`.
    """
    if problem not in PROBLEMS:
        raise ValueError(f"problem must be one of {PROBLEMS}, got {problem!r}")
    if (problem == "min_work_at_peak") != (peak_limit is not None):
        raise ValueError("a peak_limit goes with the problem min_work_at_peak, and only there")
    began = time.perf_counter()
    n_joints, duration = arm.n_joints, task.duration
    scale = scale or torque_scale(arm, task)
    kind = "peak" if problem == "min_peak" else "work"
    nlp = transcription(arm, task, kind, intervals, gauss_points, scale)
    n_gauss, steps = gauss_points, nlp.steps

    # The torque limits: the arm's, and P_limit for (c), in units of the scale.
    limits = np.full(n_joints, np.inf)
    if arm.torque_limits is not None:
        limits = np.minimum(limits, np.asarray(arm.torque_limits))
    if peak_limit is not None:
        limits = np.minimum(limits, peak_limit)
    torque_bound = np.tile(limits / scale, intervals * nlp.n_points)
    continuity = np.zeros(2 * n_joints * intervals)
    if kind == "peak":
        lower = [continuity, np.zeros(2 * torque_bound.size), -torque_bound]
        upper = [continuity, np.full(2 * torque_bound.size, np.inf), torque_bound]
    else:
        excess = n_joints * intervals * n_gauss
        lower = [continuity, np.zeros(excess), -torque_bound]
        upper = [continuity, np.full(excess, np.inf), torque_bound]

    # Variable bounds: the postures and rest at both ends, the joint limits.
    low_q = np.full((n_joints, intervals + 1), -np.inf)
    high_q = np.full((n_joints, intervals + 1), np.inf)
    if arm.joint_limits is not None:
        low_q[:] = np.array(arm.joint_limits)[:, :1]
        high_q[:] = np.array(arm.joint_limits)[:, 1:]
    low_q[:, 0] = high_q[:, 0] = task.start
    low_q[:, -1] = high_q[:, -1] = task.end
    low_w = np.full((n_joints, intervals + 1), -np.inf)
    high_w = np.full((n_joints, intervals + 1), np.inf)
    low_w[:, [0, -1]] = high_w[:, [0, -1]] = 0.0
    free = np.full(2 * n_joints * intervals, np.inf)
    bounds_low = [low_q.ravel("F"), low_w.ravel("F"), -free]
    bounds_high = [high_q.ravel("F"), high_w.ravel("F"), free]

    # The starting point, from the guess's states in scaled time (accelerations one-sided).
    times = mesh(intervals) * duration
    q_guess, qd_guess, _ = guess(times)
    inset = 1e-9 * steps * duration
    _, _, qdd_after = guess(times[:-1] + inset)
    _, _, qdd_before = guess(times[1:] - inset)
    start = [q_guess.T.ravel("F"), (duration * qd_guess).T.ravel("F"),
             (duration**2 * qdd_after).T.ravel("F"), (duration**2 * qdd_before).T.ravel("F")]
    gamma0, power0 = (np.array(v) for v in nlp.torques_and_powers(nlp.padded(start)))
    if kind == "peak":
        start.append([np.abs(gamma0).max()])
        bounds_low.append([0.0])
        bounds_high.append([np.inf])
    else:
        start.append(np.maximum(power0, 0).ravel("F"))
        bounds_low.append(np.zeros(power0.size))
        bounds_high.append(np.full(power0.size, np.inf))

    arguments = {"x0": np.concatenate([np.ravel(v) for v in start]),
                 "lbx": np.concatenate(bounds_low), "ubx": np.concatenate(bounds_high),
                 "lbg": np.concatenate(lower), "ubg": np.concatenate(upper)}
    result = nlp.solver(**arguments)
    stats = nlp.solver.stats()
    x = np.array(result["x"]).ravel()
    q, w, alpha0, alpha1 = (np.asarray(v) for v in _split(
        ca.DM(x[:nlp.n_motion]), [(n_joints, intervals + 1)] * 2 + [(n_joints, intervals)] * 2))
    motion = Motion(times=times, q=q.T, qd=w.T / duration, qdd_left=alpha0.T / duration**2,
                    qdd_right=alpha1.T / duration**2)
    gamma_opt, power_opt = (np.array(v) for v in nlp.torques_and_powers(x))
    work = scale * float(np.abs(power_opt).ravel("F")
                         @ np.repeat(np.outer(steps, nlp.weights).ravel(), n_joints))
    return Solution(problem=problem, peak_limit=peak_limit, intervals=intervals, work=work,
                    peak=scale * float(np.abs(gamma_opt).max()),
                    success=bool(stats["success"]), status=str(stats["return_status"]),
                    iterations=int(stats["iter_count"]), seconds=time.perf_counter() - began,
                    motion=motion)


def _split(x, shapes: list[tuple[int, int]]) -> list:
    """The vector x cut into matrices of the given shapes (column-major, as ca.vec)."""
    values, offset = [], 0
    for rows, cols in shapes:
        values.append(ca.reshape(x[offset:offset + rows * cols], rows, cols))
        offset += rows * cols
    return values


# -- checks by the project's own evaluators

def reevaluate(arm: Arm, task: Task, solution: Solution, gauss_order: int = 12,
               grid_steps: int | None = None) -> dict:
    """The solution's W (J) and peak (Nm) by the project's evaluators, and their ratios to the
    collocation's.

    * ``exact``: the exact states at a Gauss rule of ``gauss_order`` nodes per interval of the
      mesh (:func:`search.dynamics.quadrature.gauss_legendre`, :func:`~search.dynamics.
      quadrature.evaluate_states`, :func:`search.dynamics.inverse.torques`);
    * ``grid``: q sampled on a uniform grid of ``grid_steps`` steps (default: 10 times the
      task's and at least 20 per interval), forward differences
      (:func:`search.dynamics.inverse.evaluate`, what the searches' via-point families use).
    """
    from search.dynamics.inverse import evaluate
    from search.dynamics.quadrature import evaluate_states, gauss_legendre, rule_size
    motion = solution.motion
    times, weights = gauss_legendre(motion.times, gauss_order)
    # each piece's nodes from its own interval (the end nodes sit just inside it)
    pieces = np.repeat(np.arange(solution.intervals), rule_size(gauss_order))
    q, qd, qdd = motion.states(times, pieces)
    exact = evaluate_states(q[None], qd[None], qdd[None], weights, arm)
    steps = grid_steps or max(10 * task.steps, 20 * solution.intervals)
    grid_q, _, _ = motion.states(np.linspace(0.0, task.duration, steps + 1))
    grid = evaluate(grid_q[None], task.duration / steps, arm)
    result = {}
    for name, evaluation in (("exact", exact), ("grid", grid)):
        work = float(evaluation.total_work[0])
        peak = float(evaluation.max_peak_torque[0])
        result[name] = {"work_J": work, "peak_Nm": peak,
                        "work_ratio": work / solution.work if solution.work else math.nan,
                        "peak_ratio": peak / solution.peak if solution.peak else math.nan}
    result["grid"]["steps"] = steps
    result["exact"]["gauss_order"] = gauss_order
    return result


# -- the reference of a task: floor, min W, min peak, the front

def floor(arm: Arm, task: Task) -> dict:
    """The floor under W: d^2 / T^2 in the horizontal plane, |V(end) - V(start)| with gravity."""
    from search.dynamics import bound
    if bound.not_applicable_reason(arm) is None:
        return {"kind": "geodesic", "floor_J": bound.work_lower_bound(arm, task).bound,
                "note": "W >= d^2 / T^2 (search bound)"}
    return {"kind": "net_work", "floor_J": bound.potential_energy_change(arm, task),
            "note": "W >= |V(end) - V(start)|, the net work, a weaker floor (gravity)"}


def _best(solutions: list[Solution]) -> Solution:
    """The best of solves from several starts: successful ones first, then the lowest value."""
    return min(solutions, key=lambda s: (not s.success, s.value))


def front_limits(low: float, high: float, count: int) -> np.ndarray:
    """``count`` peak limits in Nm spaced geometrically strictly between low and high (none
    when high is not above low)."""
    if not high > low * (1 + 1e-6):
        return np.empty(0)
    return low * (high / low) ** (np.arange(1, count + 1) / (count + 1))


def reference(arm: Arm, task: Task, intervals: int = DEFAULT_INTERVALS,
              peaks: int = DEFAULT_PEAKS, gauss_points: int = GAUSS_POINTS,
              say: Callable[[str], None] | None = None) -> dict:
    """Floor, min W, min peak and the front of a task, with the refinement and re-evaluation
    checks (see the module docstring), as plain JSON-able values.

    On the coarse mesh (N // 2 intervals): min peak from the straight line and the geodesic;
    (c) at ``LOOSE_LIMIT`` times that peak from both, then min W from each; every front limit
    from both, then the sweeps (see the comments below); min W and min peak once more from the
    loosest and tightest front points. On the main mesh, every problem from its coarse optimum,
    once more from a neighbour where W would rise with the limit.

    Args:
        arm, task: the arm and the task.
        intervals: N of the main mesh.
        peaks: number of front points between min peak and the peak of the min-W solution.
        gauss_points: Gauss-Legendre nodes per interval.
        say: called with a line of progress, or None.

    Returns:
        A dict (the JSON files' content, see ``tests/data/optima``).
    """
    say = say or (lambda text: None)
    began, began_cpu = time.perf_counter(), time.process_time()
    coarse = intervals // 2
    scale = torque_scale(arm, task)
    guesses = {"straight": straight_guess(task), "geodesic": geodesic_guess(arm, task)}
    solves: list[Solution] = []

    def run(problem, n, guess, limit=None) -> Solution:
        solution = solve(arm, task, problem, n, guess, peak_limit=limit, scale=scale,
                         gauss_points=gauss_points)
        solves.append(solution)
        say(f"  {problem:<17} N={n:<4} limit={'-' if limit is None else f'{limit:.4g}':<10} "
            f"W={solution.work:.6g} J peak={solution.peak:.6g} Nm {solution.status} "
            f"{solution.iterations} it {solution.seconds:.1f} s")
        return solution

    min_peak = _best([run("min_peak", coarse, g) for g in guesses.values()])
    loose = [run("min_work_at_peak", coarse, g, LOOSE_LIMIT * min_peak.peak)
             for g in guesses.values()]
    min_work = _best([run("min_work", coarse, motion_guess(s.motion)) for s in loose])
    span = (min_peak.peak, min_work.peak)    # coarse: the main mesh's come later
    limits = front_limits(*span, peaks)
    peaks = len(limits)
    # best[i]: the best motion found within limits[i]. First from both cold starts at every
    # limit, then sweeps alternately loose to tight (the first from min W) and tight to loose
    # (the first from min peak), each limit from its neighbour's best (a motion within a tighter
    # limit is one within a looser one too: a candidate as it is), at least MIN_SWEEPS and then
    # until a sweep improves no point by more than SWEEP_TOLERANCE, at most MAX_SWEEPS; a start
    # already tried at a limit is not tried again.
    tried: set[tuple[int, int]] = set()

    def attempt(index: int, seed: Solution | None) -> list[Solution]:
        if seed is None or (id(seed), index) in tried:
            return []
        tried.add((id(seed), index))
        return [run("min_work_at_peak", coarse, motion_guess(seed.motion), limits[index])]

    best = {index: _best([run("min_work_at_peak", coarse, g, limits[index])
                          for g in guesses.values()]) for index in range(peaks)}
    for sweep in range(MAX_SWEEPS):
        tightening = sweep % 2 == 0
        improved = False
        for index in (reversed(range(peaks)) if tightening else range(peaks)):
            if tightening:
                candidates = attempt(index, best.get(index + 1, min_work))
            else:
                tighter = best[index - 1] if index else None
                candidates = attempt(index, tighter or min_peak) + ([tighter] if tighter else [])
            chosen = _best([best[index], *candidates])
            improved |= chosen.work < best[index].work * (1 - SWEEP_TOLERANCE)
            best[index] = chosen
        if sweep + 1 >= MIN_SWEEPS and not improved:
            break
    front = [best[index] for index in range(peaks)]
    if front:
        min_work = _best([min_work, run("min_work", coarse, motion_guess(front[-1].motion))])
        min_peak = _best([min_peak, run("min_peak", coarse, motion_guess(front[0].motion))])

    fine_peak = run("min_peak", intervals, motion_guess(min_peak.motion))
    fine_front = [run("min_work_at_peak", intervals, motion_guess(s.motion), limit)
                  for s, limit in zip(front, limits)]
    for index in range(1, peaks):   # a looser limit that ended above a tighter one: again
        if fine_front[index].work > fine_front[index - 1].work:
            tried = run("min_work_at_peak", intervals,
                        motion_guess(fine_front[index - 1].motion), limits[index])
            fine_front[index] = _best([tried, fine_front[index], fine_front[index - 1]])
    fine_work = run("min_work", intervals, motion_guess(min_work.motion))
    if fine_front and fine_work.work > fine_front[-1].work:
        fine_work = _best([fine_work, run("min_work", intervals,
                                          motion_guess(fine_front[-1].motion))])
    floor_ = floor(arm, task)

    def entry(fine: Solution, rough: Solution) -> dict:
        checks = reevaluate(arm, task, fine)
        return {"work_J": fine.work, "peak_Nm": fine.peak,
                "exact_work_J": checks["exact"]["work_J"],
                "exact_peak_Nm": checks["exact"]["peak_Nm"],
                "grid_work_J": checks["grid"]["work_J"],
                "grid_peak_Nm": checks["grid"]["peak_Nm"],
                "coarse_work_J": rough.work, "coarse_peak_Nm": rough.peak,
                "refinement_change": fine.value / rough.value - 1,
                "success": fine.success, "iterations": fine.iterations,
                "seconds": round(fine.seconds, 2)}

    work_entry = entry(fine_work, min_work)
    # W_N - W_inf ~ c / N (the push takes one interval): first-order extrapolation to N = inf
    work_entry["extrapolated_work_J"] = 2 * fine_work.work - min_work.work
    front_entries = [{"peak_limit_Nm": float(limit), **entry(fine, rough)}
                     for limit, fine, rough in zip(limits, fine_front, front)]
    peak_entry = entry(fine_peak, min_peak)
    entries = [work_entry, peak_entry, *front_entries]
    gaps = [max(abs(e["exact_work_J"] / e["work_J"] - 1), abs(e["exact_peak_Nm"] / e["peak_Nm"] - 1),
                abs(e["grid_work_J"] / e["work_J"] - 1)) for e in entries]
    return {
        "robot": arm.name, "joints": arm.n_joints, "gravity_m_s2": arm.gravity,
        "torque_limits_Nm": None if arm.torque_limits is None else list(arm.torque_limits),
        "joint_limits_deg": (None if arm.joint_limits is None
                             else np.degrees(arm.joint_limits).round(9).tolist()),
        "task": {"start_deg": np.degrees(task.start).round(9).tolist(),
                 "end_deg": np.degrees(task.end).round(9).tolist(),
                 "duration_s": task.duration},
        "method": {"intervals": intervals, "coarse_intervals": coarse,
                   "gauss_points": gauss_points, "torque_scale_Nm": scale,
                   "starts": list(guesses), "loose_limit_over_min_peak": LOOSE_LIMIT,
                   # the front's limits are spaced geometrically strictly between these two
                   "front_span_Nm": [span[0], span[1]]},
        "floor": floor_,
        "min_work": work_entry,
        "min_peak": peak_entry,
        "front": front_entries,
        "checks": {
            "all_succeeded": all(e["success"] for e in entries),
            "failed_solves": sum(not s.success for s in solves),
            "min_work_over_floor": (fine_work.work / floor_["floor_J"]
                                    if floor_["floor_J"] > 0 else None),
            "max_refinement_change_front": max(abs(e["refinement_change"])
                                               for e in [peak_entry, *front_entries]),
            "refinement_change_min_work": work_entry["refinement_change"],
            "max_reevaluation_gap": max(gaps),
        },
        "solves": len(solves),
        "seconds": round(time.perf_counter() - began, 1),
        "cpu_seconds": round(time.process_time() - began_cpu, 1),
    }


def format_reference(result: dict) -> str:
    """The reference as a short text table."""
    floor_ = result["floor"]
    method = result["method"]
    lines = [f"{result['robot']} ({result['joints']} links, g = {result['gravity_m_s2']:g} m/s^2), "
             f"T = {result['task']['duration_s']:g} s, N = {method['intervals']} intervals "
             f"(check: {method['coarse_intervals']}), {method['gauss_points']} Gauss points",
             f"floor:    {floor_['floor_J']:.6g} J  ({floor_['note']})"]
    work, peak = result["min_work"], result["min_peak"]
    lines.append(f"min W:    {work['work_J']:.6g} J at peak {work['peak_Nm']:.4g} Nm "
                 f"(N/2: {work['coarse_work_J']:.6g} J; extrapolated to N = inf: "
                 f"{work['extrapolated_work_J']:.6g} J)")
    lines.append(f"min peak: {peak['peak_Nm']:.6g} Nm with W {peak['work_J']:.4g} J "
                 f"(N/2: {peak['coarse_peak_Nm']:.6g} Nm)")
    lines.append("front W*(P):")
    lines.append(f"  {'limit Nm':>11} {'W J':>12} {'W N/2':>12} {'change':>8} "
                 f"{'exact W':>12} {'exact peak':>11}")
    for e in result["front"]:
        lines.append(f"  {e['peak_limit_Nm']:11.5g} {e['work_J']:12.6g} {e['coarse_work_J']:12.6g} "
                     f"{e['refinement_change']:+8.2%} {e['exact_work_J']:12.6g} "
                     f"{e['exact_peak_Nm']:11.5g}")
    checks = result["checks"]
    lines.append(f"checks: every optimum reported succeeded: {checks['all_succeeded']} "
                 f"({checks['failed_solves']} of {result['solves']} solves failed); the largest gap to the "
                 f"re-evaluations {checks['max_reevaluation_gap']:.2%}; largest refinement change "
                 f"(peak and front) {checks['max_refinement_change_front']:.2%}, of min W "
                 f"{checks['refinement_change_min_work']:+.2%}")
    lines.append(f"{result['solves']} solves in {result['seconds']:.0f} s "
                 f"({result['cpu_seconds']:.0f} s CPU)")
    return "\n".join(lines) + "\n"


#: What the numbers of the JSON output mean (its "about" entry).
def refine_min_peak(arm: Arm, task: Task, meshes: list[int], gauss_points: int = GAUSS_POINTS,
                    say: Callable[[str], None] | None = None) -> list[dict]:
    """Min peak (b) on each mesh of ``meshes`` in turn, the first from the straight line and the
    geodesic (the better kept), every other from the last one's motion: how the min peak
    moves as the mesh is refined. Each entry: ``intervals``, ``peak_Nm`` (the mesh's),
    ``exact_peak_Nm`` (re-evaluated, :func:`reevaluate`), ``max_speed_rad_s`` (J,) of the
    motion, ``success`` and ``seconds``."""
    say = say or (lambda text: None)
    scale = torque_scale(arm, task)
    entries, last = [], None
    for n in meshes:
        guesses = ([straight_guess(task), geodesic_guess(arm, task)] if last is None
                   else [motion_guess(last.motion)])
        last = _best([solve(arm, task, "min_peak", n, g, scale=scale, gauss_points=gauss_points)
                      for g in guesses])
        _, qd, _ = last.motion.states(np.linspace(0.0, task.duration, 40 * n + 1))
        entries.append({"intervals": n, "peak_Nm": last.peak,
                        "exact_peak_Nm": reevaluate(arm, task, last)["exact"]["peak_Nm"],
                        "max_speed_rad_s": np.abs(qd).max(axis=0).round(3).tolist(),
                        "success": last.success, "seconds": round(last.seconds, 1)})
        say(f"  min_peak N={n:<4} peak={last.peak:.6g} Nm exact "
            f"{entries[-1]['exact_peak_Nm']:.6g} Nm {last.status} {last.seconds:.1f} s")
    return entries


ABOUT = ("Reference optima by direct collocation (tests/collocation.py). floor: W >= d^2/T^2 "
         "(horizontal) or the net work |dV| (gravity). For min_work, min_peak and every front "
         "point (min W subject to peak <= peak_limit_Nm): work_J and peak_Nm are the collocation's "
         "values on the main mesh (method.intervals); exact_* the same motion re-evaluated from "
         "exact states with a 12-node Gauss rule per interval, grid_* by forward differences on a "
         "uniform grid (what a real motion achieves); coarse_* the optimum on half the intervals, "
         "refinement_change the relative change of the optimum from there. min_work has no "
         "minimum (shorter pushes do less work at higher peaks): its value is the mesh's, "
         "extrapolated_work_J a first-order estimate of the infimum. Values are the best local "
         "optima found: upper bounds on the true optima.")


def main(argv: list[str] | None = None) -> int:
    """``python tests/collocation.py CONFIG [--set key=value ...] [--peaks N] [--json]``."""
    from search.config import ConfigError, load_config, parse_override
    parser = argparse.ArgumentParser(
        prog="tests/collocation.py",
        description="Reference optima of a config's task by direct collocation: the floor, "
                    "min W, min peak torque and the front W*(P).")
    parser.add_argument("config", help="a run YAML (its robot and task are used)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a config key, as `search run --set`")
    parser.add_argument("--peaks", type=int, default=DEFAULT_PEAKS,
                        help=f"front points between min peak and min W (default {DEFAULT_PEAKS})")
    parser.add_argument("--intervals", type=int, default=DEFAULT_INTERVALS,
                        help=f"intervals of the main mesh (default {DEFAULT_INTERVALS}; the "
                             f"check uses half)")
    parser.add_argument("--gauss-points", type=int, default=GAUSS_POINTS,
                        help=f"Gauss-Legendre nodes per interval (default {GAUSS_POINTS})")
    parser.add_argument("--refine-min-peak", metavar="N,N,...",
                        help="only min peak, on these meshes in turn (each from the last's "
                             "motion): its refinement, as JSON lines")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = parser.parse_args(argv)
    try:
        overrides = [parse_override(text) for text in args.set or []]
        config, _ = load_config(args.config, overrides)
    except ConfigError as error:
        print(f"collocation: error: {error}", file=sys.stderr)
        return 2
    say = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    if args.refine_min_peak:
        meshes = [int(text) for text in args.refine_min_peak.split(",")]
        for entry in refine_min_peak(config.robot_model(), config.task_model(), meshes,
                                     args.gauss_points, say):
            print(json.dumps(entry), flush=True)
        return 0
    result = reference(config.robot_model(), config.task_model(), intervals=args.intervals,
                       peaks=args.peaks, gauss_points=args.gauss_points, say=say)
    result = {"about": ABOUT, "config": str(args.config), "overrides": args.set or [], **result}
    if args.json:
        print(json.dumps(result, indent=1, allow_nan=False))
    else:
        print(format_reference(result), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
