"""Figures that do not mislead, checked without eyes: scales, panels, labels, sizes, modes, links.

Every figure builder (``*_figure``) returns the matplotlib figure it would save, so the tests read
its axes and texts; files (GIF, modes, report links) are checked on disk.
"""
import json
import re
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from search import figures as plots
from search.figures import report
from search.results import reader as rundir
from search.figures import trajectory
from search.runs.batch import run_batch
from search.config.build import build_problem, hypervolume_reference
from search.config import load_config, load_experiment
from search.dynamics.inverse import evaluate
from search.figures.draw import draw, plot_solution
from search.results.files import FILE_MODE, read_csv
from search.runs.runner import run as run_config

from conftest import ROOT

CONFIGS = ("paper_random_bilinear.yaml", "paper_ga_multisegment.yaml", "paper_nsga2.yaml")
TINY = {"plots": [False], "algorithm.population": [12], "algorithm.generations": [2],
        "algorithm.evaluations": [40]}


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """A batch of one tiny run of each shipped search config (seed 1), without figures."""
    root = tmp_path_factory.mktemp("figures")
    experiment = root / "tiny.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs" / name) for name in CONFIGS], "seeds": [1],
        "overrides": TINY}))
    run_batch(load_experiment(experiment), root / "batch", jobs=1, progress=False)
    return root / "batch"


@pytest.fixture(scope="module")
def groups(batch):
    return rundir.load_batch(batch).groups


@pytest.fixture(scope="module")
def drawn(batch, tmp_path_factory):
    """A copy of the batch with its figures and every run's own, and what draw returned."""
    copy = tmp_path_factory.mktemp("drawn") / "batch"
    shutil.copytree(batch, copy)
    return copy, draw(copy, runs=True, animate=False, say=None)


def _run(batch: Path, config: str) -> rundir.Run:
    return rundir.load_run(batch / Path(config).stem / "seed-1")


def _few_frames(monkeypatch):
    """GIFs of 3 frames: their size and mode do not depend on the count, the test time does."""
    monkeypatch.setattr(trajectory, "GIF_FRAMES", 3)


def _close(fig):
    import matplotlib.pyplot as plt
    plt.close(fig)


# ------------------------------------------------------------------------------ Pareto axes


@pytest.mark.parametrize("config", CONFIGS)
def test_every_pareto_axis_is_log_in_both_objectives(batch, config):
    """Random search, GA and NSGA-II alike: log W and log peak torque, the bound drawn."""
    run = _run(batch, config)
    fig = plots.pareto_figure(run)
    ax = fig.axes[0]
    assert (ax.get_xscale(), ax.get_yscale()) == ("log", "log")
    bound = [line for line in ax.get_lines() if "lower bound" in str(line.get_label())]
    assert len(bound) == 1 and bound[0].get_xdata()[0] == pytest.approx(run.best["work_lower_bound"])
    assert ax.get_xlim()[0] < run.best["work_lower_bound"], "the bound is inside the axes"
    _close(fig)


def test_the_batch_pareto_axis_is_log_too(groups):
    fig = plots.batch_pareto_figure(groups, "tiny")
    assert (fig.axes[0].get_xscale(), fig.axes[0].get_yscale()) == ("log", "log")
    _close(fig)


# ------------------------------------------------------------------------------ time histories


def _torque_axes(fig):
    return {ax.get_ylabel(): ax for ax in fig.axes
            if ax.get_ylabel().startswith("$\\Gamma_") and ax.get_ylabel().endswith("(Nm)")}


def test_each_joint_has_its_own_torque_axis(batch):
    """Three torque panels, each scaled to its own joint: joint 3's (10x smaller) fills its own."""
    run = _run(batch, "paper_nsga2.yaml")
    solution = plots.run_solution(run, "best_work")
    config = run.config
    fig = plots.history_figure(solution, config.robot_model(), config.task_model().dt, "t")
    torque_axes = _torque_axes(fig)
    assert sorted(torque_axes) == [f"$\\Gamma_{{{j}}}$ (Nm)" for j in (1, 2, 3)]
    peaks = evaluate(solution.q[None], config.task_model().dt, config.robot_model()).peak_torque[0]
    for j, peak in enumerate(peaks):
        low, high = torque_axes[f"$\\Gamma_{{{j + 1}}}$ (Nm)"].get_ylim()
        assert peak <= max(abs(low), abs(high)) < 3 * peak, f"joint {j + 1} fills its panel"
    _close(fig)


