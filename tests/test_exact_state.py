"""Exact-state evaluation compiled: the measures from states (search.dynamics.closed_form_kernels,
search.dynamics.rne_kernels) and the families' one-pass kernels (search.trajectories.dense,
search.trajectories.spline), each against the numpy reference: the family's states at its
quadrature's nodes, then search.dynamics.quadrature.evaluate_states_numpy."""
import numpy as np
import pytest

from search.dynamics import closed_form_kernels, quadrature, rne_kernels
from search.dynamics.arm import Arm
from search.dynamics.quadrature import evaluate_states, evaluate_states_numpy, rule_size
from search.dynamics.task import Task
from search.trajectories import dense, spline
from search.trajectories.dense import DenseSpline, dense_plan
from search.trajectories.spline import ViaSpline, via_plan

pytestmark = pytest.mark.skipif(not closed_form_kernels.numba_available(),
                                reason="numba is not installed")

RTOL = 1e-12

#: (arm, task) pairs: the closed form, and recursive Newton-Euler on 2, 4 (payload) and 6
#: links and on the paper's arm in the vertical plane.
CASES = {
    "paper": (Arm.paper(), Task.paper(steps=400)),
    "two_links": (Arm(lengths=(0.5, 0.4), masses=(2.0, 1.0)),
                  Task(start=(0.2, -0.5), end=(1.0, 0.3), duration=2.0, steps=400)),
    "four_links_payload": (
        Arm(lengths=(0.3, 0.25, 0.2, 0.1), masses=(1.0, 0.8, 0.5, 0.2),
            com_offsets=(0.1, 0.15, -0.02, 0.05), inertias=(0.01, 0.004, 0.002, 0.0005),
            payload_mass=0.3, payload_inertia=1e-3),
        Task(start=(0.1, 0.4, -0.3, 0.8), end=(-0.6, 1.0, 0.2, -0.4), duration=3.0,
             steps=600)),
    "paper_gravity": (Arm(masses=(0.1, 0.1, 0.05), lengths=(0.08, 0.07, 0.03), gravity=9.81),
                      Task.paper(steps=400)),
    "six_links": (Arm(lengths=(0.2,) * 6, masses=(0.3,) * 6, gravity=9.81, payload_mass=0.1),
                  Task(start=(0.0, 0.3, -0.2, 0.5, 0.1, -0.4),
                       end=(0.7, -0.2, 0.4, 0.0, -0.5, 0.3), duration=4.0, steps=800)),
}


def random_genomes(family, task, n, seed=0):
    """Genomes drawn uniformly within the family's bounds on the task."""
    low, high = family.bounds(task)
    return np.random.default_rng(seed).uniform(low, high, size=(n, low.size))


def assert_same(got, reference, rtol=RTOL):
    np.testing.assert_allclose(got.work, reference.work, rtol=rtol, atol=0)
    np.testing.assert_allclose(got.peak_torque, reference.peak_torque, rtol=rtol, atol=0)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("family", [DenseSpline(), ViaSpline()], ids=["dense", "spline"])
def test_compiled_measures_from_states_are_numpys(case, family):
    """Shared weights, per-trajectory weights and a uniform step dt: the kernel (closed form on
    the paper's model, RNE otherwise) gives numpy's work and peaks."""
    arm, task = CASES[case]
    genomes = random_genomes(family, task, 5)
    times, weights = family.quadrature(genomes, task)
    states = family.states(genomes, times, task)
    for w in (weights, np.broadcast_to(weights, times.shape) * 1.0):
        assert_same(evaluate_states(*states, w, arm), evaluate_states_numpy(*states, w, arm))
    grid = family.states(genomes, task.times, task)
    assert_same(evaluate_states(*grid, task.dt, arm), evaluate_states_numpy(*grid, task.dt, arm))


