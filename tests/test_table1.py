"""The paper's Table 1, reproduced from the paper's own definitions."""
import numpy as np
import pytest

from search.dynamics import paper
from search.dynamics.arm import Arm
from search.trajectories.paper_table import compute_table1
from search.dynamics.task import Task

TOLERANCE = {"a+a-": 0.01, "cos_var": 0.01, "linear": 0.03, "bilinear": 0.03}


@pytest.fixture(scope="module")
def table():
    return compute_table1(Arm.paper(), Task.paper(), paper.BLEND_DURATION,
                          np.radians(paper.BEST_BILINEAR_MIDPOINT_DEG))


@pytest.mark.parametrize("technique", list(paper.TABLE1))
def test_every_cell_within_tolerance(table, technique):
    """Each cell of our Table 1 is within 1% (a+a-, cos_var) or 3% (linear, bilinear) of the paper."""
    ours = np.array(table[technique])
    published = np.array(paper.TABLE1[technique])
    deviation = np.abs(ours - published) / published
    assert deviation.max() <= TOLERANCE[technique], dict(zip(paper.TABLE1_COLUMNS, deviation))


def test_total_is_the_sum_of_the_joints(table):
    """W is W1 + W2 + W3 (which is how the paper's cos_var misprint is recognised)."""
    for row in table.values():
        assert row[3] == pytest.approx(sum(row[:3]), rel=1e-12)


def test_ordering_as_in_the_paper(table):
    """linear has the least work, a+a- the most; a+a- and cos_var have the smallest peaks."""
    work = {name: row[3] for name, row in table.items()}
    assert work["linear"] < work["bilinear"] < work["cos_var"] < work["a+a-"]
    assert max(table["a+a-"][4], table["cos_var"][4]) < min(table["linear"][4],
                                                            table["bilinear"][4])


def test_a_five_times_shorter_manoeuvre_costs_25_times_the_work_and_the_torques():
    """Time scaling: q(t) -> q(t T / T') multiplies speeds by T/T' and accelerations by
    (T/T')^2; the torques are quadratic in speed and linear in acceleration (no gravity), so
    with T = 4 s instead of 20 s (blends scaled alike) every W and peak grows by 25, within 2%
    (the grid's steps scale too; the forward differences differ only in rounding)."""
    slow = Task.paper()
    fast = Task(start=slow.start, end=slow.end, duration=4.0, steps=slow.steps)
    midpoint = np.radians(paper.BEST_BILINEAR_MIDPOINT_DEG)
    reference = compute_table1(Arm.paper(), slow, paper.BLEND_DURATION, midpoint)
    scaled = compute_table1(Arm.paper(), fast, paper.BLEND_DURATION * 4.0 / 20.0, midpoint)
    for technique, row in reference.items():
        np.testing.assert_allclose(np.array(scaled[technique]) / np.array(row), 25.0,
                                   rtol=0.02, err_msg=technique)
