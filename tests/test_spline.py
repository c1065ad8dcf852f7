"""Analytic-state families (search.trajectories.spline) and their quadrature (search.dynamics.quadrature)."""
import numpy as np
import pytest

from search.trajectories import techniques
from search.dynamics.inverse import evaluate, finite_differences, mass_matrix
from search.dynamics.arm import Arm
from search.trajectories.dense import DenseSpline, acceleration_basis, dense_knot_times
from search.trajectories.spline import ViaSpline, evaluate_on_grid, spline_eval, time_law
from search.dynamics.quadrature import (PEAK_GAP, evaluate_states, gauss_legendre, rule_size,
                                       trapezoid_weights)
from search.dynamics.task import Task

ROBOT = Arm.paper()
FAMILIES = [ViaSpline(), DenseSpline(), DenseSpline(jumps=True)]


def family_id(family) -> str:
    return family.name + ("_jumps" if getattr(family, "jumps", False) else "")


@pytest.fixture
def task():
    return Task.paper(steps=400)


@pytest.fixture
def other_task():
    """Other postures, another duration and grid: nothing about the paper's task."""
    return Task(start=(0.3, -0.4, 1.1), end=(-0.2, 0.5, 0.9), duration=3.0, steps=600)


def random_genomes(family, task, n, seed=0, spread=1.0):
    """Genomes drawn uniformly in the bounds, shrunk by ``spread`` about the box centre."""
    low, high = family.bounds(task)
    u = np.random.default_rng(seed).uniform(-spread, spread, size=(n, low.size))
    return (low + high) / 2 + u * (high - low) / 2


def kinetic_energy(q, qd):
    return 0.5 * np.einsum("psi,psij,psj->ps", qd, mass_matrix(q, ROBOT), qd)


# ---------------------------------------------------------------------------------- quadrature


def test_gauss_legendre_integrates_piecewise_polynomials_exactly():
    """Order n is exact for degree 2n - 1 on each piece, whatever the pieces' lengths."""
    breaks = np.array([0.0, 0.01, 0.5, 0.5, 2.0, 3.0])  # a tiny piece and an empty one
    times, weights = gauss_legendre(breaks, 3)
    size = rule_size(3)                 # 3 Gauss nodes, 2 end nodes and the peak's between
    assert size == 9
    assert times.shape == weights.shape == (5 * size,)
    assert np.all(np.diff(times) >= 0)
    ends = times.reshape(5, size)[:, [0, -1]]          # each piece's end nodes, just inside
    np.testing.assert_allclose(ends, np.stack([breaks[:-1], breaks[1:]], axis=1), atol=1e-9)
    assert np.all(weights.reshape(5, size)[:, [0, -1]] == 0)
    assert np.count_nonzero(weights.reshape(5, size)[2]) == 0          # the empty piece
    assert np.all(np.count_nonzero(weights.reshape(5, size)[[0, 1, 3, 4]], axis=1) == 3)
    gaps = np.diff(times.reshape(5, size), axis=1).max(axis=1)     # no gap over PEAK_GAP
    assert np.all(gaps <= PEAK_GAP * np.diff(breaks) + 1e-12)
    f = np.where(times < 0.5, times**5 - 2 * times, 3 * times**4)  # a jump at 0.5
    exact = (0.5**6 / 6 - 0.5**2) + 3 * (3.0**5 - 0.5**5) / 5
    assert np.sum(weights * f) == pytest.approx(exact, rel=1e-13)


def test_evaluate_states_is_the_papers_evaluator_given_its_states(task):
    """Fed the forward-difference states with rectangle weights, it is search.dynamics.inverse.evaluate."""
    q = np.concatenate([techniques.cos_var(task), techniques.linear(task, 2.0)])
    qk, qd, qdd = finite_differences(q, task.dt)
    ours = evaluate_states(qk, qd, qdd, np.full(qk.shape[1], task.dt), ROBOT)
    theirs = evaluate(q, task.dt, ROBOT)
    np.testing.assert_allclose(ours.work, theirs.work, rtol=1e-12)
    np.testing.assert_allclose(ours.peak_torque, theirs.peak_torque, rtol=1e-12)


