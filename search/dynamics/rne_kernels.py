"""Recursive Newton-Euler evaluation of any planar arm, one compiled pass per trajectory (numba).

Computes what :func:`search.dynamics.rne.measures_rne` computes, for any
:class:`search.dynamics.arm.Arm` of J <= 6 links: the paper's forward differences (numpy's
operations, so the same bits), the RNE recursion of :mod:`search.dynamics.rne` sample by sample,
and every measure of :mod:`search.dynamics.measures` (absolute work, positive work, squared torque
integral, peak torque) as running sums and maxima. No (P, N, J) temporaries: the kernel's memory is
its four (P, J) outputs. Trajectories are spread over threads with ``numba.prange``, each computed
by one thread in sample order, so the results do not depend on the thread count; ``threads=1`` (or
a process forked from one that started numba's pool) runs a serial kernel, as
:func:`search.dynamics.closed_form_kernels.evaluate_fused` does.

Per sample and link: one sincos of the relative angle (from link 2 on; link 1's only with gravity,
which enters as an upward acceleration of the base), a 2-D rotation forward and one backward, a
dozen multiply-adds; the sincos is :func:`search.dynamics.closed_form_kernels._sincos` (fdlibm's,
inlined). On the paper's arm that is as many sincos as the closed-form kernel (2 per sample) and
somewhat more arithmetic (:func:`search.runs.bench_rne.benchmark_rne` compares the two).

How it is written, and why:

* not a loop over the links with per-link scratch arrays handed to a helper: numba
  reference-counts arrays passed to a helper, atomic operations on every call, so per sample;
* nor that loop written out inside the walker: the loads and stores of the scratch arrays sit
  in the dependency chains of the recursion;
* but the recursion unrolled for 6 links, each step guarded by the number of links n (branches
  taken the same way at every sample) and every per-link quantity a scalar. This is
  :func:`_torques`, inlined into the walkers, with the arm as a tuple of scalars
  (:func:`_arm_tuple`); the guarded steps are small scalar helpers (:func:`_outward`,
  :func:`_inward`, :func:`_rotate`, :func:`_accumulate`), and the work and peak sums are the
  closed-form kernel's own (:func:`search.dynamics.closed_form_kernels._work_peak`). With the
  five link arrays handed to :func:`_torques` instead of the tuple, the walker ran 2-4 times
  slower (measured; the arrays' reference counting at every sample, presumably).

The recursion of one sample is :func:`_torques` (the sines and cosines, then
:func:`_torques_of`), shared by the walker on sampled angles (:func:`_walk`) and the one on exact
states at quadrature nodes (:func:`evaluate_states_rne_fused`); the analytic families' kernels
(:mod:`search.trajectories.dense`, :mod:`search.trajectories.spline`) call
:func:`_rows_work_peak`, which takes the sines and cosines of all of a genome's nodes on vector
lanes first (``closed_form_kernels._sincos_rows``), then :func:`_torques_of` node by node.

A :class:`search.dynamics.spatial.SpatialArm` handed to :func:`measures_fused`,
:func:`evaluate_rne_fused` or :func:`evaluate_states_rne_fused` goes to
:mod:`search.dynamics.spatial_kernels` (the same contracts), so every caller of these (the
evaluators of :mod:`search.dynamics.inverse` and :mod:`search.dynamics.quadrature`, the dense
family) takes a spatial arm too.

The arm's parameters are handed over as one (5, J) array (lengths, masses, centre-of-mass
offsets, inertias, offsets times masses) and three floats (payload mass, payload inertia,
gravity), so one compiled kernel serves every arm. The first call compiles it (about 10-20 s
on 2 cores, with its serial and parallel drivers); numba's on-disk cache serves later processes.
"""
from __future__ import annotations

import numpy as np

from search.dynamics import closed_form_kernels, spatial_kernels
from search.dynamics.arm import Arm
from search.dynamics.evaluation import Evaluation, trajectory_batch
from search.dynamics.measures import Measures
from search.dynamics.spatial import SpatialArm

