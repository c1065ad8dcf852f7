"""The front explorer report.html: its embedded data, self-containedness, escaping, and a browser."""
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from search import cli
from search.figures import explorer
from search.results import reader as rundir
from search.results.reader import load_run
from search.results.files import read_csv
from search.runs.runner import build_problem
from search.trajectories.paper_table import compute_table1

from conftest import ROOT

#: A fixed lower bound on W (J), standing in for search.dynamics.bound's (seconds to compute), so that the
#: page's W / bound is known exactly.
BOUND = 2.0e-5
#: Names that would break a page that did not escape them (a run name may hold no slash).
HOSTILE_ROBOT = "</script><script>window.pwned = 1</script><!--"
HOSTILE_NAME = "<!--<script>x&amp;"
DATA_RE = re.compile(r'<script type="application/json" id="explorer-data">(.*?)</script>', re.S)


def _tiny_run(out: Path) -> Path:
    """NSGA-II, 8 x 2 generations; seed 3 gives a front of 2 points (seed 1 gives 1)."""
    status = cli.main(["run", str(ROOT / "configs/paper_nsga2.yaml"), "--out", str(out),
                       "--set", "algorithm.generations=2", "--set", "algorithm.population=8",
                       "--seed", "3", "--no-plots", "--quiet"])
    assert status == 0
    return out


def _raw_page_data(page: str) -> dict:
    match = DATA_RE.search(page)
    assert match, "the page embeds its data as JSON"
    return json.loads(match.group(1))


def _page_data(page: str) -> dict:
    """The page's data as its script decodes it (explorer.decode_page_data)."""
    return explorer.decode_page_data(_raw_page_data(page))


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """A tiny NSGA-II run, the same run renamed with hostile names, and a tiny batch, each with
    its report.html (written with the fixed BOUND)."""
    root = tmp_path_factory.mktemp("explorer")
    run = _tiny_run(root / "run")
    hostile = root / "hostile"
    shutil.copytree(run, hostile)
    config = yaml.safe_load((hostile / "config.yaml").read_text())
    config["name"], config["robot"]["name"] = HOSTILE_NAME, HOSTILE_ROBOT
    (hostile / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    experiment = root / "tiny.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs/paper_random_bilinear.yaml"),
                    str(ROOT / "configs/paper_nsga2.yaml")],
        "seeds": [1, 2],
        "overrides": {"plots": [False], "algorithm.population": [8],
                      "algorithm.generations": [2], "algorithm.evaluations": [40]}}))
    assert cli.main(["batch", str(experiment), "--out", str(root / "batch"), "--quiet",
                     "--no-plots"]) == 0
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(rundir.Run, "bound", property(lambda run: BOUND))
        for directory in (run, hostile, root / "batch"):
            explorer.write_explorer(directory)
    return {"run": run, "hostile": hostile, "batch": root / "batch"}


def _front_rows(directory: Path):
    rows = read_csv(directory / "pareto.csv")
    assert rows, "the tiny run has a front"
    return rows


# ------------------------------------------------------------------------------ numbers


def test_round_significant_exact_cases():
    values = np.array([123456.0, 1.23456e-5, -0.000987654, 0.0, 2.5e-7, 99999.0, np.inf])
    rounded = explorer.round_significant(values)
    assert [repr(float(v)) for v in rounded] == [
        "123500.0", "1.235e-05", "-0.0009877", "0.0", "2.5e-07", "100000.0", "inf"]


def test_round_significant_has_at_most_four_digits_and_is_close():
    """Shortest reprs of the rounded values carry <= 4 significant digits, within 5e-4 relative."""
    rng = np.random.default_rng(7)
    values = rng.standard_normal(2000) * 10.0 ** rng.integers(-12, 8, 2000)
    rounded = explorer.round_significant(values)
    for value in rounded:
        mantissa = repr(float(value)).split("e")[0].replace("-", "").replace(".", "").strip("0")
        assert len(mantissa) <= 4, value
    assert np.all(np.abs(rounded - values) <= 5e-4 * np.abs(values))