def test_exact_states_are_the_limit_of_the_papers_grid(task):
    """cos_var (eq. 8) in closed form: the paper's forward-difference W converges to ours at
    first order in dt (halving dt halves the gap), and a fine Gauss rule agrees with a fine
    uniform grid (the kinks of |power| where a joint's power changes sign limit both to
    second order in the piece length, hence the many pieces)."""
    duration, disp = task.duration, task.displacement

    def cos_states(t):
        w = np.pi / duration
        s = (0.5 * (1 - np.cos(w * t)), 0.5 * w * np.sin(w * t), 0.5 * w**2 * np.cos(w * t))
        q, qd, qdd = (x[None, :, None] * disp for x in s)
        return np.asarray(task.start) + q, qd, qdd

    times, weights = gauss_legendre(np.linspace(0, duration, 513), 8)
    exact = evaluate_states(*cos_states(times), weights, ROBOT).total_work[0]
    fine = Task.paper(steps=20000)
    on_grid = evaluate_states(*cos_states(fine.times), fine.dt, ROBOT).total_work[0]
    assert on_grid == pytest.approx(exact, rel=1e-6)
    gaps = [evaluate(techniques.cos_var(Task.paper(steps=n)), duration / n, ROBOT).total_work[0]
            - exact for n in (2000, 4000)]
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.01)
    assert abs(gaps[1]) / exact < 2e-3


def test_evaluate_states_chunks_and_weights_shapes(task, monkeypatch):
    """Per-trajectory weights, shared weights, a scalar dt, and chunking all agree."""
    import search.dynamics.quadrature as states
    family = DenseSpline()
    genomes = random_genomes(family, task, 5, spread=0.05)
    times = task.times
    q, qd, qdd = family.states(genomes, times, task)
    base = evaluate_states(q, qd, qdd, task.dt, ROBOT)
    shared = trapezoid_weights(times.size, task.dt)
    per_traj = np.broadcast_to(shared, (5, times.size))
    monkeypatch.setattr(states, "CHUNK_SAMPLES", 2 * times.size)  # chunks of 2 trajectories
    for weights in (shared, per_traj):
        other = evaluate_states(q, qd, qdd, weights, ROBOT)
        np.testing.assert_allclose(other.work, base.work, rtol=1e-14)
        np.testing.assert_array_equal(other.peak_torque, base.peak_torque)


# -------------------------------------------------------------------------------- splines


def test_spline_eval_reproduces_cubics_and_its_end_conditions():
    """A cubic with zero end slopes is its own clamped spline; not-a-knot reproduces any cubic."""
    knots = np.array([0.0, 0.3, 1.0, 1.2, 2.0])
    x = np.linspace(-0.1, 2.1, 23)
    points = np.broadcast_to(x[None, :, None], (1, x.size, 2))
    clamped_cubic = lambda t: 2 * t**3 - 6 * t**2 + 1  # slope 6t^2 - 12t: zero at 0 and 2
    any_cubic = lambda t: t**3 - 2 * t + 0.5
    for ends, f, d1, d2 in [("clamped", clamped_cubic, lambda t: 6 * t**2 - 12 * t,
                             lambda t: 12 * t - 12),
                            ("not-a-knot", any_cubic, lambda t: 3 * t**2 - 2, lambda t: 6 * t)]:
        values = np.stack([f(knots), 2 * f(knots)], axis=-1)[None]          # (1, K + 1, 2)
        got = spline_eval(knots, values, points, ends)
        for derivative, expected in zip(got, (f, d1, d2)):
            np.testing.assert_allclose(derivative[0], np.stack([expected(x), 2 * expected(x)], -1),
                                       atol=1e-10)
    # natural: zero curvature at both ends
    values = np.sin(knots)[None, :, None]
    ends_points = np.array([0.0, 2.0])[None, :, None]
    np.testing.assert_allclose(spline_eval(knots, values, ends_points, "natural")[2], 0,
                               atol=1e-14)


def test_acceleration_basis_integrates_piecewise_linear_accelerations():
    """Accelerations linear in time from rest: q = a t^2 / 2 + c t^3 / 6 exactly."""
    knots = np.array([0.0, 0.1, 0.7, 2.0])
    accel = 0.4 + 1.5 * knots                   # a + c t with a = 0.4, c = 1.5
    x = np.linspace(0, 2.0, 17)
    b0, b1, b2 = acceleration_basis(knots, x)
    np.testing.assert_allclose(b2 @ accel, 0.4 + 1.5 * x, atol=1e-13)
    np.testing.assert_allclose(b1 @ accel, 0.4 * x + 0.75 * x**2, atol=1e-13)
    np.testing.assert_allclose(b0 @ accel, 0.2 * x**2 + 0.25 * x**3, atol=1e-13)


