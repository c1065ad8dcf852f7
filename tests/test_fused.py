"""The fused numba evaluator: same objectives as the numpy reference, and a pure function."""
from __future__ import annotations

import json
import multiprocessing
import subprocess
import sys

import numpy as np
import pytest

from search.runs import bench
from search.trajectories import techniques
from search.trajectories.via_points import MultiSegment
from search.dynamics import closed_form_kernels as fused
from search.dynamics.inverse import evaluate_numpy
from search.dynamics.paper import BEST_BILINEAR_MIDPOINT_DEG, BLEND_DURATION
from search.problem.pareto import non_dominated_2d
from search.problem.problem import Problem
from search.dynamics.arm import Arm
from search.dynamics.task import Task

pytestmark = pytest.mark.skipif(not fused.numba_available(), reason="numba is not installed")

RTOL = 1e-12
TASK = Task.paper(steps=2000)
ROBOT = Arm.paper()


def random_multisegment(n_traj: int, seed: int, task: Task = TASK) -> np.ndarray:
    """Multi-segment trajectories with random via points, blends and segment durations."""
    family = MultiSegment(via_points=3, blend_bounds=(0.1, 3.0),
                                   segment_weight_bounds=(0.2, 2.0))
    low, high = family.bounds(task.n_joints)
    genomes = np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))
    return family.trajectories(genomes, task)


def paper_techniques(task: Task = TASK) -> np.ndarray:
    """The paper's four techniques, a+a-, cos_var, linear and bilinear, shape (4, N + 1, 3)."""
    return np.concatenate([
        techniques.accel_decel(task),
        techniques.cos_var(task),
        techniques.linear(task, BLEND_DURATION),
        techniques.bilinear(task, np.radians(BEST_BILINEAR_MIDPOINT_DEG), BLEND_DURATION),
    ])


