"""Time-history CSVs: what a drive or a simulator needs, and the same numbers as evaluate."""
import json

import numpy as np
import pytest

from search.cli import main
from search.results.reader import knee_index
from search.results.files import read_csv

from conftest import ROOT, read_history_csv


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("history") / "run"
    assert main(["run", str(ROOT / "configs/paper_nsga2.yaml"), "--out", str(out), "--seed", "3", "--set",
                 "algorithm.generations=15", "--set", "algorithm.population=24", "--set",
                 "task.steps=400", "--set", "family.blend_bounds=[0.5, 10.0]", "--no-plots",
                 "--quiet"]) == 0
    return out


def work_and_peak(history, dt):
    """W = sum_i sum_k |Gamma_ik thetadot_ik| dt and max |Gamma|, from the CSV's columns, over
    the rows k = 0..N-2 the objectives sum (the last two complete the motion at rest at T)."""
    return (np.abs(history["power"][:-2]).sum() * dt, np.abs(history["torque"][:-2]).max())


def test_header_names_every_quantity_with_its_unit(run):
    header = (run / "history_best_work.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and len(header) == 1 + 5 * 3
    for stem, unit in (("theta", "rad"), ("omega", "rad/s"), ("alpha", "rad/s^2"),
                       ("torque", "Nm"), ("power", "W")):
        assert [f"{stem}{j} [{unit}]" for j in (1, 2, 3)] == [h for h in header if h.startswith(stem)]


def test_each_history_gives_the_work_and_peak_of_its_solution(run):
    """best_work against best.json; knee and lowest_peak against their pareto.csv rows."""
    best = json.loads((run / "best.json").read_text())
    rows = read_csv(run / "pareto.csv")
    front = np.array([[float(r["work"]), float(r["peak_torque"])] for r in rows])
    expected = {"best_work": (best["total_work"], best["max_peak_torque"]),
                "lowest_peak": tuple(front[np.argmin(front[:, 1])])}
    knee = knee_index(front)
    if knee is not None:
        expected["knee"] = tuple(front[knee])
    assert len(expected) == 3, "the fixture's front should have a knee"
    for which, (work, peak) in expected.items():
        history = read_history_csv(run / f"history_{which}.csv")
        dt = history["t"][1] - history["t"][0]
        got_work, got_peak = work_and_peak(history, dt)
        assert got_work == pytest.approx(work, rel=1e-9), which
        assert got_peak == pytest.approx(peak, rel=1e-12), which


def test_evaluate_history_matches_the_run_and_evaluate_itself(run, tmp_path, capsys):
    """`search evaluate best_trajectory.csv --history` writes the run's own history, and its
    work and peaks are what evaluate prints."""
    out = tmp_path / "h.csv"
    assert main(["evaluate", str(run / "best_trajectory.csv"), "--history", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    mine, runs = read_history_csv(out), read_history_csv(run / "history_best_work.csv")
    for key in mine:
        np.testing.assert_allclose(mine[key], runs[key], rtol=1e-9, atol=1e-12 * np.abs(runs[key]).max())
    work, peak = work_and_peak(mine, printed["dt"])
    assert work == pytest.approx(printed["W"], rel=1e-9)
    assert peak == pytest.approx(max(printed[f"max_G{j}"] for j in (1, 2, 3)), rel=1e-12)
    assert np.abs(mine["power"][:-2]).sum(axis=0) * printed["dt"] == pytest.approx(
        [printed[f"W{j}"] for j in (1, 2, 3)], rel=1e-9)


def test_evaluate_refuses_to_overwrite_and_draws_a_plot(run, tmp_path, capsys):
    taken = tmp_path / "taken.csv"
    taken.write_text("mine\n")
    assert main(["evaluate", str(run / "best_trajectory.csv"), "--history", str(taken)]) == 2
    assert taken.read_text() == "mine\n"
    png = tmp_path / "h.png"
    assert main(["evaluate", str(run / "best_trajectory.csv"), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