def test_each_kernel_is_the_one_dispatched_and_checks_its_input():
    arm, task = CASES["paper"]
    family = DenseSpline()
    genomes = random_genomes(family, task, 3)
    times, weights = family.quadrature(genomes, task)
    states = family.states(genomes, times, task)
    closed = closed_form_kernels.evaluate_states_fused(*states, weights, arm)
    assert_same(closed, evaluate_states(*states, weights, arm), rtol=0)
    assert_same(rne_kernels.evaluate_states_rne_fused(*states, weights, arm), closed, rtol=1e-13)
    with pytest.raises(ValueError, match="horizontal plane"):
        closed_form_kernels.evaluate_states_fused(*states, weights, CASES["paper_gravity"][0])
    with pytest.raises(ValueError, match="do not fit"):
        evaluate_states(*states, weights[:-1], arm)
    with pytest.raises(ValueError, match="share a shape"):
        evaluate_states(states[0], states[1][:, 1:], states[2], weights, arm)


@pytest.mark.parametrize("jumps", [False, True], ids=["c2", "jumps"])
@pytest.mark.parametrize("case", CASES)
def test_dense_kernel_is_the_numpy_path(case, jumps):
    """One compiled pass per genome (plan, correction, recurrence, local cubics, dynamics,
    measures) against numpy's states at the family's nodes and numpy's measures; with the
    accelerations free to jump at the knots too."""
    arm, task = CASES[case]
    family = DenseSpline(jumps=jumps)
    genomes = random_genomes(family, task, 6, seed=1)
    times, weights = family.quadrature(genomes, task)
    reference = evaluate_states_numpy(*family.states(genomes, times, task), weights, arm)
    assert_same(family.evaluate(genomes, task, arm), reference)
    # the initial genome (a smooth motion) and a narrow box about it too
    smooth = family.initial_genome(task)[None] * np.linspace(0.9, 1.1, 3)[:, None]
    reference = evaluate_states_numpy(*family.states(smooth, times, task), weights, arm)
    assert_same(family.evaluate(smooth, task, arm), reference)


@pytest.mark.parametrize("case", CASES)
def test_via_spline_kernel_is_the_numpy_path(case):
    """Cuts, nodes, time laws, path splines, dynamics and measures in one compiled pass,
    against numpy's quadrature and states and numpy's measures; also with ramps that overlap
    the via crossings and shapes at their bounds."""
    arm, task = CASES[case]
    family = ViaSpline()
    genomes = random_genomes(family, task, 6, seed=4)
    low, high = family.bounds(task)
    genomes[0] = np.where(np.arange(low.size) % 2, low, high)   # genes at their bounds
    times, weights = family.quadrature(genomes, task)
    reference = evaluate_states_numpy(*family.states(genomes, times, task), weights, arm)
    assert_same(family.evaluate(genomes, task, arm), reference)


def test_via_spline_kernel_with_other_settings():
    """A natural path, more pieces, another order: the plan follows the family."""
    arm, task = CASES["two_links"]
    family = ViaSpline(via_points=3, path_ends="natural", quadrature_pieces=9, ramp_pieces=2,
                       quadrature_order=4)
    genomes = random_genomes(family, task, 4, seed=5)
    times, weights = family.quadrature(genomes, task)
    reference = evaluate_states_numpy(*family.states(genomes, times, task), weights, arm)
    assert_same(family.evaluate(genomes, task, arm), reference)
    plan = via_plan(family, task)
    assert plan.rule_nodes.shape == (rule_size(4),) and plan.grid.shape == (10,)
    assert via_plan(ViaSpline(via_points=3, path_ends="natural", quadrature_pieces=9,
                              ramp_pieces=2, quadrature_order=4), task) is plan


def test_dense_kernel_ends_at_rest_at_the_end_posture():
    """The correction is in the kernel: a genome of zeros is the unique cubic-in-time push
    (acceleration alpha + beta t), whose work has a closed form on one joint."""
    arm = Arm(lengths=(1.0,), masses=(3.0,))           # one bar: Gamma = (m l^2 / 3) qdd
    task = Task(start=(0.0,), end=(1.0,), duration=2.0, steps=400)
    family = DenseSpline(knots=5)                       # a knot at T / 2, the kink of |power|
    result = family.evaluate(np.zeros((1, family.n_genes(1))), task, arm)
    # rest to rest over T = 2 by a linear acceleration: q = 3 s^2 - 2 s^3, s = t / T; the
    # power I qdd qd changes sign at t = T / 2 only, so W = 2 * (kinetic energy at T / 2).
    inertia, speed = 1.0, 1.5 / 2.0                     # m l^2 / 3; qd(T/2) = 1.5 / T
    assert result.work[0, 0] == pytest.approx(inertia * speed**2, rel=1e-12)
    assert result.peak_torque[0, 0] == pytest.approx(inertia * 6 / 4, rel=1e-9)  # |qdd(0)|


