"""A spatial arm (SpatialArm) in the figures and the explorer: drawn in 3-D from its frame origins.

The arm is a small hand-built one (a base yaw, then two pitches: the arm of a simple
anthropomorphic robot) whose frame origins have a closed form, so every point drawn is checked
against an independent derivation.
"""
import json
import re

import numpy as np
import pytest

from search import cli
from search.dynamics.arm import Arm
from search.dynamics.spatial import SpatialArm
from search.figures import explorer, trajectory
from search.figures.style import plt

from conftest import ROOT

#: Shoulder height, upper arm and forearm (with the tool) lengths of the hand-built arm, m.
HEIGHT, UPPER, FORE = 0.3, 0.4, 0.25
YAW_PITCH_PITCH = SpatialArm(
    rotations=[np.eye(3)] * 3,
    translations=[(0.0, 0.0, HEIGHT), (0.0, 0.0, 0.0), (UPPER, 0.0, 0.0)],
    axes=[(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)],
    masses=[2.0, 1.5, 1.0], coms=[(0.0, 0.0, 0.05), (0.2, 0.0, 0.0), (0.12, 0.0, 0.0)],
    inertias=[np.eye(3) * 0.01] * 3, tip_translation=(FORE, 0.0, 0.0),
    gravity=(0.0, 0.0, -9.81), name="yaw-pitch-pitch")


def _origins(q: np.ndarray) -> np.ndarray:
    """The hand-built arm's base, joint and tip origins (..., 5, 3), m, in closed form: the
    yaw a turns the vertical plane of the two pitches b and b + c (a positive pitch about y
    lowers the link: Ry(b) takes x to (cos b, 0, -sin b))."""
    a, b, c = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    horizontal = np.stack([np.cos(a), np.sin(a)], axis=-1)

    def point(reach, height):
        return np.concatenate([horizontal * reach[..., None], height[..., None]], axis=-1)

    zero = np.zeros_like(a)
    shoulder = point(zero, zero + HEIGHT)
    elbow = point(UPPER * np.cos(b), HEIGHT - UPPER * np.sin(b))
    tip = point(UPPER * np.cos(b) + FORE * np.cos(b + c),
                HEIGHT - UPPER * np.sin(b) - FORE * np.sin(b + c))
    return np.stack([point(zero, zero), shoulder, shoulder, elbow, tip], axis=-2)


def _motion(samples: int = 201) -> np.ndarray:
    """A pick-to-place-like motion of the hand-built arm: a 100 deg yaw with the pitches
    lifting the tool and lowering it again, (samples, 3) rad."""
    s = np.linspace(0.0, 1.0, samples)
    s = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    lift = np.sin(np.pi * s)
    return np.stack([np.radians(-40 + 100 * s), np.radians(30 - 35 * lift),
                     np.radians(60 - 20 * lift)], axis=-1)


def test_the_hand_built_arm_is_its_closed_form():
    """The oracle of this file agrees with SpatialArm.frame_origins (so the checks below test
    the drawing, not a disagreement about the arm)."""
    q = np.random.default_rng(3).uniform(-3, 3, (7, 3))
    np.testing.assert_allclose(YAW_PITCH_PITCH.frame_origins(q), _origins(q), atol=1e-15)


def test_cube_limits_give_equal_ranges_around_the_points():
    centre, half = trajectory.cube_limits(np.array([[0.0, 0.0, 0.0], [10.0, 2.0, -4.0]]),
                                          margin=1.0)
    np.testing.assert_allclose(centre, [5.0, 1.0, -2.0])
    assert half == 5.0


# ------------------------------------------------------------------------------ figures


def _solution(q: np.ndarray) -> trajectory.Solution:
    return trajectory.Solution("best_work", "lowest-work solution", q, 1.0, 2.0, "#000000")