def test_spiky_torques_get_a_zoomed_twin_per_joint(batch):
    """The linear technique's blend spikes: a full-scale panel and a zoomed one for each joint."""
    run = _run(batch, "paper_nsga2.yaml")
    linear = plots.run_solution(run, "linear")
    config = run.config
    torque = plots.solution_history(linear, config.robot_model(),
                                    config.task_model().dt)["torque"]
    fig = plots.history_figure(linear, config.robot_model(), config.task_model().dt, "t")
    zoomed = [ax for ax in fig.axes if any("zoomed" in t.get_text() for t in ax.texts)]
    expected = [j for j in range(3) if plots.zoom_limit(torque[:, j]) is not None]
    assert expected and len(zoomed) == len(expected)
    for ax, j in zip(sorted(zoomed, key=lambda a: -a.get_position().y0), expected):
        typical = np.percentile(np.abs(torque[:, j]), 75)
        assert ax.get_ylim()[1] == pytest.approx(1.6 * typical)
    _close(fig)


def test_blend_coverage_and_tiling_blends_are_not_shaded():
    """Blends that tile the motion (b = T / (K + 2)) covered the whole plot in grey: now knots."""
    tiling = [(0.0, 4.0), (4.0, 8.0), (8.0, 12.0), (12.0, 16.0), (16.0, 20.0)]
    assert plots.blend_coverage(tiling, 20.0) == pytest.approx(1.0)
    assert plots.blend_coverage([(-0.3, 0.3), (9.7, 10.3), (19.7, 20.3)], 20.0) == \
        pytest.approx(1.2 / 20.0)
    assert plots.blend_coverage([(0.0, 6.0), (4.0, 10.0)], 20.0) == pytest.approx(0.5)
    import matplotlib.pyplot as plt
    fig, (tiled, sparse) = plt.subplots(2)
    trajectory._shade_blends(tiled, tiling, 20.0, label=True)
    trajectory._shade_blends(sparse, [(0.0, 0.64), (19.36, 20.0)], 20.0, label=True)
    assert not tiled.patches and len(tiled.get_lines()) == 5
    assert "cover 100%" in tiled.get_lines()[0].get_label()
    assert len(sparse.patches) == 2 and not sparse.get_lines()
    _close(fig)


def test_a_torque_limit_is_drawn_in_each_joint_panel(batch):
    run = _run(batch, "paper_nsga2.yaml")
    solution = plots.run_solution(run, "best_work")
    limit = (5e-5, 2.2e-5, 3e-6)
    fig = plots.history_figure(solution, run.config.robot_model(), run.config.task_model().dt,
                               "t", limit)
    for j, ax in enumerate(sorted(_torque_axes(fig).values(), key=lambda a: -a.get_position().y0)):
        levels = sorted(line.get_ydata()[0] for line in ax.get_lines()
                        if line.get_color() == "#d62728")
        assert levels == pytest.approx([-limit[j], limit[j]])
    _close(fig)


# ------------------------------------------------------------------------------ convergence


def _level_labels(fig):
    return {t.get_text().split()[0]: t for ax in fig.axes for t in ax.texts
            if t.get_gid() == "level-label"}