@pytest.mark.parametrize("family", [DenseSpline(), ViaSpline()], ids=["dense", "spline"])
def test_results_do_not_depend_on_threads(family):
    import numba
    arm, task = CASES["four_links_payload"]
    genomes = random_genomes(family, task, 9, seed=2)
    one = family.evaluate(genomes, task, arm, threads=1)
    for threads in range(2, numba.config.NUMBA_NUM_THREADS + 1):
        every = family.evaluate(genomes, task, arm, threads=threads)
        np.testing.assert_array_equal(every.work, one.work)
        np.testing.assert_array_equal(every.peak_torque, one.peak_torque)
    paper_arm, paper_task = CASES["paper"]
    genomes = random_genomes(family, paper_task, 9, seed=2)
    one = family.evaluate(genomes, paper_task, paper_arm, threads=1)
    every = family.evaluate(genomes, paper_task, paper_arm)
    np.testing.assert_array_equal(every.work, one.work)
    with pytest.raises(ValueError, match="threads"):
        family.evaluate(genomes, paper_task, paper_arm, threads=0)


@pytest.mark.parametrize("family", [DenseSpline(), ViaSpline()], ids=["dense", "spline"])
def test_a_non_finite_genome_spoils_only_its_row(family):
    arm, task = CASES["paper"]
    genomes = random_genomes(family, task, 4)
    genomes[1, 5] = np.nan
    result = family.evaluate(genomes, task, arm)
    assert result.feasible.tolist() == [True, False, True, True]
    clean = family.evaluate(genomes[[0, 2, 3]], task, arm)
    np.testing.assert_array_equal(result.work[[0, 2, 3]], clean.work)


def test_the_plan_is_built_once_per_family_and_task_and_is_read_only():
    arm, task = CASES["paper"]
    family = DenseSpline()
    plan = dense_plan(family, task)
    assert dense_plan(DenseSpline(), Task.paper(steps=400)) is plan   # equal keys, one plan
    assert dense_plan(DenseSpline(knots=12), task) is not plan
    times, weights = family.quadrature(random_genomes(family, task, 2), task)
    np.testing.assert_array_equal(plan.nodes, times)
    np.testing.assert_array_equal(plan.weights, weights)
    np.testing.assert_array_equal(plan.knot_times, family.knot_times(task))
    assert plan.node_interval.tolist() == np.repeat(np.arange(25), rule_size(6)).tolist()
    for array in (plan.knot_times, plan.node_powers, plan.end_inverse, plan.node_interval):
        assert not array.flags.writeable
    decoded = family.decode(random_genomes(family, task, 1), task)
    decoded["knot_times"][0] = -1.0                   # the caller's copy, not the plan's
    assert plan.knot_times[0] == 0.0


@pytest.mark.parametrize("family", [DenseSpline(), ViaSpline()], ids=["dense", "spline"])
def test_kernels_refuse_genomes_and_arms_that_do_not_fit(family):
    arm, task = CASES["paper"]
    genomes = random_genomes(family, task, 2)
    with pytest.raises(ValueError, match="genomes must have shape"):
        family.evaluate(genomes[:, :-1], task, arm)
    with pytest.raises(ValueError, match="joints"):
        family.evaluate(genomes, task, CASES["two_links"][0])


@pytest.mark.parametrize("family", [DenseSpline(), ViaSpline()], ids=["dense", "spline"])
def test_without_numba_the_numpy_path_gives_the_same(monkeypatch, family):
    arm, task = CASES["four_links_payload"]
    genomes = random_genomes(family, task, 4, seed=3)
    compiled = family.evaluate(genomes, task, arm)
    for module in (dense, spline, quadrature):
        monkeypatch.setattr(module, "numba_available", lambda: False)
    assert_same(family.evaluate(genomes, task, arm), compiled)


