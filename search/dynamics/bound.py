"""A physical lower bound on the mechanical work of a rest-to-rest motion.

For an arm in the horizontal plane (no gravity) the kinetic energy is K = 1/2 qd^T A(q) qd, and
sum_i |Gamma_i qd_i| >= |sum_i Gamma_i qd_i| = |dK/dt|. A motion that starts and ends at rest
therefore needs

    W >= integral |dK/dt| dt >= 2 max K >= (1/T) integral qd^T A qd dt >= L^2 / T^2 >= d^2 / T^2,

where L is the length of its path in the metric A (Cauchy-Schwarz) and d the geodesic distance
between the two postures in that metric. The start and end angles are taken exactly (no wrapping
modulo 2 pi). Along a geodesic at constant speed no torque is needed at all, so what the motion
that follows it still pays is spent speeding up and slowing down, where the first inequality is
strict as soon as a joint's power has the sign opposite to dK/dt: on the paper's task, following
the geodesic with 0.64 s parabolic blends costs 1.34 times the bound.

The geodesic is found numerically: the discrete path energy E = sum_k dq_k^T A(q_mid,k) dq_k of a
polyline of M segments is minimised over its interior vertices (preconditioned nonlinear
conjugate gradients), from several starting paths, and M is doubled until d changes by less than
a tolerance. At a minimum the polyline has constant speed and d^2 ~= M E. The optimiser finds
local minima, so d is the best one of those found from the starts tried (on the paper's task all
19 starts, and 300 random ones tried once, end no lower); ``tests/test_bound.py`` checks that no
trajectory tried falls below. The polyline's d approaches the continuous one from above as
1/M^2: on the paper's task it changes by 3.6e-5 (relative) from M = 64 to M = 128, where it lies
about 1.2e-5 above the limit.

The argument needs an arm without gravity (a planar arm in the horizontal plane, a spatial arm
with gravity (0, 0, 0)): with gravity, sum_i Gamma_i qd_i = d(K + V)/dt, and
a motion may let its weight do part of the work (lowering the arm) or must pay to lift it, so
d^2 / T^2 bounds nothing. :func:`work_lower_bound` refuses an arm with gravity
(:class:`BoundNotApplicable`) rather than return a wrong number. What holds there is the net work,
W >= |V(end) - V(start)| (:func:`potential_energy_change`), a weaker floor that ignores the
kinetic energy; :func:`bound_summary` (``search bound``) reports it, marked as such, for an arm
with gravity. For any arm without gravity the
metric is its mass matrix: the paper's closed form (eq. 2) for the paper's model, recursive
Newton-Euler (:func:`search.dynamics.rne.mass_matrix`) for every other planar arm, and
:func:`search.dynamics.spatial.mass_matrix` for a ``SpatialArm`` (a URDF robot); the potential
energy of either by :func:`search.dynamics.rne.potential_energy`, which sends a ``SpatialArm``
to :func:`search.dynamics.spatial.potential_energy`.

Units: angles in rad; A in kg m^2; d in sqrt(kg m^2) rad = sqrt(J) s; the bound in J.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.fft import dst
from scipy.optimize import minimize

from search.dynamics import closed_form_kernels, inverse, rne, spatial_kernels
from search.dynamics.spatial import SpatialArm
from search.dynamics.arm import Arm
from search.dynamics.task import Task

#: A mass matrix: joint angles in rad, shape (..., J), to A in kg m^2, shape (..., J, J).
MassMatrix = Callable[[np.ndarray], np.ndarray]

#: Amplitudes in rad of the sine bumps added to one joint of the straight line to build the
#: curved starting paths (each with both signs). Low-work paths of the paper's task swing a joint
#: by about 1.7 rad away from the straight line, so the starts span half to twice that.
BUMP_AMPLITUDES = (0.5, 1.0, 2.0)

#: Central-difference step in rad for the derivatives of A: about the cube root of the machine
#: epsilon, which balances truncation and rounding errors for angles of order 1.
DERIVATIVE_STEP = 1e-5


class BoundNotApplicable(ValueError):
    """The work bound does not hold for this arm (gravity); the message names the key and why.

    Callers that need d^2 / T^2 catch it (``search.config.build.work_bound`` gives NaN, results
    files null); ``search bound`` reports the net-work floor instead (:func:`bound_summary`).
    """

    def __init__(self, reason: str):
        super().__init__(f"robot.gravity: {reason}")
        self.reason = reason


def not_applicable_reason(arm: Arm) -> str | None:
    """Why the bound d^2 / T^2 does not hold for ``arm`` (an arm with gravity), or None.

    Any arm: a planar :class:`Arm` (scalar g) or a ``SpatialArm`` (a gravity vector); both say
    ``has_gravity`` and ``gravity_magnitude``."""
    if not arm.has_gravity:
        return None
    where = ("in the vertical plane: it holds for an arm in the horizontal plane (gravity 0) only"
             if isinstance(arm, Arm) else "with gravity: it holds for an arm without gravity "
             "(robot.gravity [0, 0, 0]) only")
    return (f"no bound d^2/T^2 on W {where}, and {arm.name!r} has gravity "
            f"{arm.gravity_magnitude:g} m/s^2, whose potential energy can pay for part of a "
            f"motion (what holds is the weaker net work |V(end) - V(start)|, see search bound)")


def potential_energy_change(arm: Arm, task: Task) -> float:
    """|V(end) - V(start)| in J: with gravity, a weaker bound on W that does hold.

    sum_i |Gamma_i qd_i| >= |sum_i Gamma_i qd_i| = |d(K + V)/dt|, and K = 0 at both ends of a
    rest-to-rest motion, so W >= |Delta V| (0 in the horizontal plane).
    """
    postures = np.stack([np.asarray(task.start, dtype=float), np.asarray(task.end, dtype=float)])
    start, end = rne.potential_energy(postures, arm)
    return float(abs(end - start))


@dataclass(frozen=True, eq=False)
class Geodesic:
    """A numerically minimal path between two postures in the kinetic-energy metric.

    Attributes:
        distance: geodesic distance d in sqrt(J) s (sqrt(kg) m rad).
        path: the polyline's vertices in rad, shape (M + 1, J), from start to end, at (nearly)
            constant speed in the metric.
        segments: M, the number of segments of the final polyline.
        start_distances: (label, d) of every starting path after its optimisation on the coarsest
            polyline, in the order tried; the best one was refined.
        converged: whether the relative change of d on the last doubling of M was below the
            tolerance (False when ``max_segments`` stopped the refinement first).
    """

    distance: float
    path: np.ndarray
    segments: int
    start_distances: tuple[tuple[str, float], ...]
    converged: bool


@dataclass(frozen=True, eq=False)
class WorkBound:
    """The lower bound d^2 / T^2 on the mechanical work of a task.

    Attributes:
        bound: the lower bound on the total work W in J.
        distance: geodesic distance d between the task's postures in sqrt(J) s.
        duration: the task's duration T in s.
        geodesic: the geodesic behind ``distance``.
    """

    bound: float
    distance: float
    duration: float
    geodesic: Geodesic


def discrete_energy(mass_matrix: MassMatrix, vertices: np.ndarray) -> np.ndarray:
    """Discrete path energy E = sum_k dq_k^T A(q_mid,k) dq_k of polylines (midpoint rule).

    Args:
        mass_matrix: A(q), see :data:`MassMatrix`.
        vertices: polyline vertices in rad, shape (..., M + 1, J).

    Returns:
        E in kg m^2 rad^2 (J s^2), shape (...). For a constant-speed polyline, M E ~= L^2.
    """
    vertices = np.asarray(vertices, dtype=float)
    dq = np.diff(vertices, axis=-2)
    a = mass_matrix(0.5 * (vertices[..., 1:, :] + vertices[..., :-1, :]))
    return np.einsum("...mi,...mij,...mj->...", dq, a, dq)


def path_length(mass_matrix: MassMatrix, vertices: np.ndarray) -> np.ndarray:
    """Length sum_k sqrt(dq_k^T A(q_mid,k) dq_k) of polylines in the metric A (midpoint rule).

    Args:
        mass_matrix: A(q), see :data:`MassMatrix`.
        vertices: polyline vertices in rad, shape (..., M + 1, J).

    Returns:
        L in sqrt(J) s, shape (...).
    """
    vertices = np.asarray(vertices, dtype=float)
    dq = np.diff(vertices, axis=-2)
    a = mass_matrix(0.5 * (vertices[..., 1:, :] + vertices[..., :-1, :]))
    return np.sqrt(np.einsum("...mi,...mij,...mj->...m", dq, a, dq)).sum(axis=-1)


def _energy_and_gradient(mass_matrix: MassMatrix, vertices: np.ndarray
                         ) -> tuple[float, np.ndarray]:
    """E of one polyline (M + 1, J) and its gradient with respect to every vertex, (M + 1, J).

    The derivatives of A come from central differences, all in one batched call of
    ``mass_matrix`` so that any callable works.
    """
    n_joints = vertices.shape[1]
    dq = np.diff(vertices, axis=0)  # (M, J)
    mid = 0.5 * (vertices[1:] + vertices[:-1])
    shifts = DERIVATIVE_STEP * np.eye(n_joints)
    points = np.concatenate([mid[None], mid[None] + shifts[:, None], mid[None] - shifts[:, None]])
    a_all = mass_matrix(points)  # (1 + 2J, M, J, J)
    a = a_all[0]
    da = (a_all[1:1 + n_joints] - a_all[1 + n_joints:]) / (2 * DERIVATIVE_STEP)  # (J, M, J, J)
    a_dq = np.einsum("mij,mj->mi", a, dq)
    energy = float(np.sum(dq * a_dq))
    # dE/dq_mid,k along joint j, shared half and half by the segment's two vertices.
    midpoint_term = 0.5 * np.einsum("mi,jmik,mk->mj", dq, da, dq)
    gradient = np.zeros_like(vertices)
    gradient[1:] += 2 * a_dq + midpoint_term
    gradient[:-1] += -2 * a_dq + midpoint_term
    return energy, gradient


def _preconditioner(mass_matrix: MassMatrix, straight: np.ndarray, scale: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Weights w (M - 1,) and a map R (J, J): interior vertices = straight line + S(w C) R.

    The Hessian of E is close to 2 L (x) A, with L = tridiag(-1, 2, -1) the discrete Laplacian
    along the path: its condition number grows as M^2 (and with that of A), and so would the
    number of iterations. S is the orthonormal sine transform (DST-I, applied by FFT), which
    diagonalises L with eigenvalues lambda; w = lambda^-1/2 and R = sqrt(scale) A_mean^-1/2
    make the Hessian of E / scale close to 2 I in the dimensionless variables C.
    """
    segments = straight.shape[0] - 1
    weights = 1.0 / (2.0 * np.sin(0.5 * np.pi * np.arange(1, segments) / segments))
    mean_a = mass_matrix(straight).mean(axis=0)
    values, vectors = np.linalg.eigh(0.5 * (mean_a + mean_a.T))
    return weights, np.sqrt(scale) * (vectors / np.sqrt(values)) @ vectors.T


