"""Issue 18, items 4 and 14 (explorer): one source of time histories, and the explorer's page.

The history CSVs, the history figures and the explorer all show ``Problem.histories``: exact
states for the spline and dense families, the paper's forward differences (completed by the
rest at T) for the via-point families; the figures' numbers are the objectives' (best.json's).
"""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from search import cli, figures as plots
from search.dynamics import inverse as dynamics
from search.figures import explorer
from search.dynamics.inverse import torque_history, torques
from search.figures import trajectory
from search.figures.style import num
from search.dynamics.arm import Arm
from search.results.reader import load_run
from search.results.trajectory_csv import read_trajectory_csv

from conftest import ROOT, read_history_csv


#: Tiny runs of the dense and via-point spline families (CMA-ES) and of a blended via-point
#: family (NSGA-II over the bilinear family's knots).
RUNS = {
    "dense": ("paper_spline_cmaes.yaml", ["algorithm.evaluations=32", "task.steps=200",
                                          "family.knots=6"]),
    "spline": ("paper_cmaes_spline.yaml", ["algorithm.evaluations=32", "task.steps=200"]),
    "via": ("paper_nsga2.yaml", ["algorithm.generations=2", "algorithm.population=8",
                                 "task.steps=400", "family.blend_bounds=[0.5, 10.0]"]),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("histories")
    out = {}
    for name, (config, overrides) in RUNS.items():
        args = ["run", str(ROOT / "configs" / config), "--out", str(root / name), "--seed", "3",
                "--no-plots", "--quiet"]
        for override in overrides:
            args += ["--set", override]
        assert cli.main(args) == 0
        out[name] = root / name
    return out


def _close(fig):
    import matplotlib.pyplot as plt
    plt.close(fig)


def _curves(fig, n_joints):
    """The drawn (t, values) of every quantity of a history figure, keyed (quantity, joint)."""
    curves = {}
    for ax in fig.axes:
        label = ax.get_ylabel()
        for key, ylabel in (("q", "joint angle (deg)"), ("qd", "joint speed (deg/s)")):
            if label == ylabel:
                lines = [line for line in ax.get_lines() if line.get_label().startswith("$")]
                assert len(lines) == n_joints
                for j, line in enumerate(lines):
                    curves[key, j] = (line.get_xdata(), line.get_ydata())
        match = re.fullmatch(r"\$\\Gamma_\{(\d)\}\$ \(Nm\)", label)
        if match:
            longest = max(ax.get_lines(), key=lambda line: len(line.get_xdata()))
            curves["torque", int(match.group(1)) - 1] = (longest.get_xdata(),
                                                        longest.get_ydata())
    return curves


def _check_curves(fig, history):
    """The figure's angle, speed and torque curves are ``history``'s (a history CSV's)."""
    n_joints = history["q"].shape[1]
    curves = _curves(fig, n_joints)
    assert len(curves) == 3 * n_joints
    for (key, j), (t, values) in curves.items():
        expected = np.degrees(history[key][:, j]) if key in ("q", "qd") else history[key][:, j]
        np.testing.assert_allclose(t, history["t"], rtol=1e-13, atol=0)
        np.testing.assert_allclose(values, expected, rtol=1e-12, atol=0, err_msg=f"{key}{j}")


# ------------------------------------------------------------------------------ item 4


@pytest.mark.parametrize("name", ["dense", "spline", "via"])
def test_history_figure_title_gives_best_json_numbers(runs, name):
    """The title's W and peak torque, and each torque panel's peak, are best.json's: the
    objectives (for dense and spline on their quadrature, not finite differences)."""
    best = json.loads((runs[name] / "best.json").read_text())
    run = load_run(runs[name])
    solution = plots.run_solution(run, "best_work")
    assert (solution.work, solution.peak) == (best["total_work"], best["max_peak_torque"])
    fig = plots.history_figure(solution, run.problem.robot, run.problem.task.dt, "a title")
    title = fig._suptitle.get_text()
    assert title == plots.history_title(solution, "a title")
    assert title.endswith(f"W = {num(best['total_work'], 4)} J, peak torque = "
                          f"{num(best['max_peak_torque'], 4)} Nm")
    notes = sorted(t.get_text() for ax in fig.axes for t in ax.texts
                   if t.get_text().startswith("max |Γ"))
    assert notes == [f"max |Γ{j + 1}| = {num(peak)} Nm" for j, peak in
                     enumerate(best["peak_torque"])]
    _close(fig)


@pytest.mark.parametrize("name", ["dense", "spline", "via"])
def test_history_figure_curves_are_the_history_csv(runs, name):
    """Angles, speeds and torques drawn are history_best_work.csv's, sample for sample."""
    run = load_run(runs[name])
    solution = plots.run_solution(run, "best_work")
    fig = plots.history_figure(solution, run.problem.robot, run.problem.task.dt, "t")
    _check_curves(fig, read_history_csv(runs[name] / "history_best_work.csv"))
    _close(fig)


@pytest.mark.parametrize("name", ["dense", "spline", "via"])
def test_histories_span_the_motion_and_end_at_rest(runs, name):
    """Every history CSV has the N + 1 samples of the grid, t = 0 to T, and ends at the end
    posture with zero speed."""
    run = load_run(runs[name])
    task = run.problem.task
    for which in ("best_work", "knee", "lowest_peak"):
        path = runs[name] / f"history_{which}.csv"
        if not path.exists():
            continue
        history = read_history_csv(path)
        np.testing.assert_allclose(history["t"], task.times, rtol=1e-15, atol=0)
        assert history["t"][-1] == task.duration
        np.testing.assert_allclose(history["q"][-1], task.end, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(history["qd"][-1], 0.0, atol=1e-14)


def test_via_point_history_is_the_objectives_differences_then_rest(runs):
    """Via-point family: rows k <= N-2 are the paper's forward differences bit for bit and sum to
    best.json's W; rows N-1 and N complete them with the arm held at rest after T."""
    best = json.loads((runs["via"] / "best.json").read_text())
    run = load_run(runs["via"])
    dt = run.problem.task.dt
    history = read_history_csv(runs["via"] / "history_best_work.csv")
    q, _ = read_trajectory_csv(runs["via"] / "best_trajectory.csv")
    paper = torque_history(q[None], dt, run.problem.robot)
    for key in ("q", "qd", "qdd", "torque", "power"):
        np.testing.assert_array_equal(history[key][:-2], paper[key][0])
    assert np.abs(history["power"][:-2]).sum() * dt == pytest.approx(best["total_work"],
                                                                      rel=1e-12)
    assert np.abs(history["torque"]).max() == pytest.approx(best["max_peak_torque"], rel=1e-12)
    np.testing.assert_array_equal(history["qd"][-2], (q[-1] - q[-2]) / dt)
    np.testing.assert_array_equal(history["qdd"][-2], -history["qd"][-2] / dt)
    assert not history["qd"][-1].any() and not history["qdd"][-1].any()
    assert not history["torque"][-1].any()          # no gravity: nothing to hold at rest


def test_sampled_history_holds_the_arm_against_gravity_at_the_end():
    """With gravity, the torque at T is the one holding the end posture at rest."""
    arm = Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), gravity=9.81, name="vertical")
    t = np.linspace(0.0, 1.0, 51)
    s = 3 * t**2 - 2 * t**3                      # at rest at both ends
    q = (np.array([0.2, -0.4]) + s[:, None] * np.array([1.0, 0.5]))[None]
    history = dynamics.sampled_history(q, t[1], arm)
    assert history["t"].shape == (51,) and history["t"][-1] == pytest.approx(1.0)
    rest = torques(q[:, -1], np.zeros((1, 2)), np.zeros((1, 2)), arm)
    np.testing.assert_allclose(history["torque"][0, -1], rest[0], rtol=1e-12)
    assert np.abs(rest).min() > 0.1


