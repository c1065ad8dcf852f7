"""Work and peak torques from analytic states, with a quadrature that resolves every phase.

The paper's evaluator (:mod:`search.dynamics.inverse`) differentiates sampled angles by forward
differences on a uniform grid and sums |Gamma qd| dt. That is exact only in the limit dt -> 0:
a push a few samples long is under-resolved, and a search over families with short phases can
then score below what physics allows (below the floor 2 max K).

Families that know their derivatives (:mod:`search.trajectories.spline`) give q, qd and qdd
exactly at any time, so the only approximation left is the quadrature of the work integral

    W_i = integral_0^T |Gamma_i(t) qd_i(t)| dt.

This module evaluates that integral with explicit weights. :func:`gauss_legendre` builds the
rule the families use: the time axis is cut at every breakpoint of the trajectory (knots, phase
boundaries, where derivatives of the torque may jump), and each piece gets the same number of
Gauss-Legendre nodes. The rule's accuracy on a piece does not depend on the piece's length, so
a 0.05 s push gets as many nodes as a 5 s coast and shortening a phase cannot hide work, while
the whole motion needs only a few hundred nodes (a uniform grid fine enough for the shortest
push would need tens of thousands). Each piece also has a node of weight zero just inside each
end, so the peak torque sees the ends of every piece, from both sides where it jumps.

Inside a piece the integrand is smooth except where a joint's power changes sign, a kink of
|.|; there any rule is only second order in the piece length (a uniform trapezoid rule as much as
a Gauss rule), which is why the families also cut long phases into several pieces. On every
solution of the CMA-ES runs of the families the rule and a 10x finer uniform grid agreed
within 0.2 % (see search.trajectories.spline).

:func:`evaluate_states` runs the compiled kernels where numba is installed
(:func:`search.dynamics.closed_form_kernels.evaluate_states_fused`,
:func:`search.dynamics.rne_kernels.evaluate_states_rne_fused`); :func:`evaluate_states_numpy` is
the reference they are tested against, and the path without numba.

Shapes are batch first: (P, S, J) for P trajectories sampled at S times, J joints. SI units.
"""
from __future__ import annotations

import functools

import numpy as np

from search.dynamics import rne_kernels
from search.dynamics.arm import Arm
from search.dynamics.closed_form_kernels import (check_states, evaluate_states_fused,
                                                 node_weights, numba_available)
from search.dynamics.evaluation import Evaluation
from search.dynamics.inverse import closed_form_applies, torques

#: Samples (trajectories x nodes) evaluated per numpy chunk; bounds the temporaries' memory.
CHUNK_SAMPLES = 1 << 16


#: Where a piece's end nodes sit, as a fraction of the piece's length inside it: close enough to
#: give the one-sided limit of a torque that jumps at the breakpoint, far enough to fall inside.
END_NODE_INSET = 1e-9