def assert_agrees(q: np.ndarray, dt: float, robot: Arm = ROBOT) -> None:
    expected = evaluate_numpy(q, dt, robot)
    got = fused.evaluate_fused(q, dt, robot)
    np.testing.assert_allclose(got.work, expected.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(got.peak_torque, expected.peak_torque, rtol=RTOL, atol=0)


def test_agrees_with_numpy_on_random_multisegment():
    """Work and peaks equal the numpy reference's to 1e-12 relative on realistic trajectories."""
    assert_agrees(random_multisegment(37, seed=1), TASK.dt)


def test_agrees_with_numpy_on_paper_techniques():
    """The four Table 1 techniques give the numpy path's objectives, to 1e-12 relative."""
    assert_agrees(paper_techniques(), TASK.dt)


def test_agrees_with_numpy_on_another_robot_and_grid():
    """Nothing is specific to the paper's arm or its 2000-step grid."""
    robot = Arm(masses=(1.3, 0.7, 0.2), lengths=(0.5, 0.35, 0.1))
    task = Task.paper(steps=157)
    assert_agrees(random_multisegment(5, seed=2, task=task), task.dt, robot)


def test_agrees_with_numpy_on_raw_random_angles():
    """Arbitrary angles (large, rough, every quadrant) still agree: nothing assumes smoothness."""
    q = np.random.default_rng(3).uniform(-40.0, 40.0, size=(6, 300, 3))
    assert_agrees(q, 0.05)


def test_input_is_never_written_and_read_only_input_works():
    """A read-only batch is accepted and left untouched, flags included (joblib memmaps)."""
    q = random_multisegment(4, seed=4)
    copy = q.copy()
    q.setflags(write=False)
    result = fused.evaluate_fused(q, TASK.dt, ROBOT)
    assert not q.flags.writeable
    np.testing.assert_array_equal(q, copy)
    np.testing.assert_array_equal(result.work, fused.evaluate_fused(copy, TASK.dt, ROBOT).work)


def test_non_contiguous_input():
    """A strided view (every other trajectory, Fortran order) gives the same numbers."""
    q = random_multisegment(6, seed=5)
    strided = np.asfortranarray(q)[::2]
    expected = fused.evaluate_fused(np.ascontiguousarray(strided), TASK.dt, ROBOT)
    got = fused.evaluate_fused(strided, TASK.dt, ROBOT)
    np.testing.assert_array_equal(got.work, expected.work)
    np.testing.assert_array_equal(got.peak_torque, expected.peak_torque)


def test_batch_of_one_and_odd_batches():
    """P = 1 (3-d or 2-d input) and odd P, where the last trajectory has no partner, are exact."""
    q = random_multisegment(3, seed=6)
    batch = fused.evaluate_fused(q, TASK.dt, ROBOT)
    for p in range(3):
        for single in (q[p:p + 1], q[p]):
            one = fused.evaluate_fused(single, TASK.dt, ROBOT)
            assert one.work.shape == (1, 3) and one.peak_torque.shape == (1, 3)
            np.testing.assert_array_equal(one.work[0], batch.work[p])
            np.testing.assert_array_equal(one.peak_torque[0], batch.peak_torque[p])


def test_shortest_trajectory():
    """Three samples: one torque sample, as in the numpy path."""
    q = np.array([[[0.1, 0.2, 0.3], [0.15, 0.1, 0.35], [0.3, 0.0, 0.3]]])
    assert_agrees(q, 0.1)


def test_non_finite_rows_stay_in_their_rows():
    """NaN or inf angles give non-finite objectives in their own rows; the others are unchanged."""
    q = random_multisegment(6, seed=7)
    clean = fused.evaluate_fused(q, TASK.dt, ROBOT)
    bad = q.copy()
    bad[1, 500, 0] = np.nan
    bad[3, 0, 1] = np.inf
    bad[4, -1, 2] = -np.inf
    result = fused.evaluate_fused(bad, TASK.dt, ROBOT)
    broken = [1, 3, 4]
    assert list(np.flatnonzero(~result.feasible)) == broken
    assert list(np.flatnonzero(~evaluate_numpy(bad, TASK.dt, ROBOT).feasible)) == broken
    assert np.isnan(result.peak_torque[1]).any()  # a NaN torque makes the peak NaN, as np.max
    keep = [0, 2, 5]
    np.testing.assert_array_equal(result.work[keep], clean.work[keep])
    np.testing.assert_array_equal(result.peak_torque[keep], clean.peak_torque[keep])


def test_thread_count_does_not_change_results_and_is_restored():
    """threads=1 (the serial kernel) and the default (the thread pool) give bit-identical
    results; numba's thread setting is put back."""
    numba = pytest.importorskip("numba")
    q = random_multisegment(9, seed=8)
    before = numba.get_num_threads()
    one = fused.evaluate_fused(q, TASK.dt, ROBOT, threads=1)
    assert numba.get_num_threads() == before
    default = fused.evaluate_fused(q, TASK.dt, ROBOT)
    np.testing.assert_array_equal(one.work, default.work)
    np.testing.assert_array_equal(one.peak_torque, default.peak_torque)
    with pytest.raises(ValueError, match="threads"):
        fused.evaluate_fused(q, TASK.dt, ROBOT, threads=0)
    assert numba.get_num_threads() == before


def _work_in_child(q: np.ndarray) -> np.ndarray:
    return fused.evaluate_fused(q, TASK.dt, ROBOT).work


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_forked_child_of_a_parallel_parent_evaluates():
    """After the parent ran the thread pool, a fork-based pool's workers still evaluate (serially,
    same bits) instead of being killed by the OpenMP runtime and hanging the pool."""
    q = random_multisegment(4, seed=10)
    parent = fused.evaluate_fused(q, TASK.dt, ROBOT)  # starts the thread pool here
    with multiprocessing.get_context("fork").Pool(2) as pool:
        children = pool.map_async(_work_in_child, [q, q]).get(timeout=60)
    for work in children:
        np.testing.assert_array_equal(work, parent.work)


def test_bad_shapes_and_robots_are_refused():
    """The same refusals as the numpy path."""
    with pytest.raises(ValueError, match="shape"):
        fused.evaluate_fused(np.zeros((2, 2, 3)), 0.01, ROBOT)
    with pytest.raises(ValueError, match="3 joints"):
        fused.evaluate_fused(np.zeros((2, 10, 2)), 0.01, ROBOT)
    with pytest.raises(ValueError, match="3 joints"):
        fused.evaluate_fused(np.zeros((2, 10, 3)), 0.01, Arm((1.0, 1.0), (1.0, 1.0)))


def ulps(got: np.ndarray, expected: np.ndarray) -> np.ndarray:
    return np.abs(got - expected) / np.spacing(np.abs(expected))


def test_kernel_sincos_is_within_one_ulp_of_libm():
    """The kernel's inlined sin/cos: within 1 ulp of libm, and libm's NaN/inf/large-x behaviour."""
    rng = np.random.default_rng(9)
    half_pi_multiples = np.arange(-3000, 3000) * (np.pi / 2)
    x = np.concatenate([
        rng.uniform(-4.0, 4.0, 200_000), rng.uniform(-4e5, 4e5, 50_000),
        half_pi_multiples, np.nextafter(half_pi_multiples, np.inf),
        np.nextafter(half_pi_multiples, -np.inf), [np.pi / 4, np.nextafter(np.pi / 4, 1.0)],
    ])
    s, c = fused._sincos_array(x)
    assert ulps(s, np.sin(x)).max() <= 1.0
    assert ulps(c, np.cos(x)).max() <= 1.0
    special = np.array([0.0, -0.0, 5e-324, 1e-300, 4e5, 1e6, 1e300, np.inf, -np.inf, np.nan])
    s, c = fused._sincos_array(special)
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(s, np.sin(special))
        np.testing.assert_array_equal(c, np.cos(special))
    assert np.signbit(s[1])


#: Python source that makes numba unimportable in a fresh interpreter.
BLOCK_NUMBA = (
    "import sys\n"
    "class Block:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name == 'numba' or name.startswith('numba.'):\n"
    "            raise ImportError('blocked')\n"
    "sys.meta_path.insert(0, Block())\n"
)


def test_module_imports_without_numba():
    """With numba unimportable, search.dynamics.closed_form_kernels imports; evaluate_fused explains what is missing."""
    code = (
        BLOCK_NUMBA +
        "import numpy as np\n"
        "from search.dynamics import closed_form_kernels as fused\n"
        "assert not fused.numba_available()\n"
        "try:\n"
        "    fused.evaluate_fused(np.zeros((1, 5, 3)), 0.1, None)\n"
        "except ImportError as error:\n"
        "    assert 'numba' in str(error) and 'evaluate_numpy' in str(error)\n"
        "else:\n"
        "    raise AssertionError('no ImportError')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_benchmark_runs_and_formats():
    """A tiny benchmark: every path timed, ratios present, the table names the machine."""
    result = bench.run_benchmark(sizes=(3,), samples=41, repeats=1)
    row = result["rows"][0]
    assert row["samples"] == 3 * 41 and row["max_rel_diff"] < RTOL
    assert {"numpy_samples_per_s", "fused_1_samples_per_s", "fused_all_samples_per_s",
            "fused_1_over_numpy", "all_over_1", "knots_1_samples_per_s",
            "knots_all_samples_per_s", "knots_1_over_generate_fused_1"} <= row.keys()
    assert row["knots_equal_fused"] and row["knots_max_rel_diff"] < RTOL
    (ga,) = result["ga"]  # a coarse grid: the GA config's shortest blend is raised to 10 steps
    assert ga["P"] == 3 and ga["evaluated"] >= 1
    for timing in (ga["one_core"], ga["all_cores"]):
        assert timing["step_s"] > 0 and 0 < timing["evaluate_share"] < 1
    assert {"evaluate", "clone", "select", "mate", "mutate",
            "archive_and_bookkeeping", "other"} == ga["breakdown_s"].keys()
    assert result["extra_timings"] == {}
    result["extra_timings"]["ga_generation"] = 0.5
    table = bench.format_table(result)
    assert result["machine"]["cpu"] in table and "ga_generation" in table
    assert "GA generation" in table and "archive_and_bookkeeping" in table
    json.dumps(result)  # serialisable
    with pytest.raises(ValueError, match="samples"):
        bench.run_benchmark(sizes=(3,), samples=3)


# -- the knots kernel: blended paths generated inside the kernel

SEARCHED = MultiSegment(via_points=3, blend_bounds=(0.1, 10.0),
                                 segment_weight_bounds=(0.2, 1.0))
BILINEAR = MultiSegment(via_points=1, via_bounds=(0.0, 1.0), blend_duration=0.64,
                                 name="bilinear")


def random_genomes(family: MultiSegment, n_traj: int, seed: int) -> np.ndarray:
    low, high = family.bounds(TASK.n_joints)
    return np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))