def test_linear_and_bilinear_lines_have_distinct_labels_that_do_not_overlap(batch, groups):
    """0.5% apart, the two lines coincide: each gets its own label, and the labels are apart."""
    run = _run(batch, "paper_nsga2.yaml")
    for fig in (plots.convergence_figure(run), plots.batch_convergence_figure(groups, "tiny")):
        labels = _level_labels(fig)
        assert {"a+a-", "cos_var", "linear", "bilinear", "lower"} <= set(labels)
        fig.canvas.draw()
        boxes = {name: text.get_window_extent() for name, text in labels.items()}
        names = sorted(boxes)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                assert not boxes[a].overlaps(boxes[b]), (a, b)
        axes_box = labels["linear"].axes.get_window_extent()
        for name, box in boxes.items():
            assert axes_box.y0 <= box.y0 and box.y1 <= axes_box.y1 + 1, name
        _assert_both_colours_show(fig, run)
        _close(fig)


def _assert_both_colours_show(fig, run) -> None:
    """Along the (pixel-coincident) linear and bilinear lines, both colours are drawn: their
    dashes alternate instead of one hiding the other."""
    from matplotlib.colors import to_rgb
    ax = fig.axes[0]
    image = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(int)
    works = {n: s.work for n, s in plots.technique_solutions(run).items()}
    x0, x1 = ax.get_window_extent().x0, ax.get_window_extent().x1
    y = np.mean([ax.transData.transform((ax.get_xlim()[0], works[n]))[1]
                 for n in ("linear", "bilinear")])
    row = image.shape[0] - int(round(y))
    band = image[row - 2:row + 3, int(x0) + 5:int(x0 + 0.7 * (x1 - x0))]   # left of the labels
    for name in ("linear", "bilinear"):
        colour = np.array(to_rgb(plots.TECHNIQUE_COLORS[name])) * 255
        near = np.all(np.abs(band - colour) < 40, axis=2)
        assert near.any(axis=0).sum() > 20, f"{name} hardly shows"


# ------------------------------------------------------------------------------ titles and GIFs


def _inside_figure(fig, text) -> bool:
    fig.canvas.draw()
    box, frame = text.get_window_extent(), fig.bbox
    return frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1


LONG_TITLE = "lowest-work run of the batch (paper_random_bilinear__family.blend_bounds=x, seed-1)"


def test_long_titles_stay_inside_the_stick_figure_and_the_animation(batch):
    run = _run(batch, "paper_nsga2.yaml")
    solution = plots.run_solution(run, "best_work")
    robot, dt = run.config.robot_model(), run.config.task_model().dt
    stick = plots.stick_figure(solution, robot, dt, LONG_TITLE)
    assert _inside_figure(stick, stick._suptitle)
    _close(stick)
    movie, draw = plots.animation_figure(solution, robot, dt, LONG_TITLE)
    draw(solution.q.shape[0] - 1)
    for text in movie.texts:
        assert text.get_text() and _inside_figure(movie, text), text.get_text()
    _close(movie)


def _gif_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:6] in (b"GIF87a", b"GIF89a")
    return int.from_bytes(data[6:8], "little"), int.from_bytes(data[8:10], "little")


def test_gif_is_at_least_480_px_and_every_output_has_one_mode(batch, tmp_path, monkeypatch):
    """GIFs were 252 px and 0600 (mkstemp's mode) beside 0644 figures."""
    _few_frames(monkeypatch)
    run = tmp_path / "run"
    shutil.copytree(batch / "paper_nsga2" / "seed-1", run)
    paths = draw(run, say=None)
    gif = run / "plots" / "motion_best_work.gif"
    assert gif in paths
    width, height = _gif_size(gif)
    assert min(width, height) >= 480
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in paths}
    assert set(modes.values()) == {FILE_MODE}, modes


# ------------------------------------------------------------------------------ references


def test_one_reference_point_for_every_shipped_search_config_of_a_task():
    """The shipped configs leave the reference to the task and arm: one point for the paper's
    unlimited arm; the torque-limited one's peak at 1.1 x its largest limit."""
    configs = {name: load_config(ROOT / "configs" / name)[0]
               for name in CONFIGS + ("paper_nsga2_torque_limit.yaml",)}
    assert all(c.algorithm.hypervolume_reference is None for c in configs.values())
    points = {hypervolume_reference(configs[name]) for name in CONFIGS}
    assert len(points) == 1
    limited = hypervolume_reference(configs["paper_nsga2_torque_limit.yaml"])
    assert limited == (points.pop()[0], pytest.approx(1.1 * 5.0e-5))


