"""The peak torque holds between the quadrature's nodes: a motion a search shaped to touch its
peak limit at the Gauss nodes alone cannot claim that peak where its torque passes it between
them (``search.dynamics.quadrature.PEAK_GAP``)."""
from __future__ import annotations

import json

import numpy as np

from search.config.build import build_problem
from search.dynamics.quadrature import PEAK_GAP, reference_rule
from search.runs.bench_slp import slp_config

from conftest import ROOT

DATA = ROOT / "tests" / "data" / "peak_between_nodes.json"
CASE = ROOT / "tests" / "data" / "optima" / "cases" / "two_link_vertical.yaml"


def test_a_motion_shaped_at_the_gauss_nodes_is_judged_between_them():
    """The 2-link vertical arm's lowest-peak motion that slp found at the Gauss nodes alone
    (its torque 9.6 % over its peak there, between them): its peak is now within 2.5 % of
    the motion's sampled maximum, and at least the Gauss nodes' one."""
    data = json.loads(DATA.read_text())
    config = slp_config(case=CASE, overrides=tuple(data["overrides"].items()))
    problem = build_problem(config)
    genome = np.array(data["genes"])
    assert genome.size == problem.n_genes
    peak = float(problem.evaluate(genome[None]).evaluation.max_peak_torque[0])
    # exact states on a grid 20 times finer than the task's: 0.25 ms apart
    truth = float(problem.evaluate(genome[None], refine=20).evaluation.max_peak_torque[0])
    assert truth > 1.09 * data["peak_at_gauss_nodes_Nm"]           # the case is what it says
    assert peak >= data["peak_at_gauss_nodes_Nm"] * (1 - 1e-9)
    assert truth <= 1.025 * peak


def test_no_gap_of_the_rule_is_wider_than_the_peak_gap():
    """Every order's rule: its Gauss weights kept (the work integral unchanged), and no two
    neighbouring nodes more than PEAK_GAP of the piece apart."""
    for order in range(1, 13):
        x, w = reference_rule(order)
        gauss_x, gauss_w = np.polynomial.legendre.leggauss(order)
        np.testing.assert_array_equal(x[w > 0], gauss_x)
        np.testing.assert_array_equal(w[w > 0], gauss_w)
        assert np.all(np.diff(x) > 0) and np.diff(x).max() <= 2 * PEAK_GAP + 1e-12


def test_a_front_run_reports_its_lowest_peak_on_the_finer_grid(tmp_path):
    """manifest.json's ``lowest_peak_fine_grid``: the front's lowest-peak motion on the grid
    ``refine_factor`` times finer (exact states), close to the peak the search saw (at most the
    rule's gaps apart) and no other solution's."""
    import search
    result = search.run(ROOT / "configs" / "paper_spline_front.yaml", tmp_path / "run",
                        progress=False, plots=False,
                        overrides={"algorithm.evaluations": 800, "task.steps": 400})
    summary = json.loads((tmp_path / "run" / "manifest.json").read_text())["summary"]
    claimed = summary["lowest_peak_torque"]
    assert claimed == result.front_objectives[:, 1].min()
    assert abs(summary["lowest_peak_fine_grid"] / claimed - 1) < 0.02