def _minimise_energy(mass_matrix: MassMatrix, path: np.ndarray) -> np.ndarray:
    """Vertices (M + 1, J) of a local minimum of E, interior vertices free, from ``path``."""
    start, end = path[0], path[-1]
    n_vertices = path.shape[0]
    straight = start + np.linspace(0.0, 1.0, n_vertices)[:, None] * (end - start)
    # Normalised by the straight line's energy, the objective is of order 1 whatever the arm,
    # so the absolute stopping tolerance below means the same thing for every arm.
    scale = float(discrete_energy(mass_matrix, straight))
    weights, r = _preconditioner(mass_matrix, straight, scale)
    shape = (n_vertices - 2, start.shape[0])

    def vertices(c: np.ndarray) -> np.ndarray:
        interior = dst(weights[:, None] * c.reshape(shape), type=1, axis=0, norm="ortho") @ r
        return straight + np.pad(interior, ((1, 1), (0, 0)))

    def objective(c: np.ndarray) -> tuple[float, np.ndarray]:
        energy, gradient = _energy_and_gradient(mass_matrix, vertices(c))
        # S is symmetric and orthonormal: the chain rule applies S, w and R^T again.
        gradient_c = weights[:, None] * dst(gradient[1:-1] @ r.T, type=1, axis=0, norm="ortho")
        return energy / scale, gradient_c.ravel() / scale

    initial = dst((path[1:-1] - straight[1:-1]) @ np.linalg.inv(r), type=1, axis=0,
                  norm="ortho") / weights[:, None]
    # Nonlinear conjugate gradients, not L-BFGS-B: preconditioned, both take a few dozen
    # iterations, but scipy's L-BFGS-B makes many tiny BLAS calls that a multithreaded OpenBLAS
    # slows down tenfold on a loaded machine. With a Hessian close to 2 I, a gradient below
    # gtol = 1e-6 leaves a relative error of about 1e-12 in E.
    result = minimize(objective, initial.ravel(), jac=True, method="CG",
                      options={"maxiter": 20000, "gtol": 1e-6})
    return vertices(result.x)