def test_the_stick_figure_draws_the_links_in_3d_with_equal_scaling():
    q = _motion()
    figure = trajectory.stick_figure(_solution(q), YAW_PITCH_PITCH, 0.01, "a spatial arm")
    try:
        view = next(ax for ax in figure.axes if ax.name == "3d")
        ranges = [np.diff(limits)[0] for limits in
                  (view.get_xlim(), view.get_ylim(), view.get_zlim())]
        np.testing.assert_allclose(ranges, ranges[0], rtol=1e-12)    # equal scaling
        expected = _origins(q) * 100.0                                 # cm
        drawn = [np.array(line.get_data_3d()).T for line in view.get_lines()]
        instants = np.linspace(0, len(q) - 1, trajectory.STICK_INSTANTS_3D).round().astype(int)
        for k in instants:          # the links at each instant: base, joints, tip
            assert any(d.shape == (5, 3) and np.allclose(d, expected[k]) for d in drawn), k
        assert any(d.shape == (len(q), 3) and np.allclose(d, expected[:, -1]) for d in drawn)
        # Every point drawn is inside the (cubic) view.
        for axis, limits in zip(range(3), (view.get_xlim(), view.get_ylim(), view.get_zlim())):
            assert limits[0] < expected[..., axis].min() and expected[..., axis].max() < limits[1]
        # The top view is the x-y projection of the same links.
        top = next(ax for ax in figure.axes if ax.get_title() == "seen from above")
        flat = [np.array(line.get_xydata()) for line in top.get_lines()]
        assert any(f.shape == (5, 2) and np.allclose(f, expected[instants[-1], :, :2])
                   for f in flat)
    finally:
        plt.close(figure)


def test_spatial_figures_are_written(tmp_path, monkeypatch):
    """The stick figure (PNG), the 3-D animation (GIF, 3 frames here) and a 7-joint history
    figure exist and are not blank."""
    q = _motion(101)
    solution = _solution(q)
    paths = trajectory.plot_stick(solution, YAW_PITCH_PITCH, 0.02, tmp_path, "stick", ["png"],
                                  "a spatial arm")
    assert paths[0].stat().st_size > 30_000
    monkeypatch.setattr(trajectory, "GIF_FRAMES", 3)
    gif = trajectory.plot_animation(solution, YAW_PITCH_PITCH, 0.02, tmp_path, "motion", "moves")
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.stat().st_size > 10_000
    movie, draw = trajectory.animation_figure(solution, YAW_PITCH_PITCH, 0.02, "moves")
    try:
        draw(50)
        arm = next(line for line in movie.axes[0].get_lines()
                   if np.array(line.get_data_3d()).shape == (3, 5))
        np.testing.assert_allclose(np.array(arm.get_data_3d()).T, _origins(q[50]) * 100)
    finally:
        plt.close(movie)
    t = np.linspace(0, 2, 101)
    seven = np.sin(t[:, None] * np.arange(1, 8))
    history = {"t": t, "q": seven, "qd": seven, "qdd": seven, "torque": seven, "power": seven}
    many = trajectory.Solution("best_work", "lowest-work", seven, 1.0, 1.0, "#000000",
                               history=history)
    path, = trajectory.plot_history(many, YAW_PITCH_PITCH, 0.02, tmp_path, "history", ["png"],
                                    "seven joints")
    assert path.stat().st_size > 30_000


# ------------------------------------------------------------------------------ explorer


def test_arm_frames_are_the_frame_origins_at_evenly_spread_instants():
    q = _motion(130)[None]                                           # (1, S, J)
    data = explorer.arm_frames(YAW_PITCH_PITCH, q, samples=40)
    index = data["frame_index"]
    assert len(index) == 40 and index[0] == 0 and index[-1] == 129
    assert np.all(np.diff(index) > 0)
    frames = np.array(data["frames"])
    assert frames.shape == (1, 40, 5, 3)
    np.testing.assert_allclose(frames[0], _origins(q[0, index]), atol=0.5e-4)
    assert json.loads(json.dumps(data)) == data                      # plain JSON


def test_a_planar_series_keeps_its_link_lengths_and_nothing_else():
    """A planar arm's page data are as before (the page computes the links from the angles);
    the same arm as a spatial one gets its points, in its plane (z = 0)."""
    arm = Arm.paper()
    q = np.random.default_rng(1).uniform(-1, 1, (2, 9, 3))
    assert explorer._arm_data(arm, q) == {"lengths": list(arm.lengths)}
    spatial = explorer._arm_data(SpatialArm.from_planar(arm), q)
    frames = np.array(spatial["frames"])
    assert spatial["lengths"] is None and frames.shape == (2, 9, 5, 3)
    planar = arm.joint_positions(q)                                  # (2, 9, 4, 2)
    np.testing.assert_allclose(frames[..., 1:, :2], planar, atol=0.5e-4)
    assert np.all(frames[..., 2] == 0)