def test_decimate_keeps_the_largest_magnitude_of_each_bin():
    """10 samples, target 3: bins of 3 (the last padded with its final sample), drawn at their
    middle samples but the first and the last, drawn at the motion's ends."""
    t = np.arange(10) * 0.5
    torque = np.array([1, -5, 2, 3, 0, 0, 0, 0, -7, 4], dtype=float)[None, :, None]
    q = np.arange(10, dtype=float)[None, :, None]
    thin = explorer.decimate(t, {"q": q, "qd": -q, "torque": torque, "power": -torque},
                             target=3)
    assert thin["t"].tolist() == [0.0, 2.0, 3.5, 4.5]          # samples 0, 4, 7, 9
    assert thin["q"][0, :, 0].tolist() == [0.0, 4.0, 7.0, 9.0]
    assert thin["qd"][0, :, 0].tolist() == [-0.0, -4.0, -7.0, -9.0]
    assert thin["torque"][0, :, 0].tolist() == [-5.0, 3.0, -7.0, 4.0]
    assert thin["power"][0, :, 0].tolist() == [5.0, -3.0, 7.0, -4.0]


def test_fixed_point_gives_each_curve_its_own_scale():
    """Exact small cases: the scale is the curve's largest magnitude over the steps, a curve of
    zeros has scale 0 (and units 0), a non-finite value is kept (JSON then refuses it)."""
    values = np.array([[[1.0, -0.5, 0.25, 0.0], [0.0, 0.0, 0.0, 0.0],
                        [-8.0, 3.0, np.nan, 1.0]]])
    units, scales = explorer.fixed_point(values, steps=4)
    assert scales.tolist() == [[0.25, 0.0, 2.0]]
    assert units[0, 0].tolist() == [4.0, -2.0, 1.0, 0.0]
    assert units[0, 1].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert units[0, 2, [0, 1, 3]].tolist() == [-4.0, 2.0, 0.0] and np.isnan(units[0, 2, 2])
    assert explorer.CURVE_STEPS == 9999


def test_the_page_writes_integers_that_decode_to_its_data(pages):
    """The page's curves are integers of at most CURVE_STEPS, which each curve reaches (at its
    largest magnitude); decoded, they are explorer_data's values to within half the curve's
    scale, the largest exactly to rounding; the page's data are much shorter so written."""
    data = explorer.explorer_data(pages["run"])
    raw = _raw_page_data((pages["run"] / "report.html").read_text())
    decoded = explorer.decode_page_data(raw)
    for series, written, back in zip(data["series"], raw["series"], decoded["series"]):
        assert set(written["scales"]) == set(explorer.CURVES)
        for name in explorer.CURVES:
            units = np.array(written[name])
            scale = np.array(written["scales"][name])[..., None]
            values, again = np.array(series[name]), np.array(back[name])
            assert units.dtype.kind == "i" and units.shape == values.shape
            assert np.all(scale > 0) and np.all(np.abs(units).max(axis=2) == 9999)
            assert np.all(np.abs(again - values) <= 0.5 * scale * (1 + 1e-9)), name
            np.testing.assert_allclose(np.abs(again).max(axis=2), np.abs(values).max(axis=2),
                                       rtol=1e-15)
        for name in ("work", "peak", "genes", "t", "work_joint", "peak_joint"):
            assert back[name] == series[name]
    assert len(explorer.script_json(raw)) < 0.8 * len(explorer.script_json(data))


def test_script_json_cannot_end_its_script_element():
    data = {"name": "</script><!-- & <SCRIPT>", "line": "a\u2028b"}
    text = explorer.script_json(data)
    assert "<" not in text and ">" not in text and "&" not in text and "\u2028" not in text
    assert json.loads(text) == data


def test_the_page_bound_is_the_runs_own(pages):
    """The page's bound is the one the figures and best.json give (one source)."""
    saved = json.loads((pages["run"] / "best.json").read_text())["work_lower_bound"]
    data = explorer.explorer_data(pages["run"])
    assert saved > 0 and [s["bound"] for s in data["series"] if s["kind"] == "run"] == [saved]


# ------------------------------------------------------------------------------ page data


def test_embedded_front_is_pareto_csv_exactly(pages):
    data = _page_data((pages["run"] / "report.html").read_text())
    rows = _front_rows(pages["run"])
    series = data["series"][0]
    assert series["kind"] == "run" and data["series"][-1]["kind"] == "techniques"
    assert series["work"] == [float(r["work"]) for r in rows]
    assert series["peak"] == [float(r["peak_torque"]) for r in rows]
    assert series["genes"] == [[float(r[n]) for n in series["gene_names"]] for r in rows]
    assert series["bound"] == BOUND
    assert series["config_text"] == (pages["run"] / "config.yaml").read_text()