def starting_paths(start: np.ndarray, end: np.ndarray, segments: int,
                   amplitudes: tuple[float, ...] = BUMP_AMPLITUDES) -> dict[str, np.ndarray]:
    """The deterministic starting polylines: the straight line and one-joint sine bumps.

    Args:
        start, end: postures in rad, shape (J,).
        segments: M.
        amplitudes: bump amplitudes in rad; each is tried on every joint with both signs.

    Returns:
        label -> vertices in rad, shape (M + 1, J); the straight line first.
    """
    s = np.linspace(0.0, 1.0, segments + 1)
    straight = start + s[:, None] * (end - start)
    bump = np.sin(np.pi * s)
    paths = {"straight": straight}
    for joint in range(start.shape[0]):
        for amplitude in amplitudes:
            for sign in (1.0, -1.0):
                path = straight.copy()
                path[:, joint] += sign * amplitude * bump
                paths[f"joint {joint + 1} {sign * amplitude:+g} rad"] = path
    return paths


def _resample(path: np.ndarray, segments: int) -> np.ndarray:
    """A polyline (M + 1, J) resampled to ``segments`` segments, evenly in the vertex index.

    The optimum has constant speed, so even in the index is even in arc length.
    """
    old = np.linspace(0.0, 1.0, path.shape[0])
    new = np.linspace(0.0, 1.0, segments + 1)
    return np.stack([np.interp(new, old, path[:, j]) for j in range(path.shape[1])], axis=1)