def test_a_batch_of_mixed_references_gets_no_hypervolume_panel(batch, tmp_path):
    """Same points: the panel, titled with the point. Mixed: refused, a note, a warning."""
    same = rundir.load_batch(batch).groups
    plots.check_references(same)
    fig = plots.batch_convergence_figure(same, "tiny")
    assert fig.axes[1].get_ylabel() == "hypervolume (J Nm)" and fig.axes[1].get_lines()
    _close(fig)

    mixed = tmp_path / "mixed"
    shutil.copytree(batch, mixed)
    best_file = mixed / "paper_ga_multisegment" / "seed-1" / "best.json"
    best = json.loads(best_file.read_text())
    best["hypervolume_reference"] = [2e-4, 1e-3]
    best_file.write_text(json.dumps(best))
    groups = rundir.load_batch(mixed).groups
    with pytest.raises(plots.MixedReferencesError, match="2 reference points"):
        plots.check_references(groups)
    heard = []
    fig = plots.batch_convergence_figure(groups, "mixed", say=heard.append)
    assert not fig.axes[1].axison and not fig.axes[1].get_lines()
    assert "Hypervolume not shown" in fig.axes[1].texts[0].get_text()
    assert len(heard) == 1 and "paper_ga_multisegment" in heard[0]
    _close(fig)
    report.write_report(mixed)
    assert "2 different reference points" in (mixed / "report.md").read_text()


# ------------------------------------------------------------------------------ reports


def _links(markdown: str) -> list[str]:
    return re.findall(r"\]\(([^)]+)\)", markdown)


def test_report_links_resolve_and_list_every_figure(batch, drawn, tmp_path):
    """Every link of a run's and a batch's report is a file; every figure in plots/ is listed,
    `plot --solution` ones included."""
    run = tmp_path / "run"
    shutil.copytree(batch / "paper_nsga2" / "seed-1", run)
    draw(run, animate=False, say=None)
    plot_solution(run, "a+a-", say=None)
    text = (run / "report.md").read_text()
    assert "plots/history_accel_decel.png" in text
    for figure in (run / "plots").iterdir():
        assert f"plots/{figure.name}" in text, figure.name
    copy, _ = drawn
    for directory in (run, copy):
        links = _links((directory / "report.md").read_text())
        assert links
        for link in links:
            assert (directory / link).is_file(), link
    assert "[report](paper_nsga2/seed-1/report.md)" in (copy / "report.md").read_text()


def _git_ignores(relative: str) -> bool:
    done = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", "-q", relative])
    assert done.returncode in (0, 1), "git check-ignore failed"
    return done.returncode == 0


def test_a_curated_report_links_only_what_is_committed(batch, tmp_path, monkeypatch):
    """A batch inside a `search reproduce` folder (as results/paper/algorithms): its report
    links only files .gitignore keeps, although the GIF and the run reports exist."""
    if shutil.which("git") is None or not (ROOT / ".gitignore").exists() or subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--git-dir"], capture_output=True).returncode:
        pytest.skip("needs git and the repository's .gitignore")
    _few_frames(monkeypatch)
    curated = tmp_path / "paper"
    curated.mkdir()
    (curated / "manifest.json").write_text(json.dumps(
        {"tool": "search", "kind": "reproduce", "run_id": "test", "status": "completed"}))
    algorithms = curated / "algorithms"
    shutil.copytree(batch, algorithms)
    for run in rundir.batch_runs(algorithms):
        report.write_report(run)
    draw(algorithms, say=None)
    assert (algorithms / "plots" / "motion_best_work.gif").exists()
    assert (algorithms / "paper_nsga2" / "seed-1" / "report.md").exists()
    text = (algorithms / "report.md").read_text()
    links = _links(text)
    assert links
    for link in links:
        assert (algorithms / link).is_file(), link
        assert not _git_ignores(f"results/paper/algorithms/{link}"), link
    assert "`plots/motion_best_work.gif`" in text, "the GIF is named, not linked"