def same_bits(got: np.ndarray, expected: np.ndarray) -> bool:
    """Equal bit patterns: the sign of zero and NaN payloads included."""
    return (got.shape == expected.shape
            and np.array_equal(got.view(np.uint64), expected.view(np.uint64)))


def random_knots(n_traj: int, n_knots: int, seed: int, duration: float = 20.0):
    """Arbitrary blended-path knots: uneven times, blends wider than segments, zero angles."""
    rng = np.random.default_rng(seed)
    blend = rng.uniform(0.05, duration / 2, n_traj)
    inner = np.sort(rng.uniform(0.0, 1.0, (n_traj, n_knots)), axis=1)
    inner[:, 0], inner[:, -1] = 0.0, 1.0
    times = 0.5 * blend[:, None] + inner * (duration - blend[:, None])
    values = rng.uniform(-3.0, 3.0, (n_traj, n_knots, 3))
    values[0] = 0.0
    values[1, :, 0] = -0.0  # a joint held at -0.0: every term added to it must be kept
    return times, values, blend


@pytest.mark.parametrize("family", [SEARCHED, BILINEAR, MultiSegment(via_points=0)],
                         ids=["3-via-searched", "bilinear", "linear"])
@pytest.mark.parametrize("refine", [1, 10])
def test_kernel_generates_numpys_blended_paths_bit_for_bit(family, refine):
    """The kernel's sample generator gives techniques.blended_path's q, every bit."""
    task = TASK if refine == 1 else TASK.refined(refine)
    arrays = family.knots(random_genomes(family, 9 if refine == 1 else 3, seed=20), task)
    expected = techniques.blended_path(task.times, *arrays)
    assert same_bits(fused.blended_path(task.times, *arrays), expected)


