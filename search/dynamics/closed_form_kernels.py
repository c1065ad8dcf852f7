"""Fused, parallel evaluator: work and peak torques in one pass per trajectory (numba).

Computes what :func:`search.dynamics.inverse.evaluate_numpy` computes (the same forward
differences, bit for bit, the same closed-form A(theta) and b(theta, thetadot) of the paper's
eq. 2-4, the same sums in the same sample order), but walks each trajectory once, keeping only
running sums and maxima: no (P, N, 3) temporaries, so the kernel's memory is its (P, J) outputs.
Pairs of trajectories are spread over threads with ``numba.prange``; each trajectory is computed by
one thread in sample order, so the results do not depend on the thread count. One thread
(``threads=1``, or NUMBA_NUM_THREADS=1) runs a serial kernel that never starts numba's thread pool;
so does a process forked from one that started it, since numba's OpenMP layer does not survive fork
(see :func:`_parallel_allowed`).

How it is written, and why (``search bench`` measures it):

* trigonometry is most of a sample's cost: 4 values per sample (cos and sin of theta2 and
  theta3; cos/sin(theta2 + theta3) come by angle addition), as 2 sincos. :func:`_sincos` is
  inlined instead of calling libm: the FreeBSD msun (fdlibm) algorithm, within 1 ulp of libm on
  every argument tested, falling back to libm for |x| >= 4e5 rad and for non-finite x;
* one sample is a long chain of dependent operations, so two trajectories are walked in
  lockstep (:func:`_walk_pair`, :func:`_walk_knots_pair`): two independent chains the CPU
  overlaps. Per sample, both walkers compute the two trajectories' torques (:func:`_torques`),
  then add them to each one's sums through the same body, :func:`_accumulate` (work and peak
  by :func:`_work_peak`, which :mod:`search.dynamics.rne_kernels` shares). Torques first, then
  sums, keeps the two chains side by side: one body doing a trajectory's torques and sums
  together compiles to slightly slower code;
* the finite differences keep numpy's divisions by dt: multiplying by 1/dt would be faster,
  but the velocities and accelerations would then differ from the numpy path's in the last bit,
  amplified by 1/dt in the accelerations; as it is they are equal, whatever dt.

Generating the trajectories inside the kernel (:func:`evaluate_knots`): with the evaluation fused,
numpy's generation of the blended paths (:func:`search.trajectories.techniques.blended_path`) would
be most of ``Problem.evaluate``. :func:`evaluate_knots` takes the knots instead and generates each
sample's angles on the fly, by numpy's operations in numpy's order, so q, hence every objective, is
the same bits as ``evaluate_fused(blended_path(...))`` (required: the accelerations divide
last-bit differences of q by dt^2), with no (P, N + 1, 3) array. In the generator:

* segments the averaging window has not reached yet are skipped (their term, exactly
  0.0 * slope, is added); breaking out of the segment loop instead (knots are increasing) is
  slower (branchier), and so is a cheaper formula for the segments already passed;
* the divisions by 2 * half stay divisions: a multiplication by the reciprocal would change
  bits for little gain.

Exact states (:func:`evaluate_states_fused`): the analytic families give q, qd and qdd at their
quadrature nodes, with weights; the kernel takes them and returns the weighted work and the peaks,
by the same torques (:func:`_torques`), one trajectory per thread. The families' own kernels
(:mod:`search.trajectories.dense`, :mod:`search.trajectories.spline`) write each genome's states
to scratch rows (:data:`ROWS`) and hand them to :func:`_rows_work_peak`, which takes the sines
and cosines of all the nodes first, in a loop the compiler puts on the CPU's vector lanes
(:func:`_sincos_lanes`, branch-free: about 6 times the throughput of :func:`_sincos` there), then
the torques (:func:`_torques_of`) and the sums node by node.

The arm's constant coefficients are folded once, outside the kernel (:func:`robot_coefficients`).

numba is optional at import time: without it this module still imports, :func:`numba_available`
returns False and :func:`evaluate_fused` and :func:`evaluate_knots` raise an ImportError that says
so; the numpy path, :func:`search.dynamics.inverse.evaluate_numpy` (with numpy's generation), is
the fallback.
"""
from __future__ import annotations

import os

import numpy as np

from search.dynamics.evaluation import (Evaluation, check_closed_form as _check_closed_form,
                                        trajectory_batch)
from search.dynamics.arm import Arm

try:
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None


def numba_available() -> bool:
    """True when numba can be imported, i.e. when :func:`evaluate_fused` can run."""
    return numba is not None