def test_evaluate_plot_and_history_of_a_csv_draw_the_same_history(runs, tmp_path, monkeypatch):
    """`search evaluate TRAJ --history H --plot P`: the figure's curves are H's, to t = T, and
    its title numbers are those evaluate prints."""
    figures = []

    def keep(fig, out, stem, formats):   # the figure kept, an empty file in its place
        figures.append(fig)
        paths = [Path(out) / f"{stem}.{suffix}" for suffix in formats]
        for path in paths:
            path.touch()
        return paths
    monkeypatch.setattr(trajectory, "save", keep)
    trajectory_csv = runs["via"] / "best_trajectory.csv"
    out = tmp_path / "h.csv"
    assert cli.main(["evaluate", str(trajectory_csv), "--history", str(out), "--plot",
                     str(tmp_path / "h.png")]) == 0
    history = read_history_csv(out)
    q, dt = read_trajectory_csv(trajectory_csv)
    assert history["t"].shape == (q.shape[0],) and history["t"][-1] == pytest.approx(
        dt * (q.shape[0] - 1), rel=1e-12)
    (fig,) = figures
    _check_curves(fig, history)
    best = json.loads((runs["via"] / "best.json").read_text())
    assert f"peak torque = {num(best['max_peak_torque'], 4)} Nm" in fig._suptitle.get_text()
    _close(fig)