def gauss_legendre(breakpoints: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """A composite Gauss-Legendre rule on the pieces between breakpoints, with end nodes.

    Each piece [b_k, b_{k+1}] gets ``order`` Gauss-Legendre nodes (exact for polynomials of
    degree 2 order - 1 on the piece) and, of weight zero, a node just inside each of its ends
    (``END_NODE_INSET``), so the peak torque sees both one-sided limits where the torque jumps
    at a breakpoint. Pieces of zero length get zero weights.

    Args:
        breakpoints: non-decreasing times in s, shape (B,) or (P, B), B >= 2.
        order: Gauss-Legendre nodes per piece, >= 1.

    Returns:
        (times, weights), each of shape (..., (B - 1) rule_size(order)), times non-decreasing
        within [b_first, b_last], weights in s summing to b_last - b_first.
    """
    breakpoints = np.asarray(breakpoints, dtype=float)
    x, w = reference_rule(order)
    left, right = breakpoints[..., :-1, None], breakpoints[..., 1:, None]
    half = 0.5 * (right - left)
    lead = breakpoints.shape[:-1]
    times = (left + half * (x + 1.0)).reshape(lead + (-1,))      # piece by piece
    weights = (half * w).reshape(lead + (-1,))
    return times, weights


#: The widest gap between neighbouring nodes of a piece's rule, as a fraction of the piece:
#: wider gaps get nodes of weight zero, evenly spaced, that only the peak torque reads. At the
#: Gauss nodes alone (up to 0.24 of the piece apart with 6) a search shapes its motions to touch
#: a peak limit there and pass it between them: the lowest-peak motions of ``slp`` had torques
#: 19 % above their peak at the nodes (the paper's arm in a vertical plane), 10 % (a 2-link
#: one), 1-2 % in the horizontal plane; with gaps of at most 1/7, 0.7 %, 2.2 % and 0.5 %
#: (three more nodes with 6 Gauss nodes: 11 a piece).
PEAK_GAP = 1.0 / 7.0


def reference_rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    """The rule :func:`gauss_legendre` puts on each piece, on [-1, 1], each of shape
    (:func:`rule_size`,): ``order`` Gauss-Legendre nodes and weights between two end nodes of
    weight zero, and in each gap wider than :data:`PEAK_GAP` of the piece nodes of weight zero
    evenly spaced, as few as leave none wider. A piece [b, c] gets nodes
    b + (c - b) / 2 (x + 1) and weights (c - b) / 2 w."""
    x, w = np.polynomial.legendre.leggauss(order)
    x = np.concatenate([[-1 + 2 * END_NODE_INSET], x, [1 - 2 * END_NODE_INSET]])
    w = np.concatenate([[0.0], w, [0.0]])
    parts = np.ceil(np.diff(x) / (2 * PEAK_GAP) - 1e-9).astype(int)      # pieces of each gap
    between = np.concatenate([x[k] + (x[k + 1] - x[k]) * np.arange(1, n) / n
                              for k, n in enumerate(parts)] + [np.empty(0)])
    x, w = np.concatenate([x, between]), np.concatenate([w, np.zeros(between.size)])
    order_of = np.argsort(x, kind="stable")
    return x[order_of], w[order_of]


@functools.lru_cache(maxsize=None)
def rule_size(order: int) -> int:
    """Nodes of :func:`reference_rule` on each piece."""
    return int(reference_rule(order)[0].size)


def trapezoid_weights(n_samples: int, dt: float) -> np.ndarray:
    """Trapezoid-rule weights on a uniform grid of ``n_samples`` samples ``dt`` s apart, (S,)."""
    weights = np.full(n_samples, float(dt))
    weights[[0, -1]] = 0.5 * dt
    return weights


def evaluate_states(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                    dt_or_weights: float | np.ndarray, arm: Arm,
                    threads: int | None = None) -> Evaluation:
    """Work and peak torques of trajectories given by their exact states at quadrature nodes.

    Gamma = A(q) qdd - b(q, qd) (eq. 4) at every node (recursive Newton-Euler for an arm other
    than the paper's model), then W_i = sum_s w_s |Gamma_i qd_i| and peak_i = max_s |Gamma_i|
    over all nodes (zero-weight ones included). With numba, by the compiled kernels
    (:func:`search.dynamics.closed_form_kernels.evaluate_states_fused` for the paper's model,
    :func:`search.dynamics.rne_kernels.evaluate_states_rne_fused` for any other arm), which agree
    with the numpy reference :func:`evaluate_states_numpy` to ~1e-15 relative; without, by it.

    Args:
        q, qd, qdd: angles (rad), velocities (rad/s), accelerations (rad/s^2) at S nodes,
            each of shape (P, S, J).
        dt_or_weights: a time step in s, for S uniform samples spanning the motion end to end
            (trapezoid rule: weights dt, and dt / 2 at both ends); or quadrature weights in s of
            shape (S,) or (P, S), such as those of :func:`gauss_legendre`.
        arm: the arm (1 to 6 links).
        threads: numba threads (None: numba's default; 1: the calling thread only); the
            results do not depend on it. Ignored without numba.

    Returns:
        An :class:`Evaluation`: work (P, J) in J and peak_torque (P, J) in Nm.
    """
    if not numba_available():
        return evaluate_states_numpy(q, qd, qdd, dt_or_weights, arm)
    if closed_form_applies(arm):
        return evaluate_states_fused(q, qd, qdd, dt_or_weights, arm, threads=threads)
    return rne_kernels.evaluate_states_rne_fused(q, qd, qdd, dt_or_weights, arm,
                                                 threads=threads)


def evaluate_states_numpy(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                          dt_or_weights: float | np.ndarray, arm: Arm) -> Evaluation:
    """:func:`evaluate_states` in numpy, chunked over trajectories: the reference, and the path
    without numba. Torques by :func:`search.dynamics.inverse.torques` (the closed form for the
    paper's model, recursive Newton-Euler otherwise); arguments and result as
    :func:`evaluate_states`."""
    q, qd, qdd = check_states(q, qd, qdd, arm.n_joints)
    n_traj, n_nodes, n_joints = q.shape
    weights = node_weights(dt_or_weights, n_traj, n_nodes)
    work = np.empty((n_traj, n_joints))
    peak = np.empty((n_traj, n_joints))
    step = max(1, CHUNK_SAMPLES // n_nodes)
    with np.errstate(invalid="ignore", over="ignore"):
        for start in range(0, n_traj, step):  # chunks of trajectories, to bound memory
            block = slice(start, start + step)
            torque = torques(q[block], qd[block], qdd[block], arm)
            w = weights if weights.shape[0] == 1 else weights[block]
            work[block] = (np.abs(torque * qd[block]) * w[:, :, None]).sum(axis=1)
            peak[block] = np.abs(torque).max(axis=1)
    return Evaluation(work=work, peak_torque=peak)
