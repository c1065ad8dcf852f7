"""The fused numba evaluator: same objectives as the numpy reference, and a pure function."""
from __future__ import annotations

import multiprocessing
import subprocess
import sys

import numpy as np
import pytest

from search import bench, families, fused
from search.dynamics import evaluate_numpy
from search.paper import BEST_BILINEAR_MIDPOINT_DEG, BLEND_DURATION
from search.robot import Robot
from search.task import Task

pytestmark = pytest.mark.skipif(not fused.numba_available(), reason="numba is not installed")

RTOL = 1e-12
TASK = Task.paper(steps=2000)
ROBOT = Robot.paper()


def random_multisegment(n_traj: int, seed: int, task: Task = TASK) -> np.ndarray:
    """Multi-segment trajectories with random via points, blends and segment durations."""
    family = families.MultiSegment(via_points=3, blend_bounds=(0.1, 3.0),
                                   segment_weight_bounds=(0.2, 2.0))
    low, high = family.bounds(task.n_joints)
    genomes = np.random.default_rng(seed).uniform(low, high, size=(n_traj, low.size))
    return family.trajectories(genomes, task)


def paper_techniques(task: Task = TASK) -> np.ndarray:
    """The paper's four techniques, a+a-, cos_var, linear and bilinear, shape (4, N + 1, 3)."""
    return np.concatenate([
        families.accel_decel(task),
        families.cos_var(task),
        families.linear(task, BLEND_DURATION),
        families.bilinear(task, np.radians(BEST_BILINEAR_MIDPOINT_DEG), BLEND_DURATION),
    ])


def assert_agrees(q: np.ndarray, dt: float, robot: Robot = ROBOT) -> None:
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
    robot = Robot(masses=(1.3, 0.7, 0.2), lengths=(0.5, 0.35, 0.1))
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
        fused.evaluate_fused(np.zeros((2, 10, 3)), 0.01, Robot((1.0, 1.0), (1.0, 1.0)))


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
    s, c = fused.sincos(x)
    assert ulps(s, np.sin(x)).max() <= 1.0
    assert ulps(c, np.cos(x)).max() <= 1.0
    special = np.array([0.0, -0.0, 5e-324, 1e-300, 4e5, 1e6, 1e300, np.inf, -np.inf, np.nan])
    s, c = fused.sincos(special)
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(s, np.sin(special))
        np.testing.assert_array_equal(c, np.cos(special))
    assert np.signbit(s[1])


def test_module_imports_without_numba():
    """With numba unimportable, search.fused imports; evaluate_fused explains what is missing."""
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'numba' or name.startswith('numba.'):\n"
        "            raise ImportError('blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import numpy as np\n"
        "from search import fused\n"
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
            "fused_1_over_numpy", "all_over_1"} <= row.keys()
    assert result["extra_timings"] == {}
    result["extra_timings"]["ga_generation"] = 0.5
    table = bench.format_table(result)
    assert result["machine"]["cpu"] in table and "ga_generation" in table
    with pytest.raises(ValueError, match="samples"):
        bench.run_benchmark(sizes=(3,), samples=3)