def robot_coefficients(arm: Arm) -> np.ndarray:
    """The constant coefficients of A(theta) and b(theta, thetadot) used by the fused kernel.

    With c2 = cos theta2, c3 = cos theta3, c23 = cos(theta2 + theta3), s the sines:

    * A: a22 = a22_0 + k2 c3, a12 = a22 + k12 c2 + k1 c23 / 2,
      a11 = a12 + a11_1 + k12 c2 + k1 c23 / 2, a23 = a33 + k2 c3 / 2, a13 = a23 + k1 c23 / 2,
      where a33 = m3 l3^2 / 3, a22_0 = (m2/3 + m3) l2^2 + a33, a11_1 = (m1/3 + m2 + m3) l1^2,
      k12 = (m2/2 + m3) l1 l2, k1 = m3 l3 l1, k2 = m3 l3 l2;
    * b: k12 s2, h1 s23 and h2 s3 times velocity products, h1 = k1 / 2, h2 = k2 / 2.

    Args:
        arm: the paper's model: 3 homogeneous bars, no payload, no gravity (any other arm is
            refused: the closed form would silently be wrong for it; see
            search.dynamics.rne_kernels).

    Returns:
        float64 array (a11_1, a22_0, a33, k12, k1, k2, h1, h2), all in kg m^2.
    """
    _check_closed_form(arm, arm.n_joints)
    if not arm.is_paper_model:
        raise ValueError(f"the closed-form kernel is for 3 homogeneous bars in the horizontal "
                         f"plane without payload; {arm.name!r} is not one: use "
                         f"search.dynamics.rne_kernels (or search.dynamics.inverse.evaluate, "
                         f"which dispatches)")
    m1, m2, m3 = arm.masses
    l1, l2, l3 = arm.lengths
    a33 = m3 * l3**2 / 3
    a22_0 = (m2 / 3 + m3) * l2**2 + a33
    a11_1 = (m1 / 3 + m2 + m3) * l1**2
    k12 = (m2 / 2 + m3) * l1 * l2
    k1, k2 = m3 * l3 * l1, m3 * l3 * l2
    return np.array([a11_1, a22_0, a33, k12, k1, k2, 0.5 * k1, 0.5 * k2])


# sin/cos after FreeBSD msun (s_sin.c, k_sin.c, k_cos.c, e_rem_pio2.c "medium" case).
_INVPIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e+00   # first 33 bits of pi / 2
_PIO2_1T = 6.07710050650619224932e-11  # pi / 2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11   # second 33 bits of pi / 2
_PIO2_2T = 2.02226624879595063154e-21  # pi / 2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = 2.02226624871116645580e-21   # third 33 bits of pi / 2
_PIO2_3T = 8.47842766036889956997e-32  # pi / 2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)
_TO_INT = 6755399441055744.0           # 1.5 * 2**52: x + _TO_INT - _TO_INT rounds x to an integer
_PIO4 = 0.7853981633974483
_REDUCE_LIMIT = 4.0e5                  # below 2**19 pi / 2, where this reduction is exact
_LANES_LIMIT = 1.0e5                   # where _sincos_lanes's one reduction step is enough
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


