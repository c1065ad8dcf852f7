"""The stored collocation optima (tests/data/optima/*.json) hold together.

They are the reference the searches are judged against (tests/collocation.py wrote them, in
minutes each), so a file damaged by hand or by a half-finished solve must not pass for one:
every solve succeeded, the lowest work sits on the task's floor or above it, the front's work
falls as its peak limit rises and never goes below the lowest work, each limit is at or above
the lowest peak and each front point keeps its limit, and the re-evaluations on exact states
agree with the solve.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

OPTIMA = sorted((Path(__file__).parent / "data" / "optima").glob("*.json"))

#: Relative slack of the solver's constraint satisfaction (IPOPT's tolerance is far tighter).
SLACK = 1e-6


def test_there_are_stored_optima():
    assert len(OPTIMA) >= 3


@pytest.fixture(params=OPTIMA, ids=[path.stem for path in OPTIMA])
def optima(request) -> dict:
    return json.loads(request.param.read_text())


def test_every_solve_succeeded(optima):
    assert optima["checks"]["all_succeeded"] and optima["checks"]["failed_solves"] == 0
    assert optima["min_work"]["success"] and optima["min_peak"]["success"]
    assert all(point["success"] for point in optima["front"])


def test_lowest_work_is_on_or_above_the_floor(optima):
    floor = optima["floor"]["floor_J"]
    assert optima["min_work"]["work_J"] >= floor * (1 - SLACK)
    assert optima["checks"]["min_work_over_floor"] == pytest.approx(
        optima["min_work"]["work_J"] / floor, rel=1e-9)


def test_the_front_is_monotone_and_between_the_two_extremes(optima):
    front = sorted(optima["front"], key=lambda point: point["peak_limit_Nm"])
    assert len(front) >= 3
    lowest_work, lowest_peak = optima["min_work"]["work_J"], optima["min_peak"]["peak_Nm"]
    for tighter, looser in zip(front, front[1:]):
        assert looser["work_J"] <= tighter["work_J"] * (1 + SLACK)
    for point in front:
        assert point["peak_limit_Nm"] >= lowest_peak * (1 - SLACK)
        assert point["peak_Nm"] <= point["peak_limit_Nm"] * (1 + SLACK)
        assert point["work_J"] >= lowest_work * (1 - SLACK)
        # the least work at the lowest peak bounds the front from above
        assert point["work_J"] <= optima["min_peak"]["work_J"] * (1 + SLACK)


def test_reevaluations_agree_with_the_solves(optima):
    gap = optima["checks"]["max_reevaluation_gap"]
    assert 0 <= gap < 0.03
    for point in [optima["min_work"], *optima["front"]]:
        assert point["exact_work_J"] == pytest.approx(point["work_J"], rel=0.03)