def test_time_law_is_a_trapezoid_for_unit_shapes():
    """alpha = beta = 1: linear ramps; s reaches 1 at T; speed v = 1 / (T - (a + d) / 2)."""
    t = np.linspace(0, 10, 101)
    a, d = np.array([[2.0]]), np.array([[3.0]])
    ones = np.ones((1, 1, 2))
    s, ds, dds = time_law(t, 10.0, a, d, ones, ones)
    v = 1 / (10 - 2.5)
    expected_ds = v * np.clip(np.minimum(t / 2, (10 - t) / 3), 0, 1)
    np.testing.assert_allclose(ds[0, :, 0], expected_ds, atol=1e-14)
    np.testing.assert_allclose(s[0, [0, -1], 0], [0, 1], atol=1e-14)
    np.testing.assert_allclose(dds[0, t < 2, 0], v / 2, rtol=1e-12)
    np.testing.assert_allclose(dds[0, (t > 2) & (t < 7), 0], 0, atol=1e-15)


# ---------------------------------------------------------------------------------- families


def test_per_genome_times_give_the_same_states(task):
    """states() with times (P, S) equals states() with the shared times (S,)."""
    for family in FAMILIES:
        genomes = random_genomes(family, task, 3, seed=4, spread=0.3)
        shared = np.linspace(0, task.duration, 57)
        one = family.states(genomes, shared, task)
        per = family.states(genomes, np.broadcast_to(shared, (3, 57)), task)
        for a, b in zip(one, per):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


def test_via_spline_bounds_scale_with_the_task(task, other_task):
    family = ViaSpline(via_points=3)
    for tk in (task, other_task):
        low, high = family.bounds(tk)
        names = family.gene_names(3)
        assert low.shape == high.shape == (family.n_genes(3),) == (len(names),)
        span = np.abs(tk.displacement).max()
        via = slice(0, 9)
        u = np.repeat(family.via_parameters(), 3)
        line = np.tile(tk.start, 3) + u * np.tile(tk.displacement, 3)
        np.testing.assert_allclose((low[via] + high[via]) / 2, line, atol=1e-15)
        np.testing.assert_allclose((high[via] - low[via]) / 2, span, rtol=1e-15)
        ramps = [i for i, n in enumerate(names) if "duration" in n]
        np.testing.assert_allclose(low[ramps], 10 * tk.dt)
        np.testing.assert_allclose(high[ramps], 0.45 * tk.duration)
    # a joint that barely moves still gets the full swing of the task's largest displacement
    small = Task(start=(0.0, 1.0, 0.0), end=(1.5, 1.0 + 1e-3, 0.0), duration=5.0, steps=500)
    low, high = family.bounds(small)
    assert (high[1] - low[1]) / 2 == pytest.approx(1.5)
    assert (high[2] - low[2]) / 2 == pytest.approx(1.5)


def test_dense_bounds_scale_with_the_task(task, other_task):
    family = DenseSpline(knots=12)
    for tk in (task, other_task):
        low, high = family.bounds(tk)
        h = np.diff(family.knot_times(tk))
        spacing = np.repeat(np.concatenate([h[:1], (h[:-1] + h[1:]) / 2, h[-1:]]), 3)
        np.testing.assert_allclose(low, -high)
        np.testing.assert_allclose(high * tk.duration * spacing / np.abs(tk.displacement).max(),
                                   family.accel_swing, rtol=1e-12)
    # the first interval, T (u - lambda sin(2 pi u) / (2 pi)) with u = 1/13, lambda = 7/9, is
    # 0.388 s at T = 20 s: it needs 2 steps of the grid
    first = 20 * (1 / 13 - 7 / 9 * np.sin(2 * np.pi / 13) / (2 * np.pi))
    np.testing.assert_allclose(np.diff(family.knot_times(Task.paper(steps=200))).min(), first,
                               rtol=1e-12)
    with pytest.raises(ValueError, match="under 2 steps"):
        family.knot_times(Task.paper(steps=100))