if numba is not None:

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _reduced_sincos(y0, y1):  # pragma: no cover - compiled
        """(sin y, cos y) of a reduced argument y = y0 + y1, |y| <= pi / 4 (y1 the tail
        below y0's last bit): fdlibm's kernel polynomials (__kernel_sin, __kernel_cos)."""
        z = y0 * y0
        w = z * z
        v = z * y0
        rs = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
        s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _S1)
        rc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
        hz = 0.5 * z
        w = 1.0 - hz
        return s, w + (((1.0 - w) - hz) + (z * rc - y0 * y1))

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _sincos(x):  # pragma: no cover - compiled
        """(sin x, cos x) for x in rad, within 1 ulp of libm; libm's for |x| >= 4e5, inf, NaN."""
        ax = abs(x)
        if not ax < _REDUCE_LIMIT:
            return np.sin(x), np.cos(x)
        if ax <= _PIO4:
            n = 0
            y0 = x
            y1 = 0.0
        else:  # x = n pi/2 + y0 + y1, by Cody-Waite with 33-bit pieces of pi/2
            fn = (x * _INVPIO2 + _TO_INT) - _TO_INT
            n = int(fn)
            r = x - fn * _PIO2_1
            w = fn * _PIO2_1T
            y0 = r - w
            if abs(y0) < ax * 3.0517578125e-05:  # more than ~15 bits cancelled: refine
                t = r
                w = fn * _PIO2_2
                r = t - w
                w = fn * _PIO2_2T - ((t - r) - w)
                y0 = r - w
                if abs(y0) < ax * 3.552713678800501e-15:  # more than ~48 bits: refine again
                    t = r
                    w = fn * _PIO2_3
                    r = t - w
                    w = fn * _PIO2_3T - ((t - r) - w)
                    y0 = r - w
            y1 = (r - y0) - w
        s, c = _reduced_sincos(y0, y1)
        quadrant = n & 3
        if quadrant == 0:
            return s, c
        if quadrant == 1:
            return c, -s
        if quadrant == 2:
            return -s, -c
        return -c, s

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _sincos_lanes(x):  # pragma: no cover - compiled
        """(sin x, cos x) of |x| < ``_LANES_LIMIT`` rad without a branch, so that a loop of them
        runs on the CPU's vector lanes (:func:`_sincos_rows`): :func:`_sincos`'s polynomials
        after the first Cody-Waite step only (its error there, below |x| 1e-26 rad, is far
        under an ulp of any torque), the quadrant by selects. Within 1 ulp of libm, or of
        1e-26 |x| where the value is that small (near multiples of pi/2; the tests check both);
        garbage for larger, infinite or NaN x, which :func:`_sincos_rows` redoes."""
        fn = (x * _INVPIO2 + _TO_INT) - _TO_INT
        r = x - fn * _PIO2_1
        w = fn * _PIO2_1T
        y0 = r - w
        y1 = (r - y0) - w
        s, c = _reduced_sincos(y0, y1)
        quadrant = fn - 4.0 * np.floor(fn * 0.25)          # n mod 4, as a float
        odd = (quadrant == 1.0) | (quadrant == 3.0)
        sine = c if odd else s
        cosine = s if odd else c
        sine_sign = -1.0 if quadrant >= 2.0 else 1.0
        cosine_sign = -1.0 if (quadrant == 1.0) | (quadrant == 2.0) else 1.0
        return sine * sine_sign, cosine * cosine_sign

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _sincos_rows(x, sines, cosines, m):  # pragma: no cover - compiled
        """sines[:m], cosines[:m] = sin, cos of the 1-d x[:m] (rad): :func:`_sincos_lanes` on
        vector lanes, then libm's for any |x| >= ``_LANES_LIMIT``, inf or NaN."""
        outside = False
        for i in range(m):
            sines[i], cosines[i] = _sincos_lanes(x[i])
            outside |= not abs(x[i]) < _LANES_LIMIT
        if outside:
            for i in range(m):
                if not abs(x[i]) < _LANES_LIMIT:
                    sines[i] = np.sin(x[i])
                    cosines[i] = np.cos(x[i])

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _torques(t2, t3, d1, d2, d3, dd1, dd2, dd3, c):  # pragma: no cover - compiled
        """Gamma (Nm) from theta2, theta3 (rad), velocities (rad/s), accelerations (rad/s^2).

        c: :func:`robot_coefficients` as a tuple (see :func:`_coefficient_tuple`).
        """
        s2, c2 = _sincos(t2)
        s3, c3 = _sincos(t3)
        return _torques_of(s2, c2, s3, c3, d1, d2, d3, dd1, dd2, dd3, c)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _torques_of(s2, c2, s3, c3, d1, d2, d3, dd1, dd2, dd3, c):  # pragma: no cover
        """:func:`_torques` given the sines and cosines of theta2 and theta3."""
        a11_1, a22_0, a33, k12, k1, k2, h1, h2 = c
        c23 = c2 * c3 - s2 * s3
        s23 = s2 * c3 + c2 * s3
        # A(theta), eq. 2
        u = k1 * c23
        v = k2 * c3
        a22 = a22_0 + v
        a23 = a33 + 0.5 * v
        a13 = a23 + 0.5 * u
        a12 = a22 + k12 * c2 + 0.5 * u
        a11 = a12 + a11_1 + k12 * c2 + 0.5 * u
        # b(theta, thetadot), eq. 3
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
        # Gamma = A qdd - b, eq. 4
        g1 = a11 * dd1 + a12 * dd2 + a13 * dd3 - b1
        g2 = a12 * dd1 + a22 * dd2 + a23 * dd3 - b2
        g3 = a13 * dd1 + a23 * dd2 + a33 * dd3 - b3
        return g1, g2, g3

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _peak(current, g):  # pragma: no cover - compiled
        """max(current, |g|), NaN as soon as one |g| is NaN (as np.max)."""
        a = abs(g)
        if a > current or a != a:
            return a
        return current

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _work_peak(work, peak, g, d):  # pragma: no cover - compiled
        """One joint's running sum of |power| and peak after a sample of torque g (Nm), speed d.

        Returns (work + |g d|, max(peak, |g|)); the sum is in W, times dt at the end gives J.
        """
        return work + abs(g * d), _peak(peak, g)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _coefficient_tuple(coefficients):  # pragma: no cover - compiled
        """The 8 floats of :func:`robot_coefficients` as a tuple: scalars in the loops."""
        return (coefficients[0], coefficients[1], coefficients[2], coefficients[3],
                coefficients[4], coefficients[5], coefficients[6], coefficients[7])

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _accumulate(sums, g1, g2, g3, d1, d2, d3):  # pragma: no cover - compiled
        """One trajectory's running sums after its sample k: the body every walker shares.

        Args: sums, (w1, w2, w3, m1, m2, m3), the joints' sums of |power| (W) and peak |Gamma|
        (Nm) over the samples before k; g, the torques at k (Nm); d, qd_k (rad/s).

        Returns: the sums including sample k.
        """
        w1, w2, w3, m1, m2, m3 = sums
        w1, m1 = _work_peak(w1, m1, g1, d1)
        w2, m2 = _work_peak(w2, m2, g2, d2)
        w3, m3 = _work_peak(w3, m3, g3, d3)
        return w1, w2, w3, m1, m2, m3

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _store(sums, dt, p, out_work, out_peak):  # pragma: no cover - compiled
        """Row p of the outputs from a trajectory's final sums: work = sum * dt (J), peaks."""
        w1, w2, w3, m1, m2, m3 = sums
        out_work[p, 0] = w1 * dt
        out_work[p, 1] = w2 * dt
        out_work[p, 2] = w3 * dt
        out_peak[p, 0] = m1
        out_peak[p, 1] = m2
        out_peak[p, 2] = m3

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _walk_pair(q, p, r, dt, coefficients, out_work, out_peak):  # pragma: no cover
        """Work and peaks of trajectories p and r of q into rows p and r of the outputs.

        The two are walked together: two independent dependency chains the CPU overlaps.
        """
        x = q[p]
        y = q[r]
        c = _coefficient_tuple(coefficients)
        d1 = (x[1, 0] - x[0, 0]) / dt
        d2 = (x[1, 1] - x[0, 1]) / dt
        d3 = (x[1, 2] - x[0, 2]) / dt
        f1 = (y[1, 0] - y[0, 0]) / dt
        f2 = (y[1, 1] - y[0, 1]) / dt
        f3 = (y[1, 2] - y[0, 2]) / dt
        sums_x = sums_y = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for k in range(x.shape[0] - 2):
            # qd at k + 1 and qdd at k, exactly as numpy's diff / dt
            e1 = (x[k + 2, 0] - x[k + 1, 0]) / dt
            e2 = (x[k + 2, 1] - x[k + 1, 1]) / dt
            e3 = (x[k + 2, 2] - x[k + 1, 2]) / dt
            E1 = (y[k + 2, 0] - y[k + 1, 0]) / dt
            E2 = (y[k + 2, 1] - y[k + 1, 1]) / dt
            E3 = (y[k + 2, 2] - y[k + 1, 2]) / dt
            g1, g2, g3 = _torques(x[k, 1], x[k, 2], d1, d2, d3,
                                  (e1 - d1) / dt, (e2 - d2) / dt, (e3 - d3) / dt, c)
            G1, G2, G3 = _torques(y[k, 1], y[k, 2], f1, f2, f3,
                                  (E1 - f1) / dt, (E2 - f2) / dt, (E3 - f3) / dt, c)
            sums_x = _accumulate(sums_x, g1, g2, g3, d1, d2, d3)
            sums_y = _accumulate(sums_y, G1, G2, G3, f1, f2, f3)
            d1, d2, d3 = e1, e2, e3
            f1, f2, f3 = E1, E2, E3
        _store(sums_x, dt, p, out_work, out_peak)
        _store(sums_y, dt, r, out_work, out_peak)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _evaluate_parallel(q, dt, coefficients):  # pragma: no cover - compiled
        """Work (J) and peak |Gamma| (Nm), each (P, 3), of q (P, N + 1, 3) in rad, step dt in s.

        Trajectories go by pairs (p, p + 1), one pair per parallel task; an odd last trajectory
        is paired with itself.
        """
        n_traj = q.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for pair in prange((n_traj + 1) // 2):
            p = 2 * pair
            _walk_pair(q, p, min(p + 1, n_traj - 1), dt, coefficients, work, peak)
        return work, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _evaluate_serial(q, dt, coefficients):  # pragma: no cover - compiled
        """:func:`_evaluate_parallel` on the calling thread only: no thread pool, fork safe."""
        n_traj = q.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for p in range(0, n_traj, 2):
            _walk_pair(q, p, min(p + 1, n_traj - 1), dt, coefficients, work, peak)
        return work, peak

    @njit(cache=True)
    def _sincos_array(x):  # pragma: no cover - compiled
        """(sin, cos) of a 1-d float64 array through :func:`_sincos`: the tests' way to check
        the inlined routine against libm."""
        s = np.empty_like(x)
        c = np.empty_like(x)
        for i in range(x.size):
            s[i], c[i] = _sincos(x[i])
        return s, c

    # -- exact states at quadrature nodes (see evaluate_states_fused)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _weighted_work_peak(work, peak, g, d, weight):  # pragma: no cover - compiled
        """One joint's work (J) and peak (Nm) after a node of torque g (Nm), speed d (rad/s) and
        quadrature weight ``weight`` (s): (work + |g d| weight, max(peak, |g|)), as numpy's
        ``np.abs(torque * qd) * w`` summed and ``np.abs(torque).max()``."""
        return work + abs(g * d) * weight, _peak(peak, g)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _accumulate_node(sums, weight, g1, g2, g3, d1, d2, d3):  # pragma: no cover - compiled
        """:func:`_accumulate` with a quadrature weight: the sums (w1, w2, w3, m1, m2, m3) in J
        and Nm after one node."""
        w1, w2, w3, m1, m2, m3 = sums
        w1, m1 = _weighted_work_peak(w1, m1, g1, d1, weight)
        w2, m2 = _weighted_work_peak(w2, m2, g2, d2, weight)
        w3, m3 = _weighted_work_peak(w3, m3, g3, d3, weight)
        return w1, w2, w3, m1, m2, m3

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _walk_states(q, qd, qdd, weights, p, coefficients, out_work,
                     out_peak):  # pragma: no cover - compiled
        """Work and peaks of trajectory p, given its states (P, S, 3) at S nodes of weights
        (1, S) (shared) or (P, S), into row p of the outputs. Nodes are independent, so one
        trajectory alone keeps the CPU busy (no pairs needed, unlike :func:`_walk_pair`)."""
        c = _coefficient_tuple(coefficients)
        w = weights[0] if weights.shape[0] == 1 else weights[p]
        x, v, a = q[p], qd[p], qdd[p]
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s in range(x.shape[0]):
            g1, g2, g3 = _torques(x[s, 1], x[s, 2], v[s, 0], v[s, 1], v[s, 2],
                                  a[s, 0], a[s, 1], a[s, 2], c)
            sums = _accumulate_node(sums, w[s], g1, g2, g3, v[s, 0], v[s, 1], v[s, 2])
        _store(sums, 1.0, p, out_work, out_peak)

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _rows_work_peak(rows, weights, m, coefficients):  # pragma: no cover - compiled
        """One trajectory's work (J) and peaks (Nm) from its states at m nodes, in the rows of
        a scratch array (see :data:`ROWS`; (ROWS, 3, S) with S >= m): the sines and cosines of
        theta2 and theta3 on vector lanes first (:func:`_sincos_rows`, into rows 3 and 4), then
        node by node the closed-form torques (into row 5) and the sums with the weights (m,).

        Returns:
            (w1, w2, w3, m1, m2, m3): the joints' work and peaks.
        """
        for j in range(1, 3):
            _sincos_rows(rows[0, j], rows[3, j], rows[4, j], m)
        c = _coefficient_tuple(coefficients)
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s in range(m):
            d1 = rows[1, 0, s]
            d2 = rows[1, 1, s]
            d3 = rows[1, 2, s]
            g1, g2, g3 = _torques_of(rows[3, 1, s], rows[4, 1, s], rows[3, 2, s], rows[4, 2, s],
                                     d1, d2, d3, rows[2, 0, s], rows[2, 1, s], rows[2, 2, s], c)
            rows[5, 0, s] = g1
            rows[5, 1, s] = g2
            rows[5, 2, s] = g3
            sums = _accumulate_node(sums, weights[s], g1, g2, g3, d1, d2, d3)
        return sums

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _outputs(n_traj, n, m, keep):  # pragma: no cover - compiled
        """Empty (work, peak), each (P, J), and (angle, speed, torque), each (P, S, J) with
        ``keep`` (else (0, S, J)): the exact-state walkers' outputs."""
        kept = n_traj if keep else 0
        return (np.empty((n_traj, n)), np.empty((n_traj, n)), np.empty((kept, m, n)),
                np.empty((kept, m, n)), np.empty((kept, m, n)))

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _keep_nodes(rows, m, p, angle, speed, torque):  # pragma: no cover - compiled
        """Row p of angle, speed, torque (P, S, J) from the scratch rows 0, 1, 5 (J, S)."""
        for s in range(m):
            for j in range(rows.shape[1]):
                angle[p, s, j] = rows[0, j, s]
                speed[p, s, j] = rows[1, j, s]
                torque[p, s, j] = rows[5, j, s]

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _states_parallel(q, qd, qdd, weights, coefficients):  # pragma: no cover - compiled
        """Work (J) and peaks (Nm), each (P, 3), from exact states: one trajectory a task."""
        n_traj = q.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for row in prange(n_traj):
            p = np.int64(row)  # prange's index is unsigned: one walker signature
            _walk_states(q, qd, qdd, weights, p, coefficients, work, peak)
        return work, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _states_serial(q, qd, qdd, weights, coefficients):  # pragma: no cover - compiled
        """:func:`_states_parallel` on the calling thread only: no thread pool, fork safe."""
        n_traj = q.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for p in range(n_traj):
            _walk_states(q, qd, qdd, weights, p, coefficients, work, peak)
        return work, peak

    # -- blended via-point paths generated inside the kernel (see evaluate_knots)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _np_max(x, y):  # pragma: no cover - compiled
        """np.maximum of two floats: NaN if either is NaN, else the larger (y on ties)."""
        if x != x:
            return x
        return x if x > y else y

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _np_min(x, y):  # pragma: no cover - compiled
        """np.minimum of two floats: NaN if either is NaN, else the smaller (y on ties)."""
        if x != x:
            return x
        return x if x < y else y

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _ramp_exact(x, a, b):  # pragma: no cover - compiled
        """families._ramp_integral(x, a, b) for one float, with numpy's NaN semantics."""
        w = _np_min(_np_max(x, a), b) - a
        return 0.5 * (w * w) + (b - a) * _np_max(x - b, 0.0)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _ramp_fast(x, a, b, d):  # pragma: no cover - compiled
        """:func:`_ramp_exact` for finite x, a < b finite, d = b - a: the same operations."""
        u = x if x > a else a
        u = u if u < b else b
        w = u - a
        m = x - b
        m = m if m > 0.0 else 0.0
        return 0.5 * (w * w) + d * m

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _segments(knot_times, knot_values, blend, p, seg):  # pragma: no cover - compiled
        """Fill seg (M, 9) with trajectory p's segments; return (half, 2 half, fast).

        ``fast`` says the skip of segments the window has not reached (later <= a) is exact:
        0 < half < inf and every segment has finite a < b, so that both ramp integrals are
        exactly 0, the fraction exactly +0.0 and its term exactly 0.0 * slope (kept in seg).
        """
        half = 0.5 * blend[p]
        fast = 0.0 < half < np.inf
        for j in range(seg.shape[0]):
            a = knot_times[p, j]
            b = knot_times[p, j + 1]
            d = b - a
            seg[j, 0] = a
            seg[j, 1] = b
            seg[j, 2] = d
            for i in range(3):
                s = (knot_values[p, j + 1, i] - knot_values[p, j, i]) / d
                seg[j, 3 + i] = s
                seg[j, 6 + i] = 0.0 * s
            if not (a < b and d < np.inf):
                fast = False
        return half, 2.0 * half, fast

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _sample(knot_values, p, seg, tk, half, two_half, fast):  # pragma: no cover - compiled
        """q(tk) of trajectory p, with numpy blended_path's operations in its order."""
        later = tk + half
        earlier = tk - half
        q1 = knot_values[p, 0, 0]
        q2 = knot_values[p, 0, 1]
        q3 = knot_values[p, 0, 2]
        for j in range(seg.shape[0]):
            a = seg[j, 0]
            if fast:
                if later <= a:  # fraction exactly +0.0: add its exact term, 0.0 * slope
                    q1 += seg[j, 6]
                    q2 += seg[j, 7]
                    q3 += seg[j, 8]
                    continue
                b = seg[j, 1]
                d = seg[j, 2]
                f = (_ramp_fast(later, a, b, d) - _ramp_fast(earlier, a, b, d)) / two_half
            else:
                b = seg[j, 1]
                f = (_ramp_exact(later, a, b) - _ramp_exact(earlier, a, b)) / two_half
            q1 += f * seg[j, 3]
            q2 += f * seg[j, 4]
            q3 += f * seg[j, 5]
        return q1, q2, q3

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _walk_knots_pair(knot_times, knot_values, blend, t, dt, coefficients, p, r,
                         out_work, out_peak):  # pragma: no cover - compiled
        """:func:`_walk_pair` on the blended paths p and r, generated sample by sample.

        Only q at k, k + 1, k + 2 is kept (a rolling window), as scalars.
        """
        n_seg = knot_times.shape[1] - 1
        seg_x = np.empty((n_seg, 9))
        seg_y = np.empty((n_seg, 9))
        hx, tx, fx = _segments(knot_times, knot_values, blend, p, seg_x)
        hy, ty, fy = _segments(knot_times, knot_values, blend, r, seg_y)
        c = _coefficient_tuple(coefficients)
        x1, x2, x3 = _sample(knot_values, p, seg_x, t[0], hx, tx, fx)   # q_k
        y1, y2, y3 = _sample(knot_values, r, seg_y, t[0], hy, ty, fy)
        u1, u2, u3 = _sample(knot_values, p, seg_x, t[1], hx, tx, fx)   # q_{k+1}
        z1, z2, z3 = _sample(knot_values, r, seg_y, t[1], hy, ty, fy)
        d1 = (u1 - x1) / dt
        d2 = (u2 - x2) / dt
        d3 = (u3 - x3) / dt
        f1 = (z1 - y1) / dt
        f2 = (z2 - y2) / dt
        f3 = (z3 - y3) / dt
        sums_x = sums_y = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for k in range(t.shape[0] - 2):
            s1, s2, s3 = _sample(knot_values, p, seg_x, t[k + 2], hx, tx, fx)  # q_{k+2}
            S1, S2, S3 = _sample(knot_values, r, seg_y, t[k + 2], hy, ty, fy)
            e1 = (s1 - u1) / dt
            e2 = (s2 - u2) / dt
            e3 = (s3 - u3) / dt
            E1 = (S1 - z1) / dt
            E2 = (S2 - z2) / dt
            E3 = (S3 - z3) / dt
            g1, g2, g3 = _torques(x2, x3, d1, d2, d3,
                                  (e1 - d1) / dt, (e2 - d2) / dt, (e3 - d3) / dt, c)
            G1, G2, G3 = _torques(y2, y3, f1, f2, f3,
                                  (E1 - f1) / dt, (E2 - f2) / dt, (E3 - f3) / dt, c)
            sums_x = _accumulate(sums_x, g1, g2, g3, d1, d2, d3)
            sums_y = _accumulate(sums_y, G1, G2, G3, f1, f2, f3)
            x2, x3 = u2, u3
            y2, y3 = z2, z3
            u1, u2, u3 = s1, s2, s3
            z1, z2, z3 = S1, S2, S3
            d1, d2, d3 = e1, e2, e3
            f1, f2, f3 = E1, E2, E3
        _store(sums_x, dt, p, out_work, out_peak)
        _store(sums_y, dt, r, out_work, out_peak)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _evaluate_knots_parallel(knot_times, knot_values, blend, t, dt,
                                 coefficients):  # pragma: no cover - compiled
        """Work and peaks (P, 3) of the blended paths of the knots, pairs spread by prange."""
        n_traj = knot_times.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for pair in prange((n_traj + 1) // 2):
            p = 2 * pair
            _walk_knots_pair(knot_times, knot_values, blend, t, dt, coefficients,
                             p, min(p + 1, n_traj - 1), work, peak)
        return work, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _evaluate_knots_serial(knot_times, knot_values, blend, t, dt,
                               coefficients):  # pragma: no cover - compiled
        """:func:`_evaluate_knots_parallel` on the calling thread only: fork safe."""
        n_traj = knot_times.shape[0]
        work = np.empty((n_traj, 3))
        peak = np.empty((n_traj, 3))
        for p in range(0, n_traj, 2):
            _walk_knots_pair(knot_times, knot_values, blend, t, dt, coefficients,
                             p, min(p + 1, n_traj - 1), work, peak)
        return work, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _blended_path_array(knot_times, knot_values, blend, t):  # pragma: no cover - for tests
        """q (P, N + 1, 3) by the kernel's own sample generator (:func:`_sample`)."""
        n_traj = knot_times.shape[0]
        q = np.empty((n_traj, t.shape[0], 3))
        seg = np.empty((knot_times.shape[1] - 1, 9))
        for p in range(n_traj):
            half, two_half, fast = _segments(knot_times, knot_values, blend, p, seg)
            for k in range(t.shape[0]):
                q[p, k, 0], q[p, k, 1], q[p, k, 2] = _sample(knot_values, p, seg, t[k], half,
                                                             two_half, fast)
        return q


def _require_numba() -> None:
    if numba is None:
        raise ImportError("search.dynamics.closed_form_kernels needs numba (pip install numba); "
                          "search.dynamics.inverse.evaluate_numpy computes the same without it")


def evaluate_fused(q: np.ndarray, dt: float, arm: Arm, threads: int | None = None
                   ) -> Evaluation:
    """Work and peak torques of a batch of trajectories, fused and parallel (numba).

    Same contract and results as :func:`search.dynamics.inverse.evaluate_numpy`, to below 1e-15
    relative on realistic trajectories (same finite differences and summation order; A, b and
    sin/cos rounded differently; the tests hold it to 1e-12). Non-finite angles give NaN or inf
    objectives in their own rows only. The results do not depend on ``threads``.

    Args:
        q: joint angles in rad, shape (P, N + 1, 3), N >= 2, uniform time step; a single
            (N + 1, 3) trajectory is treated as P = 1. Never written to; read-only arrays are
            fine.
        dt: time step in s.
        arm: a 3-link arm.
        threads: numba threads for this call, restored afterwards; None keeps numba's current
            setting (all cores unless NUMBA_NUM_THREADS or numba.set_num_threads say otherwise).
            1 runs on the calling thread without numba's thread pool: use it inside worker
            processes that already run in parallel. A process forked from one that used the
            pool always runs this way (numba's OpenMP pool does not survive fork).

    Returns:
        An :class:`Evaluation` with ``work`` (J) and ``peak_torque`` (Nm), each (P, 3).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes, an arm that is not 3-link, or threads out of range.
    """
    _require_numba()
    q = np.ascontiguousarray(trajectory_batch(q))
    _check_closed_form(arm, q.shape[2])
    # One compiled signature for every caller: hand the kernel a read-only view (a new view
    # object; the caller's array and its flags are untouched).
    view = q.view()
    view.flags.writeable = False
    coefficients = robot_coefficients(arm)
    work, peak = run_kernel(_evaluate_parallel, _evaluate_serial,
                            (view, float(dt), coefficients), threads)
    return Evaluation(work=work, peak_torque=peak)


def run_kernel(parallel, serial, arguments: tuple, threads: int | None):
    """``parallel(*arguments)`` on ``threads`` numba threads (restored afterwards; None keeps
    numba's setting), or ``serial(*arguments)`` where :func:`_parallel_allowed` says no.

    Raises:
        ValueError: threads out of range.
    """
    if threads is not None and not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
    if not _parallel_allowed(threads):
        return serial(*arguments)
    if threads is None:
        return parallel(*arguments)
    previous = numba.get_num_threads()
    numba.set_num_threads(int(threads))
    try:
        return parallel(*arguments)
    finally:
        numba.set_num_threads(previous)


def read_only(array: np.ndarray, dtype=np.float64) -> np.ndarray:
    """A C-contiguous read-only view of ``array`` as ``dtype``: one compiled signature for
    every caller (the caller's array and its flags are untouched)."""
    view = np.ascontiguousarray(array, dtype=dtype).view()
    view.flags.writeable = False
    return view


def node_weights(dt_or_weights: float | np.ndarray, n_traj: int, n_nodes: int) -> np.ndarray:
    """Quadrature weights in s as (1, S) (shared) or (P, S), from weights (S,) or (P, S) or a
    time step dt (the trapezoid rule on S uniform samples: dt, and dt / 2 at both ends).

    Raises:
        ValueError: weights that do not fit P trajectories of S nodes.
    """
    if np.ndim(dt_or_weights) == 0:
        weights = np.full((1, n_nodes), float(dt_or_weights))
        weights[0, [0, -1]] = 0.5 * float(dt_or_weights)
        return weights
    weights = np.asarray(dt_or_weights, dtype=float)
    weights = weights[None] if weights.ndim == 1 else weights
    if weights.ndim != 2 or weights.shape[-1] != n_nodes or weights.shape[0] not in (1, n_traj):
        raise ValueError(f"weights of shape {weights.shape} do not fit {n_traj} trajectories of "
                         f"{n_nodes} nodes")
    return weights


def check_states(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, n_joints: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd as float64 arrays of one shape (P, S, J) with J = ``n_joints``, or a
    ValueError that says what is wrong."""
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    if q.ndim != 3 or qd.shape != q.shape or qdd.shape != q.shape:
        raise ValueError(f"q, qd, qdd must share a shape (P, S, J); got {q.shape}, {qd.shape}, "
                         f"{qdd.shape}")
    if q.shape[2] != n_joints:
        raise ValueError(f"states of {q.shape[2]} joints for a {n_joints}-link arm")
    return q, qd, qdd


def evaluate_states_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                          dt_or_weights: float | np.ndarray, arm: Arm,
                          threads: int | None = None) -> Evaluation:
    """Work and peak torques of the paper's arm from exact states at quadrature nodes (numba).

    What :func:`search.dynamics.quadrature.evaluate_states_numpy` computes, in one pass per
    trajectory without (P, S, 3) temporaries: Gamma by the closed form (:func:`_torques`) at every
    node, W_i = sum_s w_s |Gamma_i qd_i| (summed in node order) and peak_i = max_s |Gamma_i| over
    all nodes, zero-weight ones included. Agreement with numpy to ~1e-15 relative (sin/cos and A,
    b rounded differently). Trajectories are spread over threads, each computed by one thread in
    node order: the results do not depend on ``threads``.

    Args:
        q, qd, qdd: angles (rad), velocities (rad/s), accelerations (rad/s^2) at S nodes, each
            (P, S, 3). Never written to.
        dt_or_weights: quadrature weights in s, (S,) shared or (P, S); or a time step dt in s for
            S uniform samples (the trapezoid rule).
        arm: the paper's model (see :func:`robot_coefficients`).
        threads: as for :func:`evaluate_fused`.

    Returns:
        An :class:`Evaluation`: work (P, 3) in J and peak_torque (P, 3) in Nm.

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes, another arm, or threads out of range.
    """
    _require_numba()
    q, qd, qdd = check_states(q, qd, qdd, 3)
    coefficients = robot_coefficients(arm)
    weights = node_weights(dt_or_weights, q.shape[0], q.shape[1])
    arguments = (read_only(q), read_only(qd), read_only(qdd), read_only(weights), coefficients)
    work, peak = run_kernel(_states_parallel, _states_serial, arguments, threads)
    return Evaluation(work=work, peak_torque=peak)


#: Rows of the scratch array (ROWS, J, S) of one trajectory's states at its S nodes, which
#: the exact-state walkers fill and :func:`_rows_work_peak` (and
#: ``search.dynamics.rne_kernels._rows_work_peak``) read: 0 q (rad), 1 qd (rad/s), 2 qdd
#: (rad/s^2), 3 and 4 the sines and cosines of q, 5 the torques (Nm), written there.
ROWS = 6

#: Genomes a parallel task of the exact-state walkers takes (each with its scratch rows).
BLOCK = 4

#: The process that first started numba's thread pool here; see :func:`_parallel_allowed`.
_POOL_PID: int | None = None


def _parallel_allowed(threads: int | None) -> bool:
    """Whether to run the parallel kernel: not for one thread, and not in a forked child.

    numba's OpenMP thread pool (its default threading layer on Linux without TBB) does not
    survive fork(): a child of a process that used it is killed when it starts it again, and a
    fork-based multiprocessing pool then hangs. A forked child (a different pid than the one that
    started the pool) therefore takes the serial kernel, whose results are the same bits.
    """
    global _POOL_PID
    if (threads is None and numba.get_num_threads() == 1) or threads == 1:
        return False
    if _POOL_PID is None:
        _POOL_PID = os.getpid()
    return _POOL_PID == os.getpid()


def _knot_arrays(knot_times: np.ndarray, knot_values: np.ndarray, blend: np.ndarray,
                 times: np.ndarray) -> tuple[np.ndarray, ...]:
    """Contiguous float64 read-only views of the knot arrays (one compiled signature), checked."""
    arrays = []
    for array in (knot_times, knot_values, blend, times):
        array = np.ascontiguousarray(array, dtype=np.float64)
        view = array.view()
        view.flags.writeable = False
        arrays.append(view)
    knot_times, knot_values, blend, times = arrays
    n_traj = knot_times.shape[0] if knot_times.ndim == 2 else -1
    if (knot_times.ndim != 2 or knot_times.shape[1] < 1 or knot_values.ndim != 3
            or knot_values.shape[:2] != knot_times.shape or blend.shape != (n_traj,)):
        raise ValueError(
            f"need knot_times (P, M + 1), knot_values (P, M + 1, J) and blend (P,); got "
            f"{knot_times.shape}, {knot_values.shape} and {blend.shape}")
    if times.ndim != 1 or times.shape[0] < 3:
        raise ValueError(f"times must have shape (N + 1,) with N + 1 >= 3, got {times.shape}")
    if not np.isfinite(times).all():
        raise ValueError("times must be finite")
    return knot_times, knot_values, blend, times


def blended_path(t: np.ndarray, knot_times: np.ndarray, knot_values: np.ndarray,
                 blend: np.ndarray) -> np.ndarray:
    """:func:`search.trajectories.techniques.blended_path` by the kernel's sample generator (for
    tests).

    The same arguments and, bit for bit, the same q (J = 3 only): what :func:`evaluate_knots`
    differentiates without storing it.
    """
    _require_numba()
    knot_times, knot_values, blend, t = _knot_arrays(knot_times, knot_values, blend, t)
    if knot_values.shape[2] != 3:
        raise ValueError(f"the kernel generates 3 joints, got {knot_values.shape[2]}")
    return _blended_path_array(knot_times, knot_values, blend, t)


def evaluate_knots(knot_times: np.ndarray, knot_values: np.ndarray, blend: np.ndarray,
                   times: np.ndarray, dt: float, arm: Arm, threads: int | None = None
                   ) -> Evaluation:
    """Work and peak torques of blended via-point paths given by their knots, fused (numba).

    The same objectives as ``evaluate_fused(techniques.blended_path(times, knot_times, knot_values,
    blend), dt, arm)``, bit for bit, without the (P, N + 1, 3) angles: each trajectory's angles are
    generated sample by sample inside the kernel, by the operations of
    :func:`search.trajectories.techniques.blended_path` and ``_ramp_integral`` in their order (so q
    is the same bits, which matters: the accelerations divide differences of q by dt^2), and only
    the angles at k, k + 1, k + 2 are kept. Memory: the (P, 3) outputs and the inputs.

    Per sample, a segment the averaging window has not reached yet (t + b/2 <= its start) has a
    fraction of exactly +0.0; its term, exactly 0.0 * slope, is added without computing the two
    ramp integrals and the division. This shortcut is taken only where it is exact (finite
    0 < b/2 and finite a < b for every segment); other rows (NaN, inf, degenerate knots) take
    numpy's operations throughout, NaN semantics included, and give non-finite objectives in
    their own rows only, as the numpy path.

    Args:
        knot_times: knot times in s, shape (P, M + 1) (see
            :func:`search.trajectories.techniques.blended_path`).
        knot_values: joint angles at the knots in rad, shape (P, M + 1, 3).
        blend: blend durations in s, shape (P,).
        times: the sample times in s, shape (N + 1,), N >= 2; pass ``task.times`` (the exact
            grid the numpy path uses). The grid must be uniform with step ``dt``.
        dt: time step in s.
        arm: a 3-link arm.
        threads: as for :func:`evaluate_fused`.

    Returns:
        An :class:`Evaluation` with ``work`` (J) and ``peak_torque`` (Nm), each (P, 3).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes, an arm that is not 3-link, or threads out of range.
    """
    _require_numba()
    knot_times, knot_values, blend, times = _knot_arrays(knot_times, knot_values, blend, times)
    _check_closed_form(arm, knot_values.shape[2])
    coefficients = robot_coefficients(arm)
    if threads is not None and not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
    arguments = (knot_times, knot_values, blend, times, float(dt), coefficients)
    if knot_times.shape[0] == 0:
        return Evaluation(work=np.empty((0, 3)), peak_torque=np.empty((0, 3)))
    work, peak = run_kernel(_evaluate_knots_parallel, _evaluate_knots_serial, arguments, threads)
    return Evaluation(work=work, peak_torque=peak)