def test_per_joint_numbers_add_up_to_the_front(pages):
    """W is the sum of the joints' works and the peak the largest joint's, on the full grid."""
    series = _page_data((pages["run"] / "report.html").read_text())["series"][0]
    np.testing.assert_allclose(np.sum(series["work_joint"], axis=1), series["work"], rtol=1e-12)
    np.testing.assert_allclose(np.max(series["peak_joint"], axis=1), series["peak"], rtol=1e-12)


def _technique_table(directory: Path) -> dict[str, tuple[float, ...]]:
    """Table 1 rows (W1, W2, W3, W, max_G1, max_G2, max_G3) on a run's task."""
    config = load_run(directory).config
    return compute_table1(config.robot_model(), config.task_model(),
                          config.table1.blend_duration,
                          np.radians(config.table1.bilinear_midpoint_deg))


def _technique_works(directory: Path) -> dict[str, float]:
    return {name: row[3] for name, row in _technique_table(directory).items()}


def test_techniques_are_the_papers(pages):
    data = _page_data((pages["run"] / "report.html").read_text())
    techniques = data["series"][-1]
    expected = {name: (row[3], max(row[4:]))                       # W, max peak
                for name, row in _technique_table(pages["run"]).items()}
    assert techniques["labels"] == list(expected)
    np.testing.assert_allclose(techniques["work"], [v[0] for v in expected.values()], rtol=1e-12)
    np.testing.assert_allclose(techniques["peak"], [v[1] for v in expected.values()], rtol=1e-12)


def test_histories_are_the_front_points_motions(pages):
    """Decimated histories: angles at the bins' middle samples, torque peaks kept exactly."""
    run = load_run(pages["run"])
    series = _page_data((pages["run"] / "report.html").read_text())["series"][0]
    q, torque = np.array(series["q"]), np.array(series["torque"])
    points, joints, samples = q.shape
    assert (points, joints) == (run.front.shape[0], 3) and torque.shape == q.shape
    assert explorer.HISTORY_SAMPLES <= samples < 2 * explorer.HISTORY_SAMPLES
    assert np.array(series["power"]).shape == q.shape and len(series["t"]) == samples
    # Each series' largest |torque| is its joint's peak on the full grid, to 4 digits.
    np.testing.assert_allclose(np.abs(torque).max(axis=2), series["peak_joint"], rtol=5e-4)
    # The last point, on its own: angles of its trajectory at the plotted instants, to T.
    problem = build_problem(run.config)
    alone = problem.history(run.front_genes[-1])
    index = np.round(np.array(series["t"]) / problem.task.dt).astype(int)
    assert index[0] == 0 and index[-1] == problem.task.steps
    # To 4 digits each, and to half a step of the page's curve (1e-4 of its largest angle).
    expected = alone["q"][0, index]
    tolerance = 5e-4 * np.abs(expected) + 0.5e-4 * np.abs(expected).max(axis=0) * (1 + 1e-9)
    assert np.all(np.abs(q[-1].T - expected) <= tolerance)
    # ... from the start posture to the end posture.
    np.testing.assert_allclose(expected[0], problem.task.start, rtol=1e-12)
    np.testing.assert_allclose(expected[-1], problem.task.end, rtol=1e-12)


def test_page_references_nothing_external(pages):
    for key in ("run", "batch"):
        page = (pages[key] / "report.html").read_text()
        assert not re.search(r"https?:|ftp:|//[a-z0-9.-]+\.[a-z]{2,}/", page, re.I)
        assert not re.search(r"<(link|img|iframe|object|embed)\b|\bsrc\s*=|@import|url\(",
                             page, re.I)
        assert page.count("<script") == 2      # the JSON and the code, both inline


def test_hostile_names_are_escaped(pages):
    page = (pages["hostile"] / "report.html").read_text()
    assert page.count("<script") == 2 and page.count("</script") == 2
    assert "<!--" not in page
    title = re.search(r"<title>(.*?)</title>", page, re.S).group(1)
    assert "&lt;!--&lt;script&gt;x&amp;amp;" in title
    data = _page_data(page)
    assert data["robot"] == HOSTILE_ROBOT and data["series"][0]["name"] == HOSTILE_NAME
    assert HOSTILE_ROBOT in data["series"][0]["config_text"]