if closed_form_kernels.numba_available():
    from numba import njit, prange

    from search.dynamics.closed_form_kernels import (_sincos, _sincos_rows, _weighted_work_peak,
                                                     _work_peak)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _outward(ax, ay, w, al, length, s, c, d, dd, com):  # pragma: no cover - compiled
        """One step of the forward recursion, from link i - 1 to link i.

        Args: (ax, ay), the acceleration of joint i - 1 in link i - 1's frame (m/s^2); w, al,
        link i - 1's absolute angular speed (rad/s) and acceleration (rad/s^2); length, link
        i - 1's (m); s, c, d, dd, the sine and cosine of joint i's relative angle, its speed
        (rad/s) and acceleration (rad/s^2); com, link i's centre-of-mass offset (m).

        Returns: (ax, ay) of joint i in link i's frame, link i's w and al, and (cx, cy), the
        acceleration of link i's centre of mass in its frame.
        """
        w_sq = w * w
        ux = ax - w_sq * length
        uy = ay + al * length
        ax = c * ux + s * uy
        ay = c * uy - s * ux
        w = w + d
        al = al + dd
        return ax, ay, w, al, ax - w * w * com, ay + al * com

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _inward(fx, fy, moment, length, mass, inertia, com_mass, al, cx, cy):  # pragma: no cover
        """One step of the backward recursion: link i's (f_i, n_i) from (f_{i+1}, n_{i+1}).

        f_{i+1} = (fx, fy) in link i's frame (N), n_{i+1} = moment (Nm); link i's length (m),
        mass (kg), inertia (kg m^2), offset times mass (kg m), angular acceleration al (rad/s^2)
        and centre-of-mass acceleration (cx, cy) (m/s^2). Returns (fx, fy, moment) of link i.
        """
        moment = moment + inertia * al + com_mass * cy + length * fy
        return fx + mass * cx, fy + mass * cy, moment

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _rotate(fx, fy, s, c):  # pragma: no cover - compiled
        """(fx, fy) from link i + 1's frame into link i's, s and c of joint i + 1's angle."""
        return c * fx - s * fy, s * fx + c * fy

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _accumulate(w_abs, w_pos, g_sq, g_max, g, d, full):  # pragma: no cover - compiled
        """The running sums and maximum of one joint, after its torque g (Nm) at speed d.

        Work and peak by :func:`search.dynamics.closed_form_kernels._work_peak`, as the
        closed-form kernel's.
        """
        if full:
            power = g * d
            if not power <= 0.0:  # max(0, power), NaN kept as np.maximum keeps it
                w_pos += power
            g_sq += g * g
        w_abs, g_max = _work_peak(w_abs, g_max, g, d)
        return w_abs, w_pos, g_sq, g_max

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _store(out, p, n, scale, v1, v2, v3, v4, v5, v6):  # pragma: no cover - compiled
        """out[p, :n] = (v1, ..., vn) * scale."""
        out[p, 0] = v1 * scale
        if n > 1:
            out[p, 1] = v2 * scale
        if n > 2:
            out[p, 2] = v3 * scale
        if n > 3:
            out[p, 3] = v4 * scale
        if n > 4:
            out[p, 4] = v5 * scale
        if n > 5:
            out[p, 5] = v6 * scale

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _torques(n, q, d, dd, arm):  # pragma: no cover - compiled
        """The joint torques (Nm) of one sample by the RNE recursion, unrolled for 6 links.

        Args: n, the number of links; q, d, dd, 6-tuples of the joints' angles (rad), speeds
        (rad/s) and accelerations (rad/s^2), entries n.. ignored; arm, :func:`_arm_tuple`'s.

        Returns: the 6-tuple of torques (entries n.. zero). Each step guarded by n (see the
        module docstring for why); joint i's quantities: s and c (sin, cos of its angle), cx, cy
        (its link's centre-of-mass acceleration), al (its link's absolute angular acceleration),
        g (its torque).
        """
        q1, q2, q3, q4, q5, q6 = q
        gravity = arm[7]
        s1 = s2 = s3 = s4 = s5 = s6 = 0.0
        c1 = c2 = c3 = c4 = c5 = c6 = 1.0
        if gravity != 0.0:
            s1, c1 = _sincos(q1)
        if n > 1:
            s2, c2 = _sincos(q2)
        if n > 2:
            s3, c3 = _sincos(q3)
        if n > 3:
            s4, c4 = _sincos(q4)
        if n > 4:
            s5, c5 = _sincos(q5)
        if n > 5:
            s6, c6 = _sincos(q6)
        return _torques_of(n, (s1, s2, s3, s4, s5, s6), (c1, c2, c3, c4, c5, c6), d, dd, arm)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _torques_of(n, sines, cosines, d, dd, arm):  # pragma: no cover - compiled
        """:func:`_torques` given the sines and cosines of the joints' angles (6-tuples; the
        first link's are used only with gravity)."""
        s1, s2, s3, s4, s5, s6 = sines
        c1, c2, c3, c4, c5, c6 = cosines
        d1, d2, d3, d4, d5, d6 = d
        dd1, dd2, dd3, dd4, dd5, dd6 = dd
        ln, ms, cm, it, mc, payload_mass, payload_inertia, gravity, tip = arm
        cx2 = cx3 = cx4 = cx5 = cx6 = 0.0
        cy2 = cy3 = cy4 = cy5 = cy6 = 0.0
        al2 = al3 = al4 = al5 = al6 = 0.0
        g2 = g3 = g4 = g5 = g6 = 0.0
        # forward, base to tip; gravity as an upward acceleration of the base
        ax = 0.0
        ay = 0.0
        if gravity != 0.0:
            ax = gravity * s1
            ay = gravity * c1
        w = d1
        al = dd1
        cx1 = ax - w * w * cm[0]
        cy1 = ay + al * cm[0]
        al1 = al
        if n > 1:
            ax, ay, w, al, cx2, cy2 = _outward(ax, ay, w, al, ln[0], s2, c2, d2, dd2, cm[1])
            al2 = al
        if n > 2:
            ax, ay, w, al, cx3, cy3 = _outward(ax, ay, w, al, ln[1], s3, c3, d3, dd3, cm[2])
            al3 = al
        if n > 3:
            ax, ay, w, al, cx4, cy4 = _outward(ax, ay, w, al, ln[2], s4, c4, d4, dd4, cm[3])
            al4 = al
        if n > 4:
            ax, ay, w, al, cx5, cy5 = _outward(ax, ay, w, al, ln[3], s5, c5, d5, dd5, cm[4])
            al5 = al
        if n > 5:
            ax, ay, w, al, cx6, cy6 = _outward(ax, ay, w, al, ln[4], s6, c6, d6, dd6, cm[5])
            al6 = al
        # backward, from the payload at the tip (in the last link's frame) to the base
        fx = payload_mass * (ax - w * w * tip)
        fy = payload_mass * (ay + al * tip)
        moment = payload_inertia * al
        if n > 5:
            fx, fy, g6 = _inward(fx, fy, moment, ln[5], ms[5], it[5], mc[5], al6, cx6, cy6)
            fx, fy = _rotate(fx, fy, s6, c6)
            moment = g6
        if n > 4:
            fx, fy, g5 = _inward(fx, fy, moment, ln[4], ms[4], it[4], mc[4], al5, cx5, cy5)
            fx, fy = _rotate(fx, fy, s5, c5)
            moment = g5
        if n > 3:
            fx, fy, g4 = _inward(fx, fy, moment, ln[3], ms[3], it[3], mc[3], al4, cx4, cy4)
            fx, fy = _rotate(fx, fy, s4, c4)
            moment = g4
        if n > 2:
            fx, fy, g3 = _inward(fx, fy, moment, ln[2], ms[2], it[2], mc[2], al3, cx3, cy3)
            fx, fy = _rotate(fx, fy, s3, c3)
            moment = g3
        if n > 1:
            fx, fy, g2 = _inward(fx, fy, moment, ln[1], ms[1], it[1], mc[1], al2, cx2, cy2)
            fx, fy = _rotate(fx, fy, s2, c2)
            moment = g2
        _, _, g1 = _inward(fx, fy, moment, ln[0], ms[0], it[0], mc[0], al1, cx1, cy1)
        return g1, g2, g3, g4, g5, g6

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _six(x, n):  # pragma: no cover - compiled
        """x[:n] of the 1-d array x as a 6-tuple, zeros after them."""
        return (x[0], x[1] if n > 1 else 0.0, x[2] if n > 2 else 0.0,
                x[3] if n > 3 else 0.0, x[4] if n > 4 else 0.0, x[5] if n > 5 else 0.0)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _arm_tuple(links, payload_mass, payload_inertia, gravity):  # pragma: no cover
        """The arm as :func:`_torques` takes it, scalars only (the recursion then reads no
        array): (lengths, masses, centre-of-mass offsets, inertias, offsets times masses), each
        a 6-tuple, then the payload's mass and inertia, gravity and the last link's length (the
        payload's lever)."""
        n = links.shape[1]
        return (_six(links[0], n), _six(links[1], n), _six(links[2], n), _six(links[3], n),
                _six(links[4], n), payload_mass, payload_inertia, gravity, links[0, n - 1])

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _joints(x, k, n):  # pragma: no cover - compiled
        """x[k, :n] of the 2-d array x as a 6-tuple, zeros after them (no row view: one per
        sample would cost an allocation)."""
        return (x[k, 0], x[k, 1] if n > 1 else 0.0, x[k, 2] if n > 2 else 0.0,
                x[k, 3] if n > 3 else 0.0, x[k, 4] if n > 4 else 0.0, x[k, 5] if n > 5 else 0.0)

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _walk(q, p, dt, links, payload_mass, payload_inertia, gravity, full,
              work, positive, squared, peak):  # pragma: no cover - compiled
        """The measures of trajectory p of q (P, N + 1, J) into row p of the outputs.

        links: (5, J) lengths (m), masses (kg), centre-of-mass offsets (m), inertias (kg m^2)
        and offsets times masses (kg m). full: False computes work and peak only (positive and
        squared are left as they are).

        Joint i's quantities: d (qd_k), e (qd_{k+1}), dd (qdd_k), g (its torque, by
        :func:`_torques`), and its sums wa, wp, sq and maximum pk.
        """
        n = links.shape[1]
        arm = _arm_tuple(links, payload_mass, payload_inertia, gravity)
        x = q[p]
        d1 = d2 = d3 = d4 = d5 = d6 = 0.0
        e1 = e2 = e3 = e4 = e5 = e6 = 0.0
        dd1 = dd2 = dd3 = dd4 = dd5 = dd6 = 0.0
        wa1 = wa2 = wa3 = wa4 = wa5 = wa6 = 0.0
        wp1 = wp2 = wp3 = wp4 = wp5 = wp6 = 0.0
        sq1 = sq2 = sq3 = sq4 = sq5 = sq6 = 0.0
        pk1 = pk2 = pk3 = pk4 = pk5 = pk6 = 0.0
        d1 = (x[1, 0] - x[0, 0]) / dt
        if n > 1:
            d2 = (x[1, 1] - x[0, 1]) / dt
        if n > 2:
            d3 = (x[1, 2] - x[0, 2]) / dt
        if n > 3:
            d4 = (x[1, 3] - x[0, 3]) / dt
        if n > 4:
            d5 = (x[1, 4] - x[0, 4]) / dt
        if n > 5:
            d6 = (x[1, 5] - x[0, 5]) / dt
        for k in range(x.shape[0] - 2):
            # qd at k + 1 and qdd at k, exactly as numpy's diff / dt
            e1 = (x[k + 2, 0] - x[k + 1, 0]) / dt
            dd1 = (e1 - d1) / dt
            if n > 1:
                e2 = (x[k + 2, 1] - x[k + 1, 1]) / dt
                dd2 = (e2 - d2) / dt
            if n > 2:
                e3 = (x[k + 2, 2] - x[k + 1, 2]) / dt
                dd3 = (e3 - d3) / dt
            if n > 3:
                e4 = (x[k + 2, 3] - x[k + 1, 3]) / dt
                dd4 = (e4 - d4) / dt
            if n > 4:
                e5 = (x[k + 2, 4] - x[k + 1, 4]) / dt
                dd5 = (e5 - d5) / dt
            if n > 5:
                e6 = (x[k + 2, 5] - x[k + 1, 5]) / dt
                dd6 = (e6 - d6) / dt
            g1, g2, g3, g4, g5, g6 = _torques(
                n, _joints(x, k, n), (d1, d2, d3, d4, d5, d6),
                (dd1, dd2, dd3, dd4, dd5, dd6), arm)
            # the measures at sample k
            wa1, wp1, sq1, pk1 = _accumulate(wa1, wp1, sq1, pk1, g1, d1, full)
            if n > 1:
                wa2, wp2, sq2, pk2 = _accumulate(wa2, wp2, sq2, pk2, g2, d2, full)
            if n > 2:
                wa3, wp3, sq3, pk3 = _accumulate(wa3, wp3, sq3, pk3, g3, d3, full)
            if n > 3:
                wa4, wp4, sq4, pk4 = _accumulate(wa4, wp4, sq4, pk4, g4, d4, full)
            if n > 4:
                wa5, wp5, sq5, pk5 = _accumulate(wa5, wp5, sq5, pk5, g5, d5, full)
            if n > 5:
                wa6, wp6, sq6, pk6 = _accumulate(wa6, wp6, sq6, pk6, g6, d6, full)
            d1, d2, d3, d4, d5, d6 = e1, e2, e3, e4, e5, e6
        _store(work, p, n, dt, wa1, wa2, wa3, wa4, wa5, wa6)
        _store(peak, p, n, 1.0, pk1, pk2, pk3, pk4, pk5, pk6)
        if full:
            _store(positive, p, n, dt, wp1, wp2, wp3, wp4, wp5, wp6)
            _store(squared, p, n, dt, sq1, sq2, sq3, sq4, sq5, sq6)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _measures_parallel(q, dt, links, payload_mass, payload_inertia, gravity,
                           full):  # pragma: no cover - compiled
        """The measures, each (P, J), of q (P, N + 1, J): one trajectory per prange task.

        Without ``full``, positive and squared are (0, J).
        """
        n_traj, n_joints = q.shape[0], q.shape[2]
        work = np.empty((n_traj, n_joints))
        peak = np.empty((n_traj, n_joints))
        rows = n_traj if full else 0
        positive = np.empty((rows, n_joints))
        squared = np.empty((rows, n_joints))
        for row in prange(n_traj):
            p = np.int64(row)  # prange's index is unsigned: one walker signature
            _walk(q, p, dt, links, payload_mass, payload_inertia, gravity, full,
                  work, positive, squared, peak)
        return work, positive, squared, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _measures_serial(q, dt, links, payload_mass, payload_inertia, gravity,
                         full):  # pragma: no cover - compiled
        """:func:`_measures_parallel` on the calling thread only: no thread pool, fork safe."""
        n_traj, n_joints = q.shape[0], q.shape[2]
        work = np.empty((n_traj, n_joints))
        peak = np.empty((n_traj, n_joints))
        rows = n_traj if full else 0
        positive = np.empty((rows, n_joints))
        squared = np.empty((rows, n_joints))
        for p in range(n_traj):
            _walk(q, p, dt, links, payload_mass, payload_inertia, gravity, full,
                  work, positive, squared, peak)
        return work, positive, squared, peak


    # -- exact states at quadrature nodes (see evaluate_states_rne_fused)

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _accumulate_node(sums, n, weight, g, d):  # pragma: no cover - compiled
        """The running work (J) and peaks (Nm) of up to 6 joints, sums = (w1..w6, m1..m6), after
        a node of torques g and speeds d (6-tuples) and quadrature weight ``weight`` (s); by
        :func:`search.dynamics.closed_form_kernels._weighted_work_peak`, as the closed form's."""
        w1, w2, w3, w4, w5, w6, m1, m2, m3, m4, m5, m6 = sums
        w1, m1 = _weighted_work_peak(w1, m1, g[0], d[0], weight)
        if n > 1:
            w2, m2 = _weighted_work_peak(w2, m2, g[1], d[1], weight)
        if n > 2:
            w3, m3 = _weighted_work_peak(w3, m3, g[2], d[2], weight)
        if n > 3:
            w4, m4 = _weighted_work_peak(w4, m4, g[3], d[3], weight)
        if n > 4:
            w5, m5 = _weighted_work_peak(w5, m5, g[4], d[4], weight)
        if n > 5:
            w6, m6 = _weighted_work_peak(w6, m6, g[5], d[5], weight)
        return w1, w2, w3, w4, w5, w6, m1, m2, m3, m4, m5, m6

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _store_sums(sums, n, p, work, peak):  # pragma: no cover - compiled
        """Row p of work and peak from :func:`_accumulate_node`'s sums."""
        w1, w2, w3, w4, w5, w6, m1, m2, m3, m4, m5, m6 = sums
        _store(work, p, n, 1.0, w1, w2, w3, w4, w5, w6)
        _store(peak, p, n, 1.0, m1, m2, m3, m4, m5, m6)

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _walk_states(q, qd, qdd, weights, p, links, payload_mass, payload_inertia, gravity,
                     work, peak):  # pragma: no cover - compiled
        """Work and peaks of trajectory p from its states (P, S, J) at S nodes of weights
        (1, S) or (P, S), into row p of the outputs; the arm as for :func:`_walk`."""
        n = links.shape[1]
        arm = _arm_tuple(links, payload_mass, payload_inertia, gravity)
        w = weights[0] if weights.shape[0] == 1 else weights[p]
        x, v, a = q[p], qd[p], qdd[p]
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s in range(x.shape[0]):
            d = _joints(v, s, n)
            g = _torques(n, _joints(x, s, n), d, _joints(a, s, n), arm)
            sums = _accumulate_node(sums, n, w[s], g, d)
        _store_sums(sums, n, p, work, peak)

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _rows_work_peak(rows, weights, m, links, payload_mass, payload_inertia,
                        gravity):  # pragma: no cover - compiled
        """One trajectory's work (J) and peaks (Nm) from its states at m nodes, in the rows of
        a scratch array (``search.dynamics.closed_form_kernels.ROWS``; (ROWS, J, S), S >= m):
        the sines and cosines of the angles on vector lanes first
        (:func:`search.dynamics.closed_form_kernels._sincos_rows`, into rows 3 and 4; the first
        joint's only with gravity), then node by node the RNE torques (:func:`_torques_of`,
        into row 5) and the sums with the weights (m,); the arm as for :func:`_walk`.

        Returns:
            (w1..w6, m1..m6): the joints' work and peaks (entries J.. zero).
        """
        n = links.shape[1]
        arm = _arm_tuple(links, payload_mass, payload_inertia, gravity)
        for j in range(0 if gravity != 0.0 else 1, n):
            _sincos_rows(rows[0, j], rows[3, j], rows[4, j], m)
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s in range(m):
            d = _column(rows[1], s, n, 0.0, True)
            g = _torques_of(n, _column(rows[3], s, n, 0.0, gravity != 0.0),
                            _column(rows[4], s, n, 1.0, gravity != 0.0), d,
                            _column(rows[2], s, n, 0.0, True), arm)
            rows[5, 0, s] = g[0]
            if n > 1:
                rows[5, 1, s] = g[1]
            if n > 2:
                rows[5, 2, s] = g[2]
            if n > 3:
                rows[5, 3, s] = g[3]
            if n > 4:
                rows[5, 4, s] = g[4]
            if n > 5:
                rows[5, 5, s] = g[5]
            sums = _accumulate_node(sums, n, weights[s], g, d)
        return sums

    @njit(inline="always", fastmath=False, error_model="numpy")
    def _column(x, s, n, blank, first):  # pragma: no cover - compiled
        """x[:n, s] of the 2-d array x as a 6-tuple, ``blank`` after them (and for the first
        unless ``first``)."""
        return (x[0, s] if first else blank, x[1, s] if n > 1 else blank,
                x[2, s] if n > 2 else blank, x[3, s] if n > 3 else blank,
                x[4, s] if n > 4 else blank, x[5, s] if n > 5 else blank)

    @njit(parallel=True, fastmath=False, error_model="numpy", cache=True)
    def _states_parallel(q, qd, qdd, weights, links, payload_mass, payload_inertia,
                         gravity):  # pragma: no cover - compiled
        """Work (J) and peaks (Nm), each (P, J), from exact states: one trajectory a task."""
        n_traj, n_joints = q.shape[0], q.shape[2]
        work = np.empty((n_traj, n_joints))
        peak = np.empty((n_traj, n_joints))
        for row in prange(n_traj):
            p = np.int64(row)  # prange's index is unsigned: one walker signature
            _walk_states(q, qd, qdd, weights, p, links, payload_mass, payload_inertia, gravity,
                         work, peak)
        return work, peak

    @njit(fastmath=False, error_model="numpy", cache=True)
    def _states_serial(q, qd, qdd, weights, links, payload_mass, payload_inertia,
                       gravity):  # pragma: no cover - compiled
        """:func:`_states_parallel` on the calling thread only: no thread pool, fork safe."""
        n_traj, n_joints = q.shape[0], q.shape[2]
        work = np.empty((n_traj, n_joints))
        peak = np.empty((n_traj, n_joints))
        for p in range(n_traj):
            _walk_states(q, qd, qdd, weights, p, links, payload_mass, payload_inertia, gravity,
                         work, peak)
        return work, peak