def test_dense_knot_times_crowd_at_the_ends():
    times = dense_knot_times(20.0, 24, 8.0)
    h = np.diff(times)
    assert times[0] == 0 and times[-1] == pytest.approx(20.0)
    np.testing.assert_allclose(h, h[::-1], rtol=1e-9)                  # symmetric
    assert np.all(np.diff(h[:13]) > 0)                                # growing to the middle
    assert h[12] / h[0] == pytest.approx(8.0, rel=0.05)


@pytest.mark.parametrize("family", FAMILIES, ids=family_id)
def test_a_genome_is_the_same_motion_on_any_grid(family, task):
    """Decoding ignores the task's grid: trajectories on a refined task are the same motion."""
    genomes = random_genomes(family, task, 3, seed=9, spread=0.3)
    coarse = family.trajectories(genomes, task)
    fine = family.trajectories(genomes, task.refined(10))
    np.testing.assert_allclose(fine[:, ::10], coarse, rtol=0, atol=1e-12)


@pytest.mark.parametrize("family", FAMILIES, ids=family_id)
def test_works_and_peaks_scale_as_duration_squared(family):
    """The same normalised genome on a task 5 times shorter: W and peaks 25 times larger."""
    slow = Task.paper(steps=2000)
    fast = Task(slow.start, slow.end, duration=4.0, steps=2000)
    unit = np.random.default_rng(5).uniform(0.4, 0.6, size=(4, family.n_genes(3)))
    lo_s, hi_s = family.bounds(slow)
    lo_f, hi_f = family.bounds(fast)
    a = family.evaluate(lo_s + unit * (hi_s - lo_s), slow, ROBOT)
    b = family.evaluate(lo_f + unit * (hi_f - lo_f), fast, ROBOT)
    np.testing.assert_allclose(b.work, 25 * a.work, rtol=1e-10)
    np.testing.assert_allclose(b.peak_torque, 25 * a.peak_torque, rtol=1e-10)


def test_via_spline_decode_is_the_genome(task):
    family = ViaSpline(via_points=3)
    genome = random_genomes(family, task, 1, seed=6, spread=0.5)[0]
    genome[9:15] = np.repeat([1.5, 2.5], 3)          # all joints: ramps of 1.5 s and 2.5 s
    genome[15:] = np.tile(np.repeat([2.0, 0.0], 3), 2)  # ramp shapes (alpha, beta) = (2, 0)
    p = family.decode(genome, task)
    np.testing.assert_array_equal(p["via_angles"][0], genome[:9].reshape(3, 3))
    np.testing.assert_array_equal(p["accel_duration"][0], [1.5] * 3)
    np.testing.assert_array_equal(p["decel_duration"][0], [2.5] * 3)
    np.testing.assert_array_equal(p["accel_shape"][0], [[2.0, 0.0]] * 3)
    # ramp area 1/2 + (2 - 0)/12 = 2/3, so the cruise speed is 1 / (T - (1.5 + 2.5) / 3)
    np.testing.assert_allclose(p["cruise_speed"], 1 / (task.duration - 4 / 3))
    # while cruising, the path parameter u_k is reached at 1.5 - 1.5 * 2/3 + u_k / v
    times = 0.5 + family.via_parameters() / p["cruise_speed"][0, 0]
    q = family.states(genome[None], times, task)[0][0]
    np.testing.assert_allclose(q, p["via_angles"][0], atol=1e-12)