def test_batch_page_holds_every_run_coloured_by_config(pages):
    data = _page_data((pages["batch"] / "report.html").read_text())
    runs = [s for s in data["series"] if s["kind"] == "run"]
    assert data["kind"] == "batch" and len(runs) == 4
    assert [(s["group"], s["seed"]) for s in runs] == [
        ("paper_nsga2", 1), ("paper_nsga2", 2), ("paper_random_bilinear", 1),
        ("paper_random_bilinear", 2)]
    colors = {s["group"]: {r["color"] for r in runs if r["group"] == s["group"]} for s in runs}
    assert all(len(c) == 1 for c in colors.values()) and len(set.union(*colors.values())) == 2
    for series in runs:
        directory = pages["batch"] / series["group"] / f"seed-{series['seed']}"
        assert series["work"] == [float(r["work"]) for r in _front_rows(directory)]
        assert len(series["q"]) == len(series["work"])


def test_without_a_bound_the_page_has_none(pages, monkeypatch):
    monkeypatch.setattr(rundir.Run, "bound", property(lambda run: None))
    data = explorer.explorer_data(pages["run"])
    assert [s["bound"] for s in data["series"]] == [None, None]
    assert "null" in explorer.script_json(data)         # and the page's JSON is valid


def test_table1_directory_is_refused(tmp_path):
    (tmp_path / "table1.csv").write_text("technique,W\n")
    with pytest.raises(explorer.ResultsDirError, match="Table 1"):
        explorer.write_explorer(tmp_path)


# ------------------------------------------------------------------------------ browser


def _open(browser, path: Path):
    """A page showing ``path``, and the lists of its requests and script errors."""
    page = browser.new_page(viewport={"width": 1100, "height": 1700})
    requests, errors = [], []
    page.on("request", lambda request: requests.append(request.url))
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(path.resolve().as_uri())
    page.wait_for_selector("body[data-ready=true]")
    return page, requests, errors


def _number(text: str) -> float:
    return float(text.split()[0])


def test_clicking_a_point_shows_its_numbers(browser, pages, tmp_path):
    rows = _front_rows(pages["run"])
    assert len(rows) >= 2, "the tiny run's front has a point besides the preselected one"
    last = len(rows) - 1               # the lowest-peak end; the page starts on the lowest work
    work, peak = float(rows[last]["work"]), float(rows[last]["peak_torque"])
    page, requests, errors = _open(browser, pages["run"] / "report.html")
    assert page.get_attribute("#detail", "data-selected") == "0-0"

    point = page.locator(f"[data-testid=point-0-{last}]")
    point.hover()
    tooltip = page.locator("[data-testid=tooltip]")
    tooltip.wait_for(state="visible")
    assert f"W = {work:.3e}".replace("e-0", "e-") in tooltip.inner_text()
    assert f"W / bound = {work / BOUND:.3f}" in tooltip.inner_text()

    # A technique first, so that the panel visibly changes to the point's numbers after.
    page.click("[data-testid='technique-a+a-']")
    page.wait_for_selector("#detail[data-selected='1-0']")
    assert float(page.get_attribute("[data-testid=detail-work]", "data-value")) == \
        pytest.approx(_technique_works(pages["run"])["a+a-"], rel=1e-12)

    point.click()
    page.wait_for_selector(f"#detail[data-selected='0-{last}']")
    shown = page.locator("[data-testid=detail-work]")
    assert float(shown.get_attribute("data-value")) == work
    assert _number(shown.inner_text()) == float(f"{work:.3e}")
    assert float(page.get_attribute("[data-testid=detail-peak]", "data-value")) == peak
    joint_peaks = [float(page.get_attribute(f"[data-testid=detail-peak-joint-{j}]", "data-value"))
                   for j in (1, 2, 3)]
    joint_works = [float(page.get_attribute(f"[data-testid=detail-work-joint-{j}]", "data-value"))
                   for j in (1, 2, 3)]
    assert max(joint_peaks) == pytest.approx(peak, rel=1e-12)
    assert sum(joint_works) == pytest.approx(work, rel=1e-12)
    assert page.inner_text("[data-testid=detail-work-ratio]") == f"{work / BOUND:.3f}"
    assert page.locator("[data-testid=history-torque-3] path").count() == 1
    # The torque panel's scale is the point's torques: the page decoded its integers.
    ticks = page.locator("[data-testid=history-torque-1] .ticks-y text").all_text_contents()
    assert 0.3 * joint_peaks[0] <= max(abs(float(v)) for v in ticks) <= 1.1 * joint_peaks[0]
    assert page.locator("[data-testid=bound-line]").count() == 1
    page.click("[data-testid=zoom]")            # the fronts alone: BOUND is far below them
    page.wait_for_selector("[data-testid=bound-line]", state="detached")
    assert page.locator("circle.point").count() == len(rows)
    page.click("[data-testid=zoom]")
    page.wait_for_selector("[data-testid=bound-line]", state="attached")   # a 0-wide line

    page.click("[data-testid=prev-point]")        # the neighbour of lower work
    page.wait_for_selector(f"#detail[data-selected='0-{last - 1}']")
    assert float(page.get_attribute("[data-testid=detail-work]", "data-value")) == \
        float(rows[last - 1]["work"])
    point.click()
    page.wait_for_selector(f"#detail[data-selected='0-{last}']")

    page.click("[data-testid=play]")
    page.wait_for_function("Number(document.getElementById('time-slider').value) > 0")
    page.click("[data-testid=play]")
    assert page.inner_text("[data-testid=play]") == "Play"

    screenshot = Path(os.environ.get("EXPLORER_SCREENSHOT", tmp_path / "explorer.png"))
    page.screenshot(path=str(screenshot), full_page=True)
    assert screenshot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert errors == []
    assert all(url.startswith("file://") for url in requests), requests
    page.close()