def arm_arguments(arm: Arm) -> tuple:
    """The kernels' view of an arm: links (5, J) (Arm.link_parameters and c_i m_i), read-only,
    then the payload's mass (kg) and inertia (kg m^2) and gravity (m/s^2) as floats."""
    links = arm.link_parameters()
    links = np.vstack([links, links[2] * links[1]])
    return (closed_form_kernels.read_only(links), float(arm.payload_mass),
            float(arm.payload_inertia), float(arm.gravity))


def dynamics_arguments(arm: Arm) -> tuple:
    """The exact-state walkers' view of a planar arm's dynamics: (mode, coefficients, links,
    payload mass, payload inertia, gravity). ``mode`` is 0 for the paper's model, whose closed
    form (:func:`search.dynamics.closed_form_kernels.robot_coefficients`, the 8 coefficients)
    the walkers then take, and 1 for any other arm, whose RNE (:func:`arm_arguments`) they take
    (the 8 coefficients are then zeros, unused)."""
    if arm.is_paper_model:
        links = closed_form_kernels.read_only(np.zeros((5, 3)))
        return (0, closed_form_kernels.robot_coefficients(arm), links, 0.0, 0.0, 0.0)
    return (1, np.zeros(8)) + arm_arguments(arm)


def _require_numba() -> None:
    if not closed_form_kernels.numba_available():
        raise ImportError("search.dynamics.rne_kernels needs numba (pip install numba); "
                          "search.dynamics.rne.measures_rne computes the same without it")


