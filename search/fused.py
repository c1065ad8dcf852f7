"""Fused, parallel evaluator: work and peak torques in one pass per trajectory (numba).

Computes exactly what :func:`search.dynamics.evaluate_numpy` computes (same finite differences,
same closed-form A(theta) and b(theta, thetadot) of the paper's eq. 2-4, same sums), but walks
each trajectory once, sample by sample, keeping only the running sums and maxima: no
(P, N, 3) temporaries, so the kernel's memory is the (P, J) outputs only. Trajectories are
spread over threads with ``numba.prange``; each trajectory is computed by one thread in sample
order, so results do not depend on the thread count.

Per sample it takes 4 trigonometric calls (cos and sin of theta2 and theta3) and gets
cos/sin(theta2 + theta3) by angle addition; the robot's constant coefficients are folded before
the kernel is called.

numba is optional at import time: without it this module still imports, :func:`numba_available`
returns False, and :func:`evaluate_fused` raises an ImportError that says so (the numpy path,
:func:`search.dynamics.evaluate_numpy`, is the fallback).
"""
from __future__ import annotations

import numpy as np

from .dynamics import Evaluation, _check_closed_form
from .robot import Robot

try:
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None


def numba_available() -> bool:
    """True when numba can be imported, i.e. when :func:`evaluate_fused` can run."""
    return numba is not None


def robot_coefficients(robot: Robot) -> np.ndarray:
    """The constant coefficients of A(theta) and b(theta, thetadot) for the fused kernel.

    With c2 = cos theta2, c3 = cos theta3, c23 = cos(theta2 + theta3) (s for sines):

    * a22 = a22_0 + k2 c3, a12 = a22 + k12 c2 + k1 c23 / 2, a11 = a12 + a11_1 + k12 c2 + k1 c23 / 2,
      a23 = a33 + k2 c3 / 2, a13 = a23 + k1 c23 / 2, with a33 = m3 l3^2 / 3,
      a22_0 = (m2/3 + m3) l2^2 + a33, a11_1 = (m1/3 + m2 + m3) l1^2, k1 = m3 l3 l1, k2 = m3 l3 l2;
    * b uses k12 = (m2/2 + m3) l1 l2 and h1 = m3 l3 l1 / 2, h2 = m3 l3 l2 / 2 (kg m^2).

    Args:
        robot: a 3-link robot.

    Returns:
        float64 array (a11_1, a22_0, a33, k12, k1, k2, h1, h2), all in kg m^2.
    """
    _check_closed_form(robot, robot.n_joints)
    m1, m2, m3 = robot.masses
    l1, l2, l3 = robot.lengths
    a33 = m3 * l3**2 / 3
    a22_0 = (m2 / 3 + m3) * l2**2 + a33
    a11_1 = (m1 / 3 + m2 + m3) * l1**2
    k12 = (m2 / 2 + m3) * l1 * l2
    k1, k2 = m3 * l3 * l1, m3 * l3 * l2
    return np.array([a11_1, a22_0, a33, k12, k1, k2, 0.5 * k1, 0.5 * k2])