def test_benchmark_times_the_exact_state_path():
    """`search bench` has the dense family's rows beside the fused kernel's, and the RNE table
    its exact-state rows; every compiled result agrees with numpy."""
    from search.runs import bench
    result = bench.run_benchmark(sizes=(3,), samples=41, repeats=1, ga=False, rne_joints=(2,))
    (row,) = result["rows"]
    assert row["dense_samples"] == 3 * 25 * rule_size(6)      # 25 knot intervals
    for name in ("dense_numpy", "dense_1", "dense_all", "dense_rne_1", "dense_rne_all"):
        assert row[f"{name}_samples_per_s"] == pytest.approx(
            row["dense_samples"] / row[f"{name}_s"])
    assert row["dense_1_over_fused_1"] == pytest.approx(
        row["dense_1_samples_per_s"] / row["fused_1_samples_per_s"])
    assert row["dense_max_rel_diff"] < RTOL and row["dense_rne_max_rel_diff"] < RTOL
    assert row["via_samples"] == 3 * 58 * rule_size(6) and row["via_max_rel_diff"] < RTOL
    assert row["via_1_samples_per_s"] == pytest.approx(row["via_samples"] / row["via_1_s"])
    assert row["via_rne_max_rel_diff"] < RTOL
    assert row["via_rne_1_over_fused_1"] == pytest.approx(
        row["via_rne_1_samples_per_s"] / row["fused_1_samples_per_s"])
    (rne_row, *_) = result["rne"]["rows"]
    assert rne_row["J"] == 2 and rne_row["dense_max_rel_diff"] < RTOL
    assert rne_row["dense_samples_per_s"] == pytest.approx(
        3 * 25 * rule_size(6) / rne_row["dense_s"])
    table = bench.format_table(result)
    assert "Exact states: the dense family" in table and "general arm (RNE" in table
    assert "Exact states on the same arms" in table and "via-spline family" in table
    assert "via-spline family on the general arm" in table


def test_vector_lane_sines_and_cosines_are_within_an_ulp_of_libm():
    """The branch-free sin/cos the exact-state kernels run on vector lanes: 1 ulp of libm on
    small, medium and large angles, and at multiples of pi/4 (where the value is tiny, within
    1e-26 |x| of it: one reduction step), and libm's own beyond its range, for inf and NaN."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-10, 10, 20000), rng.uniform(-9e4, 9e4, 5000),
                        rng.normal(0, 1e-6, 1000), np.arange(-64, 65) * np.pi / 4,
                        [0.0, -0.0, 5e-324, 1e5, -3e7, 1e300, np.inf, -np.inf, np.nan]])
    sines, cosines = np.empty_like(x), np.empty_like(x)
    closed_form_kernels._sincos_rows(x, sines, cosines, x.size)
    with np.errstate(invalid="ignore"):
        for got, expected in ((sines, np.sin(x)), (cosines, np.cos(x))):
            finite = np.isfinite(expected)
            np.testing.assert_array_equal(np.isnan(got), ~finite)
            error = np.abs(got - expected)[finite]
            ulps = error / np.spacing(np.abs(expected[finite]))
            assert np.all((ulps <= 1.0) | (error <= 1e-26 * np.abs(x[finite])))
            assert np.mean(ulps <= 1.0) > 0.998


@pytest.mark.parametrize("case", ["paper", "four_links_payload", "paper_gravity"])
@pytest.mark.parametrize("family", [DenseSpline(), DenseSpline(jumps=True), ViaSpline()],
                         ids=["dense", "dense_jumps", "spline"])
def test_node_values_of_the_compiled_pass_are_numpys(case, family, monkeypatch):
    """Problem.node_values from the families' one compiled pass: the nodes, weights, angles,
    speeds, torques and powers of numpy's path (quadrature, states, inverse.torques); and
    evaluate_with_nodes: evaluate's objectives bit for bit, its work the nodes' weighted
    |power| summed."""
    from search.problem.problem import Problem
    arm, task = CASES[case]
    problem = Problem(robot=arm, task=task, family=family, torque_limit=(0.01,) * arm.n_joints)
    assert_compiled_nodes_are_numpys(problem, random_genomes(family, task, 5, seed=6),
                                     monkeypatch)


def assert_compiled_nodes_are_numpys(problem, genomes, monkeypatch):
    """Problem.node_values and evaluate_with_nodes from the compiled pass (which must be
    taken) against evaluate and numpy's node values (numba hidden from the problem)."""
    from search.problem import problem as problem_module
    assert problem._compiled_nodes(genomes) is not None
    compiled = problem.node_values(genomes)
    both = problem.evaluate_with_nodes(genomes)
    alone = problem.evaluate(genomes)
    np.testing.assert_array_equal(both.evaluation.work, alone.evaluation.work)
    np.testing.assert_array_equal(both.evaluation.peak_torque, alone.evaluation.peak_torque)
    np.testing.assert_array_equal(both.violation, alone.violation)
    for name in ("power", "torque", "angle", "speed", "weights"):
        np.testing.assert_array_equal(getattr(both.nodes, name), getattr(compiled, name))
    np.testing.assert_allclose((np.abs(compiled.power) * compiled.weights[..., None]).sum(1),
                               alone.evaluation.work, rtol=1e-14)
    np.testing.assert_array_equal(np.abs(compiled.torque).max(axis=1),
                                  alone.evaluation.peak_torque)
    monkeypatch.setattr(problem_module, "numba_available", lambda: False)
    reference = problem.node_values(genomes)
    for name in ("power", "torque", "angle", "speed"):
        got, expected = getattr(compiled, name), getattr(reference, name)
        scale = np.abs(expected).max(axis=1, keepdims=True)   # values that cross zero
        assert np.all(np.abs(got - expected) <= RTOL * scale), name
    # A via crossing's cut rounds otherwise: a tiny piece's weight differs by rounding of T.
    np.testing.assert_allclose(compiled.weights, reference.weights, rtol=RTOL,
                               atol=RTOL * reference.weights.max())
    np.testing.assert_array_equal(compiled.torque_limits, reference.torque_limits)
    for name in ("joint_limits", "speed_limits"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(reference, name))