def test_the_run_report_shows_the_angles_the_arm_reaches(batch):
    """The via genes are not where the arm goes: at a via time the parabolic blend sits
    (s2 - s1) b / 8 off the knot; the extremes are those of best_trajectory.csv."""
    run_dir = batch / "paper_random_bilinear" / "seed-1"
    run = rundir.load_run(run_dir)
    reached = report.reached_angles(run, run.best_genome)
    task = run.config.task_model()
    blend = run.config.family.blend_duration
    via = reached["via_genes"][0]
    assert reached["via_times"][0] == pytest.approx(task.duration / 2)
    start, end = np.degrees(task.start), np.degrees(task.end)
    s1 = (via - start) / (task.duration / 2 - blend / 2)
    s2 = (end - via) / (task.duration / 2 - blend / 2)
    assert reached["at_via_times"][0] == pytest.approx(via + (s2 - s1) * blend / 8, abs=1e-9)
    rows = read_csv(run_dir / "best_trajectory.csv")
    angles = np.degrees([[float(r[f"theta{j}"]) for j in (1, 2, 3)] for r in rows])
    assert reached["low"] == pytest.approx(angles.min(axis=0), abs=1e-9)
    assert reached["high"] == pytest.approx(angles.max(axis=0), abs=1e-9)
    report.write_report(run_dir)
    text = (run_dir / "report.md").read_text()
    assert "via 1: the arm is at" in text and "highest reached" in text
    assert "`best_work_peak_torque`" in text and "`lowest_peak_torque`" in text
    assert "W / bound" in text
    summary = json.loads((run_dir / "manifest.json").read_text())["summary"]
    assert f"{report._g(summary['lowest_peak_fine_grid'])} Nm (`lowest_peak_fine_grid`)" in text


# ------------------------------------------------------------------------------ feedback


def test_long_phases_say_what_they_do_and_quiet_means_silent(batch, tmp_path, monkeypatch,
                                                            capsys):
    _few_frames(monkeypatch)
    run = tmp_path / "run"
    shutil.copytree(batch / "paper_nsga2" / "seed-1", run)
    heard = []
    draw(run, say=heard.append)
    assert len(heard) == 3 and "figures" in heard[0] and "motion_best_work.gif" in heard[1]
    assert "report.html" in heard[2]
    capsys.readouterr()
    draw(run, animate=False, say=None)
    assert capsys.readouterr().err == ""
    draw(run, animate=False)
    assert capsys.readouterr().err.startswith("search: drawing the figures of")


def test_the_written_summary_counts_only_the_figures_in_the_folder_it_names(drawn):
    copy, paths = drawn
    own = [p for p in paths if p.parent == copy / "plots"]
    lines = plots.written_summary(copy, paths).splitlines()
    assert lines[0] == f"{len(own)} figure files in {copy / 'plots'}"
    assert len(own) == len(list((copy / "plots").iterdir()))
    elsewhere = len([p for p in paths if p.suffix == ".png"]) - len(own)
    assert elsewhere > 0 and lines[1].startswith(f"{elsewhere} more in 3 other plots/ folders")


# ------------------------------------------------------------------------------ torque limit


def test_the_torque_limit_config_has_a_front_within_its_limits(tmp_path):
    """configs/paper_nsga2_torque_limit.yaml, cut short: every front point keeps every joint's
    peak torque within its limit (re-evaluated from the saved genes)."""
    config, _ = load_config(ROOT / "configs" / "paper_nsga2_torque_limit.yaml",
                            [("plots", False), ("algorithm.population", 20),
                             ("algorithm.generations", 30)])
    run_config(config, tmp_path / "run", progress=False)
    run = rundir.load_run(tmp_path / "run")
    assert run.front.shape[0] > 0, "a feasible front (seed 1)"
    problem = build_problem(run.config)
    peaks = evaluate(problem.trajectories(run.front_genes), problem.task.dt,
                     problem.robot).peak_torque
    assert np.all(peaks <= np.array(config.robot.torque_limits))