if numba is not None:

    @njit(parallel=True, fastmath=False, cache=True)
    def _evaluate_kernel(q, dt, coefficients):  # pragma: no cover - compiled, tested via wrapper
        """Work (J) and peak |Gamma| (Nm), each (P, 3), of q (P, N + 1, 3) rad, step dt s."""
        n_traj, n_samples = q.shape[0], q.shape[1]
        a11_1, a22_0, a33 = coefficients[0], coefficients[1], coefficients[2]
        k12, k1, k2 = coefficients[3], coefficients[4], coefficients[5]
        h1, h2 = coefficients[6], coefficients[7]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for p in prange(n_traj):
            x = q[p]
            # Velocity at k = 0, then carried: qd_k = (q_{k+1} - q_k) / dt, as in numpy.
            d1 = (x[1, 0] - x[0, 0]) / dt
            d2 = (x[1, 1] - x[0, 1]) / dt
            d3 = (x[1, 2] - x[0, 2]) / dt
            w1 = 0.0
            w2 = 0.0
            w3 = 0.0
            g1max = 0.0
            g2max = 0.0
            g3max = 0.0
            for k in range(n_samples - 2):
                e1 = (x[k + 2, 0] - x[k + 1, 0]) / dt
                e2 = (x[k + 2, 1] - x[k + 1, 1]) / dt
                e3 = (x[k + 2, 2] - x[k + 1, 2]) / dt
                dd1 = (e1 - d1) / dt
                dd2 = (e2 - d2) / dt
                dd3 = (e3 - d3) / dt
                t2 = x[k, 1]
                t3 = x[k, 2]
                c2 = np.cos(t2)
                s2 = np.sin(t2)
                c3 = np.cos(t3)
                s3 = np.sin(t3)
                c23 = c2 * c3 - s2 * s3
                s23 = s2 * c3 + c2 * s3
                # A(theta) of eq. 2
                u = k1 * c23
                v = k2 * c3
                a22 = a22_0 + v
                a23 = a33 + 0.5 * v
                a13 = a23 + 0.5 * u
                a12 = a22 + k12 * c2 + 0.5 * u
                a11 = a12 + a11_1 + k12 * c2 + 0.5 * u
                # b(theta, thetadot) of eq. 3
                f2 = k12 * s2
                f23 = h1 * s23
                f3 = h2 * s3
                sum12 = 2.0 * d1 + d2
                j3 = f3 * d3 * (sum12 + d2 + d3)
                b1 = f2 * d2 * sum12 + f23 * (d2 + d3) * (sum12 + d3) + j3
                d1sq = d1 * d1
                b2 = j3 - (f2 + f23) * d1sq
                d12 = d1 + d2
                b3 = -(f23 * d1sq + f3 * d12 * d12)
                # Gamma = A qdd - b (eq. 4), power and peaks
                g1 = a11 * dd1 + a12 * dd2 + a13 * dd3 - b1
                g2 = a12 * dd1 + a22 * dd2 + a23 * dd3 - b2
                g3 = a13 * dd1 + a23 * dd2 + a33 * dd3 - b3
                w1 += abs(g1 * d1)
                w2 += abs(g2 * d2)
                w3 += abs(g3 * d3)
                # max that propagates NaN, like np.max
                ag = abs(g1)
                if ag > g1max or ag != ag:
                    g1max = ag
                ag = abs(g2)
                if ag > g2max or ag != ag:
                    g2max = ag
                ag = abs(g3)
                if ag > g3max or ag != ag:
                    g3max = ag
                d1 = e1
                d2 = e2
                d3 = e3
            work[p, 0] = w1 * dt
            work[p, 1] = w2 * dt
            work[p, 2] = w3 * dt
            peak[p, 0] = g1max
            peak[p, 1] = g2max
            peak[p, 2] = g3max
        return work, peak


def evaluate_fused(q: np.ndarray, dt: float, robot: Robot, threads: int | None = None
                   ) -> Evaluation:
    """Work and peak torques of a batch of trajectories, fused and parallel (numba).

    Same contract and results as :func:`search.dynamics.evaluate_numpy` (agreement to about
    1e-13 relative; the sample order of every sum is the same). Non-finite angles give NaN or
    inf objectives in their own rows only.

    Args:
        q: joint angles in rad, shape (P, N + 1, 3), N >= 2, uniform time step; a single
            (N + 1, 3) trajectory is treated as P = 1. Never written to; read-only arrays are
            fine.
        dt: time step in s.
        robot: a 3-link arm.
        threads: numba threads for this call (restored afterwards); None keeps numba's current
            setting (all cores unless NUMBA_NUM_THREADS or an earlier set_num_threads says
            otherwise).

    Returns:
        An :class:`Evaluation` with ``work`` (J) and ``peak_torque`` (Nm), each (P, 3).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes, a robot that is not 3-link, or a bad thread count.
    """
    if numba is None:
        raise ImportError("search.fused.evaluate_fused needs numba (pip install numba); "
                          "search.dynamics.evaluate_numpy computes the same without it")
    q = np.ascontiguousarray(q, dtype=np.float64)
    if q.ndim == 2:
        q = q[None]
    if q.ndim != 3 or q.shape[1] < 3:
        raise ValueError(f"q must have shape (P, N + 1, J) with N + 1 >= 3 samples, got {q.shape}")
    _check_closed_form(robot, q.shape[2])
    # One compiled signature for every caller: always hand the kernel a read-only view (a new
    # view object; the caller's array and its flags are untouched).
    view = q.view()
    view.flags.writeable = False
    coefficients = robot_coefficients(robot)
    if threads is None:
        work, peak = _evaluate_kernel(view, float(dt), coefficients)
    else:
        if not 1 <= int(threads) <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, "
                             f"got {threads}")
        previous = numba.get_num_threads()
        numba.set_num_threads(int(threads))
        try:
            work, peak = _evaluate_kernel(view, float(dt), coefficients)
        finally:
            numba.set_num_threads(previous)
    return Evaluation(work=work, peak_torque=peak)