def test_hostile_names_stay_text_in_the_browser(browser, pages):
    page, requests, errors = _open(browser, pages["hostile"] / "report.html")
    assert page.evaluate("window.pwned === undefined")
    assert page.title().startswith(f"Run {HOSTILE_NAME}")
    assert HOSTILE_NAME in page.inner_text("[data-testid=detail-label]")
    assert HOSTILE_ROBOT in page.inner_text("#subtitle")
    assert errors == [] and all(url.startswith("file://") for url in requests)
    page.close()


def test_shown_points_keep_the_chosen_ones_and_spread_evenly():
    chosen = {"best_work": 0, "knee": 417, "lowest_peak": 999}
    shown = explorer.shown_points(1000, chosen, 10)
    assert list(shown) == sorted(set(shown)) and len(shown) <= 10 + len(chosen)
    assert {0, 417, 999} <= set(shown.tolist())
    assert np.diff(shown).max() <= 112      # no stretch of the front left out
    assert list(explorer.shown_points(7, chosen, 10)) == list(range(7))


@pytest.mark.parametrize("cap", [("EMBEDDED_POINTS", 6), ("EMBEDDED_JOINT_HISTORIES", 12)],
                         ids=["points", "joint_histories"])
def test_a_large_front_embeds_a_bounded_number_of_points(tmp_path, monkeypatch, cap):
    """A front of more points than the page embeds: the page carries EMBEDDED_POINTS of them
    (or EMBEDDED_JOINT_HISTORIES / J: 12 / 2 joints), the chosen solutions among them and
    labelled as such, each with the histories and numbers of its own genome, and says how many
    the front has."""
    out = tmp_path / "run"
    assert cli.main(["run", str(ROOT / "configs/two_link_front.yaml"), "--out", str(out),
                     "--quiet", "--no-plots", "--set", "algorithm.generations=25"]) == 0
    folder = load_run(out)
    size = folder.front.shape[0]
    assert size >= 12
    monkeypatch.setattr(explorer, *cap)
    series = explorer.explorer_data(folder)["series"][0]
    assert series["front_size"] == size
    assert 6 <= len(series["work"]) <= 6 + len(folder.choices)
    for name, index in folder.choices.items():
        place = series["choices"][name]
        assert series["work"][place] == folder.front[index, 0]
        assert series["genes"][place] == folder.front_genes[index].tolist()
    assert len(series["q"]) == len(series["work"]) == len(series["work_joint"])