def geodesic_distance(mass_matrix: MassMatrix, start, end, segments: int = 16,
                      tolerance: float = 1e-4, max_segments: int = 1024,
                      amplitudes: tuple[float, ...] = BUMP_AMPLITUDES) -> Geodesic:
    """The geodesic between two postures in the metric A(q), by discrete energy minimisation.

    Every starting path of :func:`starting_paths` is optimised on ``segments`` segments; the best
    is then refined by doubling M (warm-started from the previous optimum) until the relative
    change of d is below ``tolerance`` or M would exceed ``max_segments``. Deterministic.

    Args:
        mass_matrix: A(q), see :data:`MassMatrix`; any number of joints J.
        start, end: postures in rad, shape (J,), taken exactly (no wrapping modulo 2 pi).
        segments: M of the first, multi-start stage (at least 2).
        tolerance: relative change of d between two refinements at which to stop.
        max_segments: the largest M tried.
        amplitudes: bump amplitudes in rad of the curved starts.

    Returns:
        A :class:`Geodesic`.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    if start.shape != end.shape or start.ndim != 1:
        raise ValueError(f"start and end must be postures of the same shape (J,), got "
                         f"{start.shape} and {end.shape}")
    if segments < 2:
        raise ValueError("segments must be at least 2")
    if np.array_equal(start, end):
        path = np.repeat(start[None], segments + 1, axis=0)
        return Geodesic(0.0, path, segments, (("straight", 0.0),), True)

    def distance(path: np.ndarray) -> float:
        return float(np.sqrt((path.shape[0] - 1) * discrete_energy(mass_matrix, path)))

    optima = {label: _minimise_energy(mass_matrix, path)
              for label, path in starting_paths(start, end, segments, amplitudes).items()}
    start_distances = tuple((label, distance(path)) for label, path in optima.items())
    best_label = min(start_distances, key=lambda pair: pair[1])[0]
    path, d = optima[best_label], dict(start_distances)[best_label]
    converged = False
    while 2 * (path.shape[0] - 1) <= max_segments:
        refined = _minimise_energy(mass_matrix, _resample(path, 2 * (path.shape[0] - 1)))
        refined_d = distance(refined)
        change = abs(refined_d - d) / d
        path, d = refined, refined_d
        if change < tolerance:
            converged = True
            break
    return Geodesic(d, path, path.shape[0] - 1, start_distances, converged)


def robot_mass_matrix(arm: Arm) -> MassMatrix:
    """A(q) of ``arm``: the closed form (:func:`search.dynamics.inverse.mass_matrix`) for the
    paper's model, recursive Newton-Euler (:func:`search.dynamics.rne.mass_matrix`) for any other
    arm, a :class:`search.dynamics.spatial.SpatialArm` included (it goes to
    :func:`search.dynamics.spatial.mass_matrix`)."""
    if inverse.closed_form_applies(arm):
        return lambda q: inverse.mass_matrix(q, arm)
    if isinstance(arm, SpatialArm) and closed_form_kernels.numba_available():
        # The geodesic asks for A(q) hundreds of times: numpy's RNE took 15 s on the UR5.
        return lambda q: spatial_kernels.mass_matrix_fused(q, arm)
    return lambda q: rne.mass_matrix(q, arm)


@functools.lru_cache(maxsize=8)
def arm_geodesic(arm: Arm | SpatialArm, start: tuple, end: tuple) -> Geodesic:
    """:func:`geodesic_distance` in the arm's own metric (:func:`robot_mass_matrix`) between two
    postures (rad, tuples), with the default options: computed once a process (the bound and
    slp's lowest-work start, ``Problem.geodesic_genome``, share it; a few seconds on the 4-link
    example's arm)."""
    return geodesic_distance(robot_mass_matrix(arm), np.array(start), np.array(end))


def work_lower_bound(arm: Arm, task: Task, mass_matrix: MassMatrix | None = None,
                     **options) -> WorkBound:
    """The lower bound d^2 / T^2 on the total mechanical work of any motion that does ``task``.

    Args:
        arm: the arm, in the horizontal plane; its mass matrix (:func:`robot_mass_matrix`) is
            used unless ``mass_matrix`` is given.
        task: start and end postures (rad) and duration T (s); its time grid is not used.
        mass_matrix: A(q) of another arm (see :data:`MassMatrix`), overriding the arm's.
        **options: passed to :func:`geodesic_distance` (segments, tolerance, ...).

    Returns:
        A :class:`WorkBound`, ``bound`` in J.

    Raises:
        BoundNotApplicable: the arm has gravity (see the module docstring).
    """
    reason = not_applicable_reason(arm)
    if reason is not None:
        raise BoundNotApplicable(f"{reason}; what holds is W >= |V(end) - V(start)| = "
                                 f"{potential_energy_change(arm, task):.4g} J (the net work of "
                                 f"a rest-to-rest motion)")
    if mass_matrix is None and not options:
        geodesic = arm_geodesic(arm, tuple(task.start), tuple(task.end))
    else:
        metric = mass_matrix if mass_matrix is not None else robot_mass_matrix(arm)
        geodesic = geodesic_distance(metric, task.start, task.end, **options)
    return WorkBound(bound=geodesic.distance**2 / task.duration**2, distance=geodesic.distance,
                     duration=task.duration, geodesic=geodesic)


#: ``kind`` of :func:`bound_summary`: the geodesic bound d^2 / T^2 (horizontal plane) or the
#: net work |V(end) - V(start)| (gravity).
GEODESIC_BOUND, NET_WORK_FLOOR = "geodesic", "net_work"


def net_work_note(arm: Arm) -> str:
    """One line on the floor that holds with gravity: the net work, weaker than d^2 / T^2."""
    return (f"{arm.name!r} has gravity {arm.gravity_magnitude:g} m/s^2: d^2/T^2 does not "
            f"hold, so the floor is the net work W >= |V(end) - V(start)| (potential energy gained or "
            f"lost), a weaker floor that ignores the kinetic energy")


def bound_summary(arm: Arm, task: Task, mass_matrix: MassMatrix | None = None) -> dict:
    """The floor under the work of ``task`` as plain JSON-able values, for ``search bound``.

    In the horizontal plane the bound d^2 / T^2 (:func:`work_lower_bound`); with gravity the
    net work |V(end) - V(start)| (:func:`potential_energy_change`), which is weaker.

    Returns:
        A dict: ``robot``, ``kind`` (:data:`GEODESIC_BOUND` or :data:`NET_WORK_FLOOR`),
        ``bound_J`` (the floor in J), ``duration_s``. With gravity also ``note`` (what the floor
        is, :func:`net_work_note`) and ``potential_energy_change_J`` (V(end) - V(start), signed).
        In the horizontal plane also ``distance`` (sqrt(J) s), ``segments``, ``converged``,
        ``straight_line_bound_J`` (the bound over motions along the straight line in joint space,
        L_straight^2 / T^2, for comparison), ``swing_deg`` (per joint: start, end, min and max
        angle along the geodesic, deg), ``starts`` (label -> d of every starting path) and
        ``path_deg`` (the geodesic's vertices, deg).
    """
    if not_applicable_reason(arm) is not None:
        postures = np.stack([np.asarray(task.start, dtype=float),
                             np.asarray(task.end, dtype=float)])
        start, end = rne.potential_energy(postures, arm)
        return {"robot": arm.name, "kind": NET_WORK_FLOOR,
                "bound_J": potential_energy_change(arm, task), "duration_s": task.duration,
                "note": net_work_note(arm), "potential_energy_change_J": float(end - start)}
    metric = mass_matrix if mass_matrix is not None else robot_mass_matrix(arm)
    result = work_lower_bound(arm, task, mass_matrix=metric)
    path = result.geodesic.path
    straight = _resample(np.stack([task.start, task.end]), result.geodesic.segments)
    straight_length = float(path_length(metric, straight))
    degrees = np.degrees(path)
    return {
        "robot": arm.name,
        "kind": GEODESIC_BOUND,
        "bound_J": result.bound,
        "distance": result.distance,
        "duration_s": task.duration,
        "segments": result.geodesic.segments,
        "converged": result.geodesic.converged,
        "straight_line_bound_J": straight_length**2 / task.duration**2,
        "swing_deg": [{"joint": j + 1, "start": float(degrees[0, j]),
                       "end": float(degrees[-1, j]), "min": float(degrees[:, j].min()),
                       "max": float(degrees[:, j].max())} for j in range(path.shape[1])],
        "starts": dict(result.geodesic.start_distances),
        "path_deg": degrees.round(6).tolist(),
    }