DATA_RE = re.compile(r'<script type="application/json" id="explorer-data">(.*?)</script>', re.S)


@pytest.fixture(scope="module")
def spatial_page(tmp_path_factory):
    """The page of a tiny NSGA-II run of the paper's task, its motions drawn as those of the
    hand-built spatial arm (the page draws whatever frames it is given)."""
    root = tmp_path_factory.mktemp("spatial")
    out = root / "run"
    assert cli.main(["run", str(ROOT / "configs/paper_nsga2.yaml"), "--out", str(out),
                     "--set", "algorithm.generations=2", "--set", "algorithm.population=8",
                     "--seed", "3", "--no-plots", "--quiet"]) == 0
    data = explorer.explorer_data(out)
    data["spatial"] = True
    for series in data["series"]:
        q = np.swapaxes(np.array(series["q"]), 1, 2)                 # (P, S, J)
        series.update(explorer._arm_data(YAW_PITCH_PITCH, q))
    page = root / "report.html"
    page.write_text(explorer.explorer_html(data))
    return page, data


def test_the_pages_frame_origins_are_integers_that_decode_exactly(spatial_page):
    """The page writes the frame origins in units of 10^-FRAME_DECIMALS m, as integers; decoded
    (as the page's script does), they are explorer_data's rounded origins exactly."""
    path, data = spatial_page
    raw = json.loads(DATA_RE.search(path.read_text()).group(1))
    decoded = explorer.decode_page_data(raw)
    for series, written, back in zip(data["series"], raw["series"], decoded["series"]):
        assert written["frame_decimals"] == explorer.FRAME_DECIMALS
        assert np.array(written["frames"]).dtype.kind == "i"
        assert back["frames"] == series["frames"] and len(series["frames"]) > 0


def _path_points(d: str) -> np.ndarray:
    return np.array([[float(v) for v in pair.split()] for pair in re.findall(r"[ML]([^ML]+)", d)])


def _assert_projection(drawn: np.ndarray, across: np.ndarray, up: np.ndarray) -> None:
    """The screen points (n, 2) are the world's (across, up) in m times one scale on both axes,
    y pointing down, shifted: the least-squares fit of (scale, shift x, shift y) leaves no more
    than the 0.05 px the path's decimals round away."""
    n = len(across)
    design = np.zeros((2 * n, 3))
    design[:n, 0], design[n:, 0] = across, -up
    design[:n, 1], design[n:, 2] = 1.0, 1.0
    target = np.concatenate([drawn[:, 0], drawn[:, 1]])
    fit = np.linalg.lstsq(design, target, rcond=None)[0]
    assert fit[0] > 100                                              # px per m: not collapsed
    np.testing.assert_allclose(design @ fit, target, atol=0.08)


def _slide(page, k: int) -> None:
    """Move the time slider to sample k, as a user's drag does (an input event)."""
    page.eval_on_selector("[data-testid=time-slider]", "(node, k) => { node.value = String(k); "
                          "node.dispatchEvent(new Event('input')); }", k)