def test_kernel_generates_arbitrary_knots_bit_for_bit():
    """Uneven knots, blends longer than segments, other grids, -0.0 angles: still every bit."""
    for n_knots, steps, seed in ((2, 2000, 21), (5, 157, 22), (8, 999, 23)):
        t = np.linspace(0.0, 20.0, steps + 1)
        arrays = random_knots(12, n_knots, seed)
        assert same_bits(fused.blended_path(t, *arrays), techniques.blended_path(t, *arrays))


def test_evaluate_knots_equals_fused_evaluation_of_generated_paths():
    """evaluate_knots == evaluate_fused(blended_path(...)), bit for bit, whatever the threads."""
    arrays = SEARCHED.knots(random_genomes(SEARCHED, 23, seed=24), TASK)
    stored = fused.evaluate_fused(techniques.blended_path(TASK.times, *arrays), TASK.dt, ROBOT)
    for threads in (None, 1):
        got = fused.evaluate_knots(*arrays, TASK.times, TASK.dt, ROBOT, threads=threads)
        np.testing.assert_array_equal(got.work, stored.work)
        np.testing.assert_array_equal(got.peak_torque, stored.peak_torque)
    q = techniques.blended_path(TASK.times, *arrays)
    expected = evaluate_numpy(q, TASK.dt, ROBOT)
    np.testing.assert_allclose(got.work, expected.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(got.peak_torque, expected.peak_torque, rtol=RTOL, atol=0)


def test_evaluate_knots_odd_batches_and_batch_of_one():
    """Odd P (the last one walked with itself) and P = 1 give the batch's rows exactly."""
    arrays = SEARCHED.knots(random_genomes(SEARCHED, 5, seed=25), TASK)
    batch = fused.evaluate_knots(*arrays, TASK.times, TASK.dt, ROBOT)
    for p in range(5):
        one = fused.evaluate_knots(*(a[p:p + 1] for a in arrays), TASK.times, TASK.dt, ROBOT)
        np.testing.assert_array_equal(one.work[0], batch.work[p])
        np.testing.assert_array_equal(one.peak_torque[0], batch.peak_torque[p])
    empty = fused.evaluate_knots(*(a[:0] for a in arrays), TASK.times, TASK.dt, ROBOT)
    assert empty.work.shape == (0, 3) and empty.peak_torque.shape == (0, 3)


def bad_genomes() -> tuple[np.ndarray, list[int]]:
    """Genomes of SEARCHED: clean ones, non-finite ones, and finite but degenerate ones."""
    genomes = random_genomes(SEARCHED, 10, seed=26)
    blend, weights = 9, slice(10, 14)
    genomes[1, 0] = np.nan          # a via gene
    genomes[2, 4] = np.inf
    genomes[3, blend] = np.nan
    genomes[4, blend] = np.inf
    genomes[5, blend] = 0.0         # zero blend: 0 / 0 in every fraction
    genomes[6, 11] = np.nan         # a segment weight
    genomes[7, weights] = [0.5, 0.0, 0.5, 0.5]   # a zero-length segment: a == b
    genomes[8, weights] = [0.5, -0.2, 0.9, 0.5]  # finite, but knots out of order
    return genomes, [0, 9]


def test_non_finite_and_degenerate_knots_match_numpy_in_their_rows_only():
    """Bad rows take numpy's operations (no shortcut): the same q bits, NaN where numpy's is,
    and the same objectives, NaN and inf included; the clean rows are untouched."""
    genomes, clean_rows = bad_genomes()
    with np.errstate(all="ignore"):
        arrays = SEARCHED.knots(genomes, TASK)
        expected_q = techniques.blended_path(TASK.times, *arrays)
        expected = fused.evaluate_fused(expected_q, TASK.dt, ROBOT)
    assert same_bits(fused.blended_path(TASK.times, *arrays), expected_q)
    got = fused.evaluate_knots(*arrays, TASK.times, TASK.dt, ROBOT)
    np.testing.assert_array_equal(got.work, expected.work)
    np.testing.assert_array_equal(got.peak_torque, expected.peak_torque)
    assert list(np.flatnonzero(got.feasible)) == [0, 8, 9]  # out-of-order knots are finite
    alone = fused.evaluate_knots(*(a[clean_rows] for a in arrays), TASK.times, TASK.dt, ROBOT)
    np.testing.assert_array_equal(got.work[clean_rows], alone.work)


def _knots_work_in_child(arrays) -> np.ndarray:
    return fused.evaluate_knots(*arrays, TASK.times, TASK.dt, ROBOT).work


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_evaluate_knots_in_forked_child_of_a_parallel_parent():
    """As evaluate_fused: a fork-based pool's workers evaluate (serially) after the parent used
    the thread pool, with the same bits."""
    arrays = SEARCHED.knots(random_genomes(SEARCHED, 4, seed=27), TASK)
    parent = fused.evaluate_knots(*arrays, TASK.times, TASK.dt, ROBOT)
    with multiprocessing.get_context("fork").Pool(2) as pool:
        children = pool.map_async(_knots_work_in_child, [arrays, arrays]).get(timeout=60)
    for work in children:
        np.testing.assert_array_equal(work, parent.work)


def test_evaluate_knots_refuses_bad_input():
    times, values, blend = random_knots(2, 3, seed=28)
    with pytest.raises(ValueError, match="knot_times"):
        fused.evaluate_knots(times, values[:, :2], blend, TASK.times, TASK.dt, ROBOT)
    with pytest.raises(ValueError, match="knot_times"):
        fused.evaluate_knots(times, values, blend[:1], TASK.times, TASK.dt, ROBOT)
    with pytest.raises(ValueError, match="times"):
        fused.evaluate_knots(times, values, blend, TASK.times[:2], TASK.dt, ROBOT)
    with pytest.raises(ValueError, match="3 joints"):
        fused.evaluate_knots(times, values[..., :2], blend, TASK.times, TASK.dt, ROBOT)
    with pytest.raises(ValueError, match="threads"):
        fused.evaluate_knots(times, values, blend, TASK.times, TASK.dt, ROBOT, threads=0)


# -- Problem.evaluate: the knots kernel, bit for bit the numpy-generation path

@pytest.mark.parametrize("family", [SEARCHED, BILINEAR], ids=["3-via-searched", "bilinear"])
@pytest.mark.parametrize("refine", [1, 10])
def test_problem_evaluate_equals_the_numpy_generation_path(family, refine, monkeypatch):
    """Problem.evaluate (knots kernel, no stored angles) gives the objectives of the numpy
    generation path bit for bit, and numpy's reference evaluation to 1e-12."""
    problem = Problem(robot=ROBOT, task=TASK, family=family, torque_limit=(200.0, 100.0, 20.0))
    genomes = random_genomes(family, 24 if refine == 1 else 4, seed=29)
    task = TASK if refine == 1 else TASK.refined(refine)
    generated = problem._generated(genomes, task)[0]
    reference = evaluate_numpy(family.trajectories(genomes, task), task.dt, ROBOT)

    def no_angles(*args, **kwargs):
        raise AssertionError("Problem.evaluate generated (P, N + 1, J) angles")
    monkeypatch.setattr("search.trajectories.via_points.blended_path", no_angles)
    got = problem.evaluate(genomes, refine=refine)
    np.testing.assert_array_equal(got.evaluation.work, generated.work)
    np.testing.assert_array_equal(got.evaluation.peak_torque, generated.peak_torque)
    np.testing.assert_allclose(got.evaluation.work, reference.work, rtol=RTOL, atol=0)
    np.testing.assert_allclose(got.evaluation.peak_torque, reference.peak_torque, rtol=RTOL,
                               atol=0)
    assert got.violation.shape == (genomes.shape[0],) and np.isfinite(got.violation).all()


def test_problem_evaluate_bad_genomes_are_infeasible_in_their_rows_only():
    """Non-finite and degenerate genomes: infeasible (an infinite violation) where the numpy
    generation path says so, the other rows exact."""
    problem = Problem(robot=ROBOT, task=TASK, family=SEARCHED)
    genomes, clean_rows = bad_genomes()
    got = problem.evaluate(genomes)
    with np.errstate(all="ignore"):
        generated = problem._generated(genomes, TASK)[0]
    np.testing.assert_array_equal(got.feasible, generated.feasible)
    assert got.feasible[clean_rows].all() and not got.feasible[1:8].any()
    assert np.isinf(got.violation[~got.feasible]).all()
    np.testing.assert_array_equal(got.evaluation.work[got.feasible],
                                  generated.work[got.feasible])


# -- the archive filter (search.problem.pareto.non_dominated_2d, vectorised for the GA generation)

def _sweep_non_dominated_2d(f: np.ndarray) -> np.ndarray:
    """The former Python sweep of non_dominated_2d: the semantics the vectorised one keeps."""
    order = np.lexsort((f[:, 1], f[:, 0]))
    mask = np.zeros(f.shape[0], dtype=bool)
    best_f1, last = np.inf, None
    for index in order:
        point = (f[index, 0], f[index, 1])
        if point[1] < best_f1:
            mask[index], best_f1, last = True, point[1], point
        elif last is not None and point == last:
            mask[index] = True
    return mask


def test_vectorised_archive_filter_equals_the_sweep():
    """Ties, duplicates, -0.0, inf and NaN: the same mask as the former loop, point for point."""
    rng = np.random.default_rng(30)
    for trial in range(600):
        n = int(rng.integers(0, 50))
        f = rng.integers(-2, 3, size=(n, 2)).astype(float)
        if trial % 2:
            special = rng.random((n, 2))
            f[special < 0.1] = np.nan
            f[(special >= 0.1) & (special < 0.2)] = np.inf
            f[(special >= 0.2) & (special < 0.3)] = -np.inf
            f[(special >= 0.3) & (special < 0.4)] = -0.0
        np.testing.assert_array_equal(non_dominated_2d(f), _sweep_non_dominated_2d(f))


def test_problem_evaluate_without_numba_takes_the_numpy_path():
    """With numba unimportable, Problem.evaluate still works (numpy generation and evaluation)
    and agrees with the knots kernel to 1e-12."""
    genomes = random_genomes(SEARCHED, 3, seed=31)
    expected = Problem(robot=ROBOT, task=TASK, family=SEARCHED).evaluate(genomes).evaluation.work
    code = (
        BLOCK_NUMBA +
        "import numpy as np\n"
        "from search.dynamics import closed_form_kernels as fused\n"
        "from search.trajectories.via_points import MultiSegment\n"
        "from search.problem.problem import Problem\n"
        "from search.dynamics.arm import Arm\n"
        "from search.dynamics.task import Task\n"
        "assert not fused.numba_available()\n"
        "family = MultiSegment(via_points=3, blend_bounds=(0.1, 10.0),\n"
        "                               segment_weight_bounds=(0.2, 1.0))\n"
        f"genomes = np.array({genomes.tolist()!r})\n"
        "work = Problem(robot=Arm.paper(), task=Task.paper(), family=family)"
        ".evaluate(genomes).evaluation.work\n"
        "print(repr(work.tolist()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    np.testing.assert_allclose(np.array(eval(out.stdout)), expected, rtol=RTOL, atol=0)


def test_large_evaluation_reports_time_and_memory():
    """`search bench --large` evaluates every genome in one call and reports its peak memory."""
    result = bench.run_large(count=300, samples=201)
    assert result["count"] == 300 and result["samples"] == 201
    assert result["seconds"] > 0 and result["peak_rss_mb"] > 10