@pytest.mark.parametrize("family", [DenseSpline(), DenseSpline(jumps=True), ViaSpline()],
                         ids=["dense", "dense_jumps", "spline"])
def test_node_values_on_a_spatial_arm_are_numpys(family, monkeypatch):
    """The same on the UR5 (configs/robots/ur5.urdf with gravity and the file's joint, speed
    and effort limits, configs/ur5_front.yaml's task): the families' compiled
    states at their nodes, then the arm's generated kernel keeping its torques, against the
    family's states in numpy and search.dynamics.spatial's recursion; genomes near the smooth
    start (feasible or nearly) and across the bounds (far outside the limits)."""
    pytest.importorskip("pinocchio")
    from search.dynamics.urdf import load_urdf
    from search.problem.problem import Problem
    from spatial_robots import UR5
    arm = load_urdf(UR5, tip_link="tool0")
    task = Task(start=tuple(np.radians([-30, -60, 120, -150, -90, 0])),
                end=tuple(np.radians([80, -90, 100, -100, -90, 45])), duration=3.0, steps=300)
    problem = Problem(robot=arm, task=task, family=family)
    low, high = problem.bounds()
    rng = np.random.default_rng(12)
    start = problem.initial_genome(smooth=True)
    genomes = np.concatenate([start + 1e-3 * (high - low) * rng.standard_normal((3, low.size)),
                              rng.uniform(low, high, size=(3, low.size))])
    assert_compiled_nodes_are_numpys(problem, genomes, monkeypatch)
    violation = problem.evaluate(genomes).violation
    assert np.all(violation[3:] > 0) and np.isfinite(violation).all()


def test_problem_evaluate_hands_its_threads_to_the_family(monkeypatch):
    from search.problem.problem import Problem
    arm, task = CASES["paper"]
    family = DenseSpline()
    seen = []
    evaluate = DenseSpline.evaluate

    def spy(self, genomes, task, robot, threads=None):
        seen.append(threads)
        return evaluate(self, genomes, task, robot, threads=threads)
    monkeypatch.setattr(DenseSpline, "evaluate", spy)
    genomes = random_genomes(family, task, 2)
    Problem(robot=arm, task=task, family=family, threads=1).evaluate(genomes)
    Problem(robot=arm, task=task, family=family).evaluate(genomes)
    assert seen == [1, None]