def test_the_explorer_shows_a_spatial_arm_in_a_view_that_turns(browser, spatial_page):
    path, data = spatial_page
    page = browser.new_page(viewport={"width": 1100, "height": 1700})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(path.resolve().as_uri())
    page.wait_for_selector("body[data-ready=true]")
    assert page.locator("#views").is_visible()
    series, point = (int(v) for v in page.get_attribute("#detail", "data-selected").split("-"))
    frames = np.array(data["series"][series]["frames"][point])        # (F, J + 2, 3)
    _slide(page, 0)
    arm = page.locator("[data-testid=arm]")
    for button, across, up in (("top", 0, 1), ("front", 0, 2), ("side", 1, 2)):
        page.click(f"[data-testid=view-{button}]")
        drawn = _path_points(arm.get_attribute("d"))
        assert drawn.shape == (5, 2)
        _assert_projection(drawn, frames[0, :, across], frames[0, :, up])
        tip = _path_points(page.get_attribute("[data-testid=tip-path]", "d"))
        _assert_projection(tip, frames[:, -1, across], frames[:, -1, up])
    # The last instant, then a drag turns the view: the arm is drawn anew, from elsewhere.
    last = len(data["series"][series]["t"]) - 1
    _slide(page, last)
    before = arm.get_attribute("d")
    _assert_projection(_path_points(before), frames[-1, :, 1], frames[-1, :, 2])
    box = page.locator("#stick").bounding_box()
    page.mouse.move(box["x"] + 150, box["y"] + 200)
    page.mouse.down()
    page.mouse.move(box["x"] + 220, box["y"] + 160, steps=4)
    page.mouse.up()
    assert float(page.get_attribute("#stick", "data-az")) == pytest.approx(-70 * np.pi / 340,
                                                                           abs=1e-9)
    assert arm.get_attribute("d") != before
    # The scale bar: a round length of a fifth to a half of the view's half width, 1.08 times
    # the radius (m) of the sphere about the frames' box holding the base and every frame.
    points = np.array(data["series"][series]["frames"]).reshape(-1, 3)
    centre = (np.minimum(points.min(axis=0), 0) + np.maximum(points.max(axis=0), 0)) / 2
    radius = max(np.linalg.norm(centre), np.linalg.norm(points - centre, axis=1).max())
    (bar,) = [t for t in page.locator("#stick text").all_text_contents() if t.endswith(" cm")]
    assert 0.2 * 1.08 * radius <= float(bar.split()[0]) / 100 <= 0.5 * 1.08 * radius
    assert errors == []
    page.close()


# ------------------------------------------------------------------------------ a URDF run


@pytest.fixture(scope="module")
def ur5_run(tmp_path_factory):
    """A tiny run of the shipped UR5 example (slp, 300 evaluations: two linear programs), its
    figures and reports drawn."""
    pytest.importorskip("pinocchio", reason="the urdf extra: pip install -e '.[urdf]'")
    out = tmp_path_factory.mktemp("ur5") / "run"
    assert cli.main(["run", str(ROOT / "configs/ur5_front.yaml"), "--out", str(out),
                     "--set", "algorithm.evaluations=300",
                     "--no-plots", "--quiet"]) == 0
    from search.figures.draw import draw
    draw(out, animate=False, say=None)
    return out


def test_a_urdf_runs_page_holds_the_arms_3d_points(ur5_run):
    from search.dynamics.urdf import load_urdf
    page = (ur5_run / "report.html").read_text()
    data = explorer.decode_page_data(json.loads(DATA_RE.search(page).group(1)))
    assert data["spatial"] is True and data["joints"] == 6 and data["robot"] == "ur5"
    arm = load_urdf(ROOT / "configs/robots/ur5.urdf", tip_link="tool0")
    assert [len(series["q"]) > 0 for series in data["series"]] == [True, True]
    for series in data["series"]:                    # the front, then the paper's techniques
        q = np.swapaxes(np.array(series["q"]), 1, 2)                 # (P, S, J)
        frames = np.array(series["frames"])
        assert series["lengths"] is None and frames.shape == (len(q), 40, 8, 3)
        expected = arm.frame_origins(q[:, series["frame_index"]])
        # To 1 mm: the page's angles are rounded to 4 digits, its points to 0.1 mm.
        np.testing.assert_allclose(frames, expected, atol=1e-3)
        assert np.ptp(frames[..., 2]) > 0.3                          # really 3-D: it lifts


def test_a_urdf_runs_figures_and_report_show_a_spatial_arm(ur5_run):
    plots = ur5_run / "plots"
    for name in ("stick_best_work", "history_best_work", "compare_techniques", "pareto"):
        assert (plots / f"{name}.png").stat().st_size > 30_000, name
    report = (ur5_run / "report.md").read_text()
    assert "6 joints in 3-D (from `ur5.urdf`)" in report
    assert "gravity (0, 0, -9.81) m/s²" in report
    assert "torque limits 150, 150, 150, 28, 28, 28 Nm" in report
    assert "plots/stick_best_work.png" in report