def test_dense_decode_is_the_genome(task, other_task):
    family = DenseSpline(knots=10)
    for tk in (task, other_task):
        genomes = random_genomes(family, tk, 3, seed=7, spread=0.3)
        p = family.decode(genomes, tk)
        times = p["knot_times"]
        q, qd, qdd = family.states(genomes, times, tk)
        np.testing.assert_allclose(qdd, p["knot_accelerations"], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(qd, p["knot_velocities"], atol=1e-12)
        np.testing.assert_allclose(q, p["knot_angles"], atol=1e-12)
        # the correction is alpha + beta t, the same at every knot
        change = p["knot_accelerations"] - genomes.reshape(3, -1, 3)
        alpha, beta = p["correction"][:, 0], p["correction"][:, 1]
        np.testing.assert_allclose(change, alpha[:, None] + beta[:, None] * times[None, :, None],
                                   rtol=1e-10, atol=1e-15)
        # a genome that already ends at rest at the end posture is decoded unchanged
        start = family.initial_genome(tk)
        np.testing.assert_allclose(family.decode(start, tk)["knot_accelerations"][0].ravel(),
                                   start, rtol=1e-9, atol=1e-12)


def test_acceleration_basis_with_jumps_integrates_a_bang_bang_push():
    """Accelerations +1 then -1 (a jump at t = 1) and a ramp from 2 to 0 on a third interval:
    the angle and velocity by hand, piece by piece."""
    knots = np.array([0.0, 1.0, 2.0, 3.0])
    accel = np.array([1.0, 1.0, -1.0, -1.0, 2.0, 0.0])      # (start, end) of each interval
    x = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    b0, b1, b2 = acceleration_basis(knots, x, jumps=True)
    assert b0.shape == (7, 6)
    np.testing.assert_allclose(b2 @ accel, [1, 1, -1, -1, 2, 1, 0], atol=1e-14)
    # qd: t on [0, 1]; 1 - s on [1, 2], s = t - 1; 2 s - s^2 on [2, 3], s = t - 2
    np.testing.assert_allclose(b1 @ accel, [0, 0.5, 1, 0.5, 0, 0.75, 1.0], atol=1e-14)
    # q: t^2/2; 1/2 + s - s^2/2; 1 + s^2 - s^3/3
    np.testing.assert_allclose(b0 @ accel, [0, 0.125, 0.5, 0.875, 1.0, 1 + 0.25 - 0.125 / 3,
                                            2 - 1 / 3], atol=1e-14)
    # with equal ends at each knot it is the C2 family's basis
    c2 = acceleration_basis(knots, x)
    m = np.array([0.3, -0.2, 0.5, 0.1])
    for with_jumps, without in zip(acceleration_basis(knots, x, jumps=True), c2):
        np.testing.assert_allclose(with_jumps @ np.repeat(m, 2)[1:-1], without @ m, atol=1e-14)


def test_dense_jumps_decode_is_the_genome(task, other_task):
    """Each interval's accelerations are its genes plus alpha + beta t at its own ends: they
    jump at the knots by the genes' difference, and the motion ends at rest."""
    family = DenseSpline(knots=10, jumps=True)
    for tk in (task, other_task):
        genomes = random_genomes(family, tk, 3, seed=7, spread=0.3)
        assert genomes.shape[1] == 2 * 11 * tk.n_joints
        p = family.decode(genomes, tk)
        times, accel = p["knot_times"], p["interval_accelerations"]     # (P, M - 1, 2, J)
        inset = 1e-9 * tk.duration
        at_start = family.states(genomes, times[:-1], tk)[2]
        before_end = family.states(genomes, times[1:] - inset, tk)[2]
        np.testing.assert_allclose(at_start, accel[:, :, 0], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(before_end, accel[:, :, 1], rtol=1e-6, atol=1e-6)
        alpha, beta = p["correction"][:, 0], p["correction"][:, 1]
        ends = np.stack([times[:-1], times[1:]], axis=1)                  # (M - 1, 2)
        np.testing.assert_allclose(
            accel - genomes.reshape(accel.shape),
            alpha[:, None, None] + beta[:, None, None] * ends[None, :, :, None],
            rtol=1e-10, atol=1e-12)
        q, qd, _ = family.states(genomes, np.array([0.0, tk.duration]), tk)
        np.testing.assert_allclose(q[:, 0], np.broadcast_to(tk.start, q[:, 0].shape))
        np.testing.assert_allclose(q[:, 1], np.broadcast_to(tk.end, q[:, 1].shape), atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qd, p["knot_velocities"][:, [0, -1]], atol=1e-12)


def test_dense_jumps_start_is_the_c2_start(task):
    """The jump family's initial genome is the C2 family's motion, sample for sample."""
    smooth, jumps = DenseSpline(knots=12), DenseSpline(knots=12, jumps=True)
    for start in ({}, {"smooth": True}):
        np.testing.assert_allclose(
            jumps.trajectories(jumps.initial_genome(task, **start)[None], task),
            smooth.trajectories(smooth.initial_genome(task, **start)[None], task), atol=1e-12)


@pytest.mark.parametrize("family", FAMILIES, ids=family_id)
def test_initial_genome_is_the_straight_line_or_the_given_path(family, task):
    genome = family.initial_genome(task)
    low, high = family.bounds(task)
    assert genome.shape == low.shape and np.all((low <= genome) & (genome <= high))
    q = family.trajectories(genome[None], task)[0]
    fraction = (q - task.start) / task.displacement                     # the same for all joints
    np.testing.assert_allclose(fraction, np.broadcast_to(fraction[:, :1], fraction.shape),
                               atol=1e-9)
    # a path that bends joint 3 by up to 0.3 rad
    u = np.linspace(0, 1, 201)
    path = np.asarray(task.start) + u[:, None] * task.displacement
    path[:, 2] += 0.3 * np.sin(np.pi * u)
    bent = family.trajectories(family.initial_genome(task, path)[None], task)[0]
    line = np.asarray(task.start) + fraction[:, :1] * task.displacement
    assert np.abs(bent - line)[:, 2].max() == pytest.approx(0.3, abs=0.02)


@pytest.mark.parametrize("family", FAMILIES, ids=family_id)
def test_own_quadrature_agrees_with_a_fine_grid(family):
    """Near the initial genome (smooth motions) the family's rule is the fine grid's W."""
    task = Task.paper(steps=2000)
    low, high = family.bounds(task)
    start = family.initial_genome(task)
    noise = np.random.default_rng(8).normal(0, 0.002, size=(8, low.size)) * (high - low)
    genomes = np.clip(start + noise, low, high)
    own = family.evaluate(genomes, task, ROBOT)
    fine = evaluate_on_grid(family, genomes, task, ROBOT, factor=10)
    np.testing.assert_allclose(own.total_work, fine.total_work, rtol=2e-3)
    np.testing.assert_allclose(own.max_peak_torque, fine.max_peak_torque, rtol=1e-2)


def test_via_crossings_are_where_joints_pass_the_via_points(task):
    family = ViaSpline(via_points=3)
    genomes = random_genomes(family, task, 4, seed=10, spread=0.5)
    p = family.decode(genomes, task)
    crossings = family.knot_crossings(genomes, task)                       # (P, K J)
    s = time_law(crossings, task.duration, p["accel_duration"], p["decel_duration"],
                 p["accel_shape"], p["decel_shape"])[0]                   # (P, K J, J)
    at_own_joint = s.reshape(4, 3, 3, 3)[:, :, np.arange(3), np.arange(3)]  # (P, K, J)
    expected = np.broadcast_to(family.via_parameters()[None, :, None], (4, 3, 3))
    np.testing.assert_allclose(at_own_joint, expected, atol=1e-3)


def test_peak_sees_a_torque_jump_at_a_ramp_end(task):
    """Ramps ending at full acceleration (beta = 3): the torque jumps there, and the family's
    peak is the one-sided limit (what a 100x finer grid approaches), not the value after."""
    family = ViaSpline(via_points=2)
    genome = family.initial_genome(task)
    genome[6:12] = 2.0                                   # ramps of 2 s
    genome[12:] = np.tile(np.repeat([0.0, 3.0], 3), 2)   # alpha = 0, beta = 3
    own = family.evaluate(genome[None], task, ROBOT).max_peak_torque[0]
    fine = evaluate_on_grid(family, genome[None], task, ROBOT, factor=100).max_peak_torque[0]
    assert own == pytest.approx(fine, rel=1e-3)
    assert own >= fine * (1 - 1e-6)


def test_a_push_shorter_than_a_step_fools_the_grid_but_not_the_quadrature():
    """Ramps of 0.3 time steps: the paper's grid evaluator scores the motion below the floor
    2 max K (which every motion's work must reach); the family's quadrature does not, and
    agrees with the forward differences on a grid 10 times finer, which resolve the ramp."""
    task = Task.paper(steps=200)
    family = ViaSpline(via_points=2)
    genome = family.initial_genome(task)
    genome[6:12] = 0.3 * task.dt                      # every ramp 0.3 steps long
    genomes = genome[None]
    q, qd, _ = family.states(genomes, task.refined(100).times, task)
    floor = 2 * kinetic_energy(q, qd).max()
    coarse = evaluate(family.trajectories(genomes, task), task.dt, ROBOT).total_work[0]
    fine = task.refined(10)
    fine_fd = evaluate(family.trajectories(genomes, fine), fine.dt, ROBOT).total_work[0]
    own = family.evaluate(genomes, task, ROBOT).total_work[0]
    assert coarse < 0.9 * floor
    assert own > floor and fine_fd > floor
    assert own == pytest.approx(fine_fd, rel=0.02)


def test_the_dense_smooth_start_is_the_quintic_law_on_the_straight_line(task):
    """With ``smooth`` the dense family's start passes through the quintic rest-to-rest law
    u = 10 tau^3 - 15 tau^4 + 6 tau^5 at its knots, on the straight line, with no end correction
    (it ends at rest at the end posture); its peak acceleration is near the law's own
    10 sqrt(3) / 3 D / T^2 (5.77), a quarter of the trapezoid start's."""
    family = DenseSpline()
    genome = family.initial_genome(task, smooth=True)
    decoded = family.decode(genome, task)
    tau = decoded["knot_times"] / task.duration
    law = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    np.testing.assert_allclose(decoded["knot_angles"][0],
                               task.start + law[:, None] * task.displacement, atol=1e-12)
    np.testing.assert_allclose(decoded["knot_accelerations"][0].ravel(), genome, rtol=1e-9,
                               atol=1e-12)
    times = np.linspace(0.0, task.duration, 4001)
    scale = np.abs(task.displacement) / task.duration**2
    smooth = np.abs(family.states(genome[None], times, task)[2][0]).max(axis=0) / scale
    trapezoid = np.abs(family.states(family.initial_genome(task)[None], times, task)[2][0]
                       ).max(axis=0) / scale
    np.testing.assert_allclose(smooth, 10 * np.sqrt(3) / 3, rtol=0.05)
    assert np.all(trapezoid > 3 * smooth)


@pytest.mark.parametrize("jumps", [False, True])
def test_the_dense_local_directions_are_rest_to_rest_bumps_that_span_the_family(other_task,
                                                                                jumps):
    """Each local direction of the dense family moves one joint only, over at most four knot
    intervals (two with jumps), at rest at both ends (the end correction leaves it alone: the
    motion of the genes plus a direction is the motion plus the direction's own); together,
    M - 2 per joint (2 (M - 2) with jumps), they span every motion's change (the genes less
    the 2 corrected directions a joint)."""
    family = DenseSpline(knots=10, jumps=jumps)
    tk = other_task
    directions = family.local_directions(tk)
    times = family.knot_times(tk)
    n_joints, n_knots = tk.n_joints, times.size
    per_knot, width = (2, 2) if jumps else (1, 4)
    assert directions.shape == (family.genes_per_joint() * n_joints,
                                per_knot * (n_knots - 2) * n_joints)
    start = random_genomes(family, tk, 1, seed=3, spread=0.3)[0]
    base = family.states(start[None], tk.times, tk)[0][0]
    for column in range(directions.shape[1]):
        bump = family.states((start + directions[:, column])[None], tk.times, tk)[0][0] - base
        joint, k = column % n_joints, column // (n_joints * per_knot)
        others = np.delete(bump, joint, axis=1)
        np.testing.assert_allclose(others, 0.0, atol=1e-12)
        moving = tk.times[np.abs(bump[:, joint]) > 1e-12]
        first = k if jumps else max(k - 1, 0)
        assert moving.min() >= times[first] - 1e-9
        assert moving.max() <= times[min(first + width, n_knots - 1)] + 1e-9
        assert np.abs(bump[:, joint]).max() > 1e-6
        np.testing.assert_allclose(bump[[0, -1]], 0.0, atol=1e-12)
    # the span: every genome change's motion is some combination of the bumps
    change = random_genomes(family, tk, 1, seed=4, spread=0.3)[0] - start
    moved = family.states((start + change)[None], tk.times, tk)[0][0] - base
    bumps = np.stack([family.states((start + directions[:, c])[None], tk.times, tk)[0][0]
                      - base for c in range(directions.shape[1])], axis=-1)     # (N, J, K)
    amounts = np.linalg.lstsq(bumps.reshape(-1, bumps.shape[-1]), moved.ravel(), rcond=None)[0]
    np.testing.assert_allclose(bumps @ amounts, moved, atol=1e-9)
    assert np.linalg.matrix_rank(bumps.reshape(-1, bumps.shape[-1])) == directions.shape[1]