@pytest.mark.parametrize("name", ["dense", "via"])
def test_explorer_embeds_the_same_history(runs, name):
    """The page's curves are the decimated Problem.histories of the front, over [0, T], with
    speeds; at the plotted instants the best point's angles and speeds are its history CSV's."""
    run = load_run(runs[name])
    problem = run.problem
    series = explorer.explorer_data(run)["series"][0]
    thin = explorer.decimate(problem.task.times, problem.histories(run.front_genes))
    for key in ("q", "qd", "torque", "power"):
        assert series[key] == explorer.round_significant(np.swapaxes(thin[key], 1, 2)).tolist()
    assert series["t"][0] == 0.0 and series["t"][-1] == problem.task.duration
    best = run.choices["best_work"]
    history = read_history_csv(runs[name] / "history_best_work.csv")
    index = np.round(np.array(series["t"]) / problem.task.dt).astype(int)
    for key in ("q", "qd"):
        np.testing.assert_allclose(np.array(series[key][best]).T, history[key][index],
                                   rtol=5e-4, atol=1e-13)
    np.testing.assert_allclose(np.array(series["qd"])[:, :, -1], 0.0, atol=1e-13)
    # the per-joint numbers are the objectives' (pareto.csv's), not the curves'
    np.testing.assert_allclose(np.sum(series["work_joint"], axis=1), series["work"], rtol=1e-12)
    np.testing.assert_allclose(np.max(series["peak_joint"], axis=1), series["peak"], rtol=1e-12)


# ------------------------------------------------------------------------------ item 14


@pytest.fixture(scope="module")
def page_path(runs, tmp_path_factory):
    """The via run's explorer, its convergence stretched to 12000 evaluations (so the x axis
    has ticks on both sides of 1e4, where the labels used to switch format)."""
    data = explorer.explorer_data(runs["via"])
    convergence = data["series"][0]["convergence"]
    last = convergence["evaluations"][-1]
    convergence["evaluations"] = [e * 12000.0 / last for e in convergence["evaluations"]]
    path = tmp_path_factory.mktemp("page") / "report.html"
    path.write_text(explorer.explorer_html(data), encoding="utf-8")
    return path


def _open(browser, path: Path):
    page = browser.new_page(viewport={"width": 1400, "height": 1800})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(path.resolve().as_uri())
    page.wait_for_selector("body[data-ready=true]")
    return page, errors


def test_the_tooltip_goes_when_a_point_is_clicked_or_the_pointer_leaves(browser, page_path):
    page, errors = _open(browser, page_path)
    tooltip = page.locator("[data-testid=tooltip]")
    point = page.locator("[data-testid=point-0-1]")
    point.hover()
    tooltip.wait_for(state="visible")
    point.click()
    page.wait_for_selector("#detail[data-selected='0-1']")
    assert not tooltip.is_visible()
    page.mouse.move(5, 5)
    point.hover()
    tooltip.wait_for(state="visible")
    page.mouse.move(5, 5)                         # off the front plot
    assert not tooltip.is_visible()
    assert errors == []
    page.close()


def test_the_detail_view_has_joint_speed_panels(browser, page_path):
    page, errors = _open(browser, page_path)
    for quantity in ("q", "qd", "torque", "power"):
        for joint in (1, 2, 3):
            assert page.locator(f"[data-testid=history-{quantity}-{joint}] path").count() == 1
    label = page.locator("[data-testid=history-qd-1] text.axis-label").text_content()
    assert label == "speed (deg/s)"
    assert errors == []
    page.close()


def _format(label: str):
    """("plain", decimals) or ("exp", mantissa decimals) of a tick label; None for a bare 0
    (written so in either format)."""
    if label == "0":
        return None
    plain = re.fullmatch(r"-?\d+(?:\.(\d+))?", label)
    if plain:
        return "plain", len(plain.group(1) or "")
    exp = re.fullmatch(r"-?\d(?:\.(\d+))?e-?\d+", label)
    assert exp, f"tick label {label!r} is neither plain nor exponent notation"
    return "exp", len(exp.group(1) or "")


def test_each_axis_writes_its_tick_labels_in_one_format(browser, page_path):
    """Every axis of the page (front, histories, convergence) writes all its tick labels in one
    format: the convergence axis across 1e4 no longer mixes 8000 with 1e4."""
    page, errors = _open(browser, page_path)
    axes = page.evaluate("""() => Array.from(document.querySelectorAll('g.ticks-x, g.ticks-y'))
        .map(g => ({svg: g.closest('svg').id, labels: Array.from(g.querySelectorAll('text'))
                    .map(t => t.textContent)}))""")
    assert len(axes) >= 2 * (1 + 12 + 1)          # front, 4 x 3 histories, convergence
    for axis in axes:
        formats = {_format(label) for label in axis["labels"]} - {None}
        assert len(formats) <= 1, axis
    convergence_x = [axis["labels"] for axis in axes if axis["svg"] == "convergence"][0]
    values = [float(label) for label in convergence_x]
    assert max(values) >= 1e4 and any(0 < v < 1e4 for v in values), convergence_x
    assert {_format(label) for label in convergence_x} - {None} == {("exp", 1)}
    assert errors == []
    page.close()