def _run(q: np.ndarray, dt: float, arm: Arm, threads: int | None, full: bool) -> tuple:
    """The kernel's four arrays (work, positive, squared, peak) for q, serial or parallel."""
    _require_numba()
    q = trajectory_batch(q, arm.n_joints)
    arguments = (closed_form_kernels.read_only(q), float(dt), *arm_arguments(arm), bool(full))
    return closed_form_kernels.run_kernel(_measures_parallel, _measures_serial, arguments,
                                          threads)


def prepare(arm, say=None) -> None:
    """Make ``arm``'s kernel ready before a run's first evaluation: a spatial arm's kernel is
    generated and compiled now (:func:`search.dynamics.spatial_kernels.prepare`, which tells
    ``say`` when that is a first compile, seconds long); a planar arm's kernels need nothing
    (numba's on-disk cache serves them). ``say``: one progress line, None for silence."""
    if isinstance(arm, SpatialArm):
        spatial_kernels.prepare(arm, say)


def measures_fused(q: np.ndarray, dt: float, arm: Arm, threads: int | None = None) -> Measures:
    """Every energy measure of a batch of trajectories, by RNE, in one fused pass (numba).

    Same contract and results as :func:`search.dynamics.rne.measures_rne` (the same forward
    differences and operations in the same order; sin/cos and the sums rounded differently:
    agreement to ~1e-15 relative). Non-finite angles give NaN or inf measures in their own rows
    only. The results do not depend on ``threads``.

    Args:
        q: joint angles in rad, shape (P, N + 1, J), N >= 2, uniform step, J = the arm's; a
            single (N + 1, J) trajectory is P = 1. Never written to; read-only arrays are fine.
        dt: time step in s.
        arm: the arm (any J <= 6).
        threads: numba threads for this call, restored afterwards, as in
            :func:`search.dynamics.closed_form_kernels.evaluate_fused`: None keeps numba's
            current setting; 1 runs on the calling thread without numba's pool (for worker
            processes; also what a process forked from one that used the pool does).

    Returns:
        :class:`search.dynamics.measures.Measures`, each array (P, J).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    if isinstance(arm, SpatialArm):
        return spatial_kernels.measures_fused(q, dt, arm, threads=threads)
    return Measures(*_run(q, dt, arm, threads, full=True))


def evaluate_rne_fused(q: np.ndarray, dt: float, arm: Arm, threads: int | None = None
                       ) -> Evaluation:
    """Work (J) and peak torques (Nm), each (P, J), fused: :func:`measures_fused`'s two.

    The same arguments as :func:`measures_fused`; the kernel skips the other measures (about 10 %
    faster). On the paper's arm (``Arm.paper()``) the same as
    :func:`search.dynamics.closed_form_kernels.evaluate_fused` and
    :func:`search.dynamics.inverse.evaluate_numpy` to rounding.
    """
    if isinstance(arm, SpatialArm):
        return spatial_kernels.evaluate_rne_fused(q, dt, arm, threads=threads)
    work, _, _, peak = _run(q, dt, arm, threads, full=False)
    return Evaluation(work=work, peak_torque=peak)


def evaluate_states_rne_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                              dt_or_weights: float | np.ndarray, arm: Arm,
                              threads: int | None = None) -> Evaluation:
    """Work and peak torques of any arm from exact states at quadrature nodes, by RNE (numba).

    What :func:`search.dynamics.quadrature.evaluate_states_numpy` computes, for any arm of 1 to 6
    links, in one pass per trajectory without (P, S, J) temporaries: the torques by
    :func:`_torques` at every node, W_i = sum_s w_s |Gamma_i qd_i| (in node order) and
    peak_i = max_s |Gamma_i| over all nodes, zero-weight ones included (agreement with numpy to
    ~1e-15 relative). The results do not depend on ``threads``.

    Args:
        q, qd, qdd: angles (rad), velocities (rad/s), accelerations (rad/s^2) at S nodes, each
            (P, S, J), J the arm's. Never written to.
        dt_or_weights: quadrature weights in s, (S,) shared or (P, S); or a time step dt in s for
            S uniform samples (the trapezoid rule).
        arm: the arm.
        threads: as for :func:`measures_fused`.

    Returns:
        An :class:`Evaluation`: work (P, J) in J and peak_torque (P, J) in Nm.

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    if isinstance(arm, SpatialArm):
        return spatial_kernels.evaluate_states_rne_fused(q, qd, qdd, dt_or_weights, arm,
                                                         threads=threads)
    _require_numba()
    q, qd, qdd = closed_form_kernels.check_states(q, qd, qdd, arm.n_joints)
    weights = closed_form_kernels.node_weights(dt_or_weights, q.shape[0], q.shape[1])
    read_only = closed_form_kernels.read_only
    arguments = (read_only(q), read_only(qd), read_only(qdd), read_only(weights),
                 *arm_arguments(arm))
    work, peak = closed_form_kernels.run_kernel(_states_parallel, _states_serial, arguments,
                                                threads)
    return Evaluation(work=work, peak_torque=peak)
