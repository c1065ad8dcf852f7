"""Issue 18, third pass, items 5, 6, 8, 9 and 10: the hypervolume reference, batch overrides an
algorithm does not read, the size of what a config asks for, and bad family and task values.

Every refusal is one line naming the file and the key, exit status 2, and no folder made.
"""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from search.runs import sizing
from search.runs.batch import run_batch
from search.config.build import hypervolume_reference, technique_objectives
from search.cli import main
from search.config import ConfigError, load_config, load_experiment
from search.results.files import read_csv
from search.runs.runner import run as run_config

from conftest import ROOT

ROBOTS = ROOT / "configs" / "robots"

PAPER_ROBOT = "robot: {masses: [0.1, 0.1, 0.05], lengths: [0.08, 0.07, 0.03]}\n"
PAPER_TASK = ("task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, "
              "steps: 400}\n")
REFERENCE = "hypervolume_reference: [1.0, 1.0]"   # J, Nm: beyond these tiny runs' fronts
CONFIGS = {
    "spline": PAPER_ROBOT + PAPER_TASK + "family: {name: spline}\n"
    "algorithm: {name: cmaes, population: 8, evaluations: 16, " + REFERENCE + "}\nplots: false\n",
    "dense": PAPER_ROBOT + PAPER_TASK + "family: {name: dense}\n"
    "algorithm: {name: cmaes, population: 8, evaluations: 16, " + REFERENCE + "}\nplots: false\n",
    "multisegment": PAPER_ROBOT + PAPER_TASK + "family: {name: multisegment, via_points: 2}\n"
    "algorithm: {name: ga, population: 8, generations: 1, elites: 1, " + REFERENCE + "}\n"
    "plots: false\n",
}


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(capsys, *args) -> tuple[int, str]:
    """``search ARGS`` in this process: (exit status, stderr); an exception escaping ``main``
    (a traceback the user would see) fails the test as it is."""
    capsys.readouterr()
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def assert_one_line_refusal(status: int, err: str, file: str, key: str) -> str:
    lines = err.strip().splitlines()
    assert status == 2, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0].startswith("search: error: ") and file in lines[0], lines[0]
    assert f": {key}: " in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------------------------
# Item 5: a hypervolume reference the front does not reach; the default reference
# --------------------------------------------------------------------------------------------


def test_unreached_reference_is_said_once_and_recorded(tmp_path, capsys):
    """The shipped GA config on a 5 s task with a (1.25e-4 J, 4.5e-4 Nm) reference, set for
    20 s: it lies below the whole front (works grow as 1/T^2): a warning naming the key and the
    front's extent, and the note in best.json and the manifest's summary, not a silent 0.0."""
    out = tmp_path / "run"
    status, err = cli(capsys, "run", ROOT / "configs" / "paper_ga_multisegment.yaml",
                      "--out", out, "--quiet", "--no-plots", "--set", "task.duration=5",
                      "--set", "task.steps=500",
                      "--set", "algorithm.hypervolume_reference=[1.25e-4, 4.5e-4]",
                      "--set", "algorithm.population=20", "--set", "algorithm.generations=2")
    assert status == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1, err
    assert "algorithm.hypervolume_reference" in warnings[0]
    assert "0.000125 J" in warnings[0] and "0.00045 Nm" in warnings[0]
    front = np.array([[float(r["work"]), float(r["peak_torque"])]
                      for r in read_csv(out / "pareto.csv")])
    assert (front[:, 0] > 1.25e-4).all() or (front[:, 1] > 4.5e-4).all()
    assert f"{front[:, 0].min():.4g} to {front[:, 0].max():.4g} J" in warnings[0]
    best = json.loads((out / "best.json").read_text())
    assert best["hypervolume_note"] == warnings[0].removeprefix("search: warning: ")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["summary"]["hypervolume"] == 0.0
    assert manifest["summary"]["hypervolume_note"] == best["hypervolume_note"]


def test_reached_reference_adds_nothing(tmp_path, capsys):
    """A reference the front reaches: no warning, and best.json keeps its keys."""
    out = tmp_path / "run"
    status, err = cli(capsys, "run", ROOT / "configs" / "paper_ga_multisegment.yaml",
                      "--out", out, "--quiet", "--no-plots", "--set", "task.steps=400",
                      "--set", "family.blend_bounds=[0.5, 10.0]",
                      "--set", "algorithm.population=20", "--set", "algorithm.generations=2",
                      "--set", "algorithm.hypervolume_reference=[1.0, 1.0]")
    assert status == 0, err
    assert "warning" not in err
    assert "hypervolume_note" not in json.loads((out / "best.json").read_text())
    assert json.loads((out / "manifest.json").read_text())["summary"]["hypervolume"] > 0


TWO_LINK_SPLINE = (f"robot: {ROBOTS / 'two_link.yaml'}\nseed: 1\n"
                   "task: {start_deg: [-45, 110], end_deg: [60, 30], duration: 2.0, steps: 400}\n"
                   "family: {name: spline}\n"
                   "algorithm: {name: cmaes, population: 16, evaluations: 1600, sigma0: 0.15}\n"
                   "plots: false\n")


def test_default_reference_holds_a_two_link_front(tmp_path):
    """CMA-ES on the spline family of configs/two_link_front.yaml's task: its low-work motions
    are short pushes with peaks far above the paper's techniques' (whose 1.1 x held none of
    this front); the default reference holds every point of it."""
    config, _ = load_config(write(tmp_path, "two.yaml", TWO_LINK_SPLINE))
    result = run_config(config, tmp_path / "run", progress=False)
    front = result.front_objectives
    reference = json.loads((result.path / "best.json").read_text())["hypervolume_reference"]
    assert len(front) >= 3
    assert (front[:, 0] < reference[0]).all() and (front[:, 1] < reference[1]).all()
    assert result.summary["hypervolume"] > 0
    techniques = np.array(list(technique_objectives(config).values()))
    assert front[:, 1].max() > 1.1 * techniques[:, 1].max()   # what the old default missed


def test_default_reference_values():
    """2 x the largest work and peak of the techniques and of the sharpest straight-line motion
    (blends of 10 steps), on the run's task; the peak capped at 1.1 x the largest torque limit
    where every joint has one; a reference of the config's own is kept as it is."""
    config, _ = load_config(ROOT / "configs" / "two_link_front.yaml")
    work, peak = hypervolume_reference(config)
    techniques = np.array(list(technique_objectives(config).values()))
    assert work == pytest.approx(2 * techniques[:, 0].max())      # a+a-: 0.482 J
    assert peak == pytest.approx(5.417, rel=1e-3)                  # 2 x linear with 0.05 s blends
    four, _ = load_config(ROOT / "configs" / "four_link_front.yaml")
    assert hypervolume_reference(four)[1] == pytest.approx(1.1)   # limits 1.0, 0.6, 0.3, 0.1 Nm
    nsga2, _ = load_config(ROOT / "configs" / "paper_nsga2.yaml",
                           [("algorithm.hypervolume_reference", [1.25e-4, 4.5e-4])])
    assert hypervolume_reference(nsga2) == (1.25e-4, 4.5e-4)


# --------------------------------------------------------------------------------------------
# Item 6: batch overrides an algorithm does not read
# --------------------------------------------------------------------------------------------


def _experiment(tmp_path: Path, overrides: str) -> Path:
    write(tmp_path, "cma.yaml", "name: cma\n" + CONFIGS["multisegment"].replace(
        "name: ga, population: 8, generations: 1, elites: 1",
        "name: cmaes, population: 8, evaluations: 16"))
    write(tmp_path, "ga.yaml", "name: ga\n" + CONFIGS["multisegment"])
    return write(tmp_path, "experiment.yaml",
                 f"configs: [cma.yaml, ga.yaml]\nseeds: [1]\noverrides:\n{overrides}")


def test_batch_says_which_overrides_a_config_does_not_read(tmp_path, capsys):
    """algorithm.generations over a CMA-ES and a GA config: applied to the GA's runs, and for
    the CMA-ES config a warning naming the key and the algorithm, in summary.md too; the
    batch's manifest records, per group, what was applied and what was not."""
    experiment = load_experiment(_experiment(tmp_path, "  algorithm.generations: [2]\n"))
    capsys.readouterr()
    run_batch(experiment, tmp_path / "batch", progress=False)
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1, err
    assert "cma.yaml" in warnings[0] and "algorithm.generations" in warnings[0]
    assert "algorithm cmaes" in warnings[0]
    manifest = json.loads((tmp_path / "batch" / "manifest.json").read_text())
    assert manifest["overrides"] == {
        "cma": {"applied": {}, "not_read": {"algorithm.generations": "algorithm cmaes"}},
        "ga": {"applied": {"algorithm.generations": 2}, "not_read": {}}}
    summary = (tmp_path / "batch" / "summary.md").read_text()
    assert "`algorithm.generations`: cma.yaml (algorithm cmaes)" in summary
    rows = read_csv(tmp_path / "batch" / "ga" / "seed-1" / "convergence.csv")
    assert len(rows) == 3                      # generations 0, 1, 2: the override applied


def test_batch_override_no_config_reads_is_refused(tmp_path, capsys):
    """A grid key that no config reads: refused at load time, in one line naming it."""
    path = _experiment(tmp_path, "  algorithm.sigma0: [0.1, 0.3]\n")
    path.write_text(path.read_text().replace("configs: [cma.yaml, ga.yaml]", "configs: [ga.yaml]"))
    status, err = cli(capsys, "batch", path, "--out", tmp_path / "batch", "--quiet")
    line = assert_one_line_refusal(status, err, "experiment.yaml", "overrides.algorithm.sigma0")
    assert "algorithm ga" in line
    assert not (tmp_path / "batch").exists()


# --------------------------------------------------------------------------------------------
# Item 8: every family's arrays and the work of a generation, before anything is made
# --------------------------------------------------------------------------------------------


def test_dense_bases_count_in_the_memory_check(tmp_path):
    """knots: 4000 on 50000 steps: the dense family's (samples x knots) bases on the fine grid
    (10 x 50000 samples by 4002 knots, 9 arrays: 134 GiB) are refused, naming family.knots;
    nothing is allocated (the estimate is arithmetic)."""
    path = write(tmp_path, "dense.yaml", CONFIGS["dense"].replace(
        "evaluations: 16", "evaluations: 16, restarts: 0"))
    config, _ = load_config(path, [("family.knots", 4000), ("task.steps", 50000)])
    need = sizing.estimate_memory(config)
    assert need["family"] == 9 * (50000 * 10 + 1) * 4002 * 8
    with pytest.raises(ConfigError) as error:
        sizing.check_size(config, available=16 * 2**30)
    assert error.value.key == "family.knots"
    assert "dense family" in error.value.message


def test_the_front_config_takes_a_short_task_and_knots_need_only_their_own_steps(tmp_path):
    """The dense family's knots are evaluated on their own quadrature: each interval needs its
    ``min_phase_steps`` (2) grid steps, not a multisegment blend's 10. So the front config's
    32 knots run on a 1.5 s task of 300 steps (they were refused: "at most 30"), and more
    knots than the grid's steps / 2 - 1 are refused, naming family.knots; via points keep
    their 10 steps."""
    front = yaml.safe_load((ROOT / "configs" / "paper_spline_front.yaml").read_text())
    front["robot"] = str(ROOT / "configs" / front["robot"])
    front["task"] = {"start_deg": [-80, 20, 0], "end_deg": [30, 40, 10], "duration": 1.5,
                     "steps": 300}
    path = write(tmp_path, "front.yaml", yaml.safe_dump(front))
    config, _ = load_config(path)
    sizing.check_size(config, available=4 * 2**30)          # no refusal
    config, _ = load_config(path, [("family.knots", 149), ("family.end_density", 1.0)])
    sizing.check_size(config, available=4 * 2**30)          # 300 / 150 = 2 steps an interval
    with pytest.raises(ConfigError) as error:
        config, _ = load_config(path, [("family.knots", 150), ("family.end_density", 1.0)])
        sizing.check_size(config, available=4 * 2**30)
    assert error.value.key == "family.knots"
    assert "at most 149" in error.value.message
    spline = write(tmp_path, "spline.yaml", CONFIGS["spline"])
    with pytest.raises(ConfigError) as error:
        config, _ = load_config(spline, [("family.via_points", 31), ("task.steps", 300)])
        sizing.check_size(config, available=4 * 2**30)
    assert error.value.key == "family.via_points"
    assert "at most 30" in error.value.message


def test_slow_generations_are_refused(tmp_path):
    """A spline through 4000 via points (on a grid fine enough for them): every chunk of
    genomes solves a 4002 x 4002 system; a generation would take minutes on one core: refused,
    naming family.via_points, even with memory to spare. The shipped configs pass."""
    path = write(tmp_path, "spline.yaml", CONFIGS["spline"].replace(
        "population: 8, evaluations: 16", "population: 16, evaluations: 200000"))
    config, _ = load_config(path, [("family.via_points", 4000), ("task.steps", 40000)])
    seconds = sizing.estimate_generation_seconds(config)
    assert seconds["family.via_points"] > 300
    with pytest.raises(ConfigError) as error:
        sizing.check_size(config, available=2**50)
    assert error.value.key == "family.via_points"
    assert "a generation would take" in error.value.message
    for shipped in sorted((ROOT / "configs").glob("*.yaml")):
        sizing.check_size(load_config(shipped)[0], available=4 * 2**30)


def test_refusal_comes_before_the_folder(tmp_path, capsys, monkeypatch):
    """Through the command: exit 2, one line naming the config and family.knots, no folder."""
    monkeypatch.setattr(sizing, "available_memory", lambda: 16 * 2**30)
    path = write(tmp_path, "dense.yaml", CONFIGS["dense"])
    status, err = cli(capsys, "run", path, "--out", tmp_path / "run", "--quiet",
                      "--set", "family.knots=4000", "--set", "task.steps=50000")
    assert_one_line_refusal(status, err, "dense.yaml", "family.knots")
    assert not (tmp_path / "run").exists()


# --------------------------------------------------------------------------------------------
# Item 9: extreme family values end in one line, exit 2, no folder
# --------------------------------------------------------------------------------------------

FAMILY_CASES = {
    # the two
    "dense-end-density-1e9": ("dense", "family.end_density=1.0e+9", "family.end_density"),
    "spline-shape-span-over-6": ("spline", "family.shape_bounds=[-3.0, 3.0000001]",
                                 "family.shape_bounds"),
    # more of the same kind
    "dense-end-density-below-1": ("dense", "family.end_density=0.5", "family.end_density"),
    "dense-end-density-1e300": ("dense", "family.end_density=1.0e+300", "family.end_density"),
    "dense-min-phase-1000-steps": ("dense", "family.min_phase_steps=1000",
                                   "family.min_phase_steps"),
    "dense-accel-swing-1e300": ("dense", "family.accel_swing=1.0e+300", "family.accel_swing"),
    "spline-shape-1e20": ("spline", "family.shape_bounds=[1.0e+20, 1.000000000001e+20]",
                          "family.shape_bounds"),
    "spline-swing-1e300": ("spline", "family.swing=1.0e+300", "family.swing"),
    "spline-swing-1e-300": ("spline", "family.swing=1.0e-300", "family.swing"),
    "spline-ramp-fraction-1e-300": ("spline", "family.max_phase_fraction=1.0e-300",
                                    "family.max_phase_fraction"),
    "via-bounds-1e308": ("multisegment", "family.via_bounds=[-1.0e+308, 1.0e+308]",
                         "family.via_bounds"),
    "segment-weights-overflow": ("multisegment",
                                 "family.segment_weight_bounds=[1.0e+300, 1.0e+308]",
                                 "family.segment_weight_bounds[1]"),
    "no-gene-to-search": ("multisegment", "family.via_points=0", "family.via_points"),
}


@pytest.mark.parametrize("family, override, key", FAMILY_CASES.values(), ids=FAMILY_CASES.keys())
def test_extreme_family_values_are_one_line(tmp_path, capsys, family, override, key):
    path = write(tmp_path, f"{family}.yaml", CONFIGS[family])
    status, err = cli(capsys, "run", path, "--out", tmp_path / "run", "--quiet",
                      "--set", override)
    assert_one_line_refusal(status, err, f"{family}.yaml", key)
    assert not (tmp_path / "run").exists()


def test_near_bound_family_values_still_run(tmp_path):
    """The limits are the families' own: a shape span of exactly 6, a ramp fraction just
    under 1/2, tiny segment weights load (and the spline's run)."""
    spline = write(tmp_path, "spline.yaml", CONFIGS["spline"])
    load_config(spline, [("family.shape_bounds", [-3.0, 3.0]),
                         ("family.max_phase_fraction", 0.4999999999)])
    load_config(write(tmp_path, "ms.yaml", CONFIGS["multisegment"]),
                [("family.segment_weight_bounds", [1.0e-300, 2.0e-300])])
    config, _ = load_config(spline, [("family.shape_bounds", [-3.0, 3.0])])
    assert run_config(config, tmp_path / "run", progress=False).summary["evaluations"] == 16


# --------------------------------------------------------------------------------------------
# Item 10: impossible tasks, keys the user never wrote, integral floats
# --------------------------------------------------------------------------------------------


def test_start_outside_joint_limits_is_refused(tmp_path, capsys):
    """A start posture outside robot.joint_limits_deg: no trajectory is feasible; refused up
    front, naming the posture's key and the limit."""
    path = write(tmp_path, "run.yaml", CONFIGS["multisegment"].replace(
        "lengths: [0.08, 0.07, 0.03]}",
        "lengths: [0.08, 0.07, 0.03], joint_limits_deg: [[-50, 100], [0, 120], [-30, 30]]}"))
    status, err = cli(capsys, "run", path, "--out", tmp_path / "run", "--quiet")
    line = assert_one_line_refusal(status, err, "run.yaml", "task.start_deg[0]")
    assert "robot.joint_limits_deg[0] = [-50, 100]" in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("key, value", [("task.start_deg", "[1.0e+300, 100, -20]"),
                                        ("task.end_deg", "[75, -1.0e+300, 20]")])
def test_absurd_postures_are_refused(tmp_path, capsys, key, value):
    path = write(tmp_path, "run.yaml", CONFIGS["multisegment"])
    status, err = cli(capsys, "run", path, "--out", tmp_path / "run", "--quiet",
                      "--set", f"{key}={value}")
    index = 0 if key == "task.start_deg" else 1
    assert_one_line_refusal(status, err, "run.yaml", f"{key}[{index}]")
    assert not (tmp_path / "run").exists()


def test_short_task_never_blames_an_unwritten_key(tmp_path):
    """T = 1 s: a spline search loads (the techniques beside its front get blends of T/2);
    Table 1 and a multisegment search with the default blend name task.duration, the key the
    user wrote; a table1.blend_duration the user wrote is named."""
    short = [("task.duration", 1.0), ("task.steps", 200)]
    config, _ = load_config(write(tmp_path, "spline.yaml", CONFIGS["spline"]), short)
    assert config.table1.blend_duration == 0.5
    table1 = write(tmp_path, "table1.yaml", "job: table1\n")
    with pytest.raises(ConfigError) as error:
        load_config(table1, short)
    assert error.value.key == "task.duration" and "table1.blend_duration" in error.value.message
    with pytest.raises(ConfigError) as error:
        load_config(write(tmp_path, "ms.yaml", CONFIGS["multisegment"]), short)
    assert error.value.key == "task.duration" and "family.blend_duration" in error.value.message
    with pytest.raises(ConfigError) as error:
        load_config(table1, short + [("table1.blend_duration", 0.7)])
    assert error.value.key == "table1.blend_duration"


@pytest.mark.parametrize("value, expected", [("1e9", 10**9), ("1.0e+9", 10**9),
                                             ("100.0", 100), ("100", 100)])
def test_integral_floats_are_integers(tmp_path, value, expected):
    """population: 1e9 (YAML 1.1 reads it as text), 1.0e+9 and 100.0 are integers; the memory
    check then refuses 1e9 as too big, naming algorithm.population."""
    path = write(tmp_path, "run.yaml", CONFIGS["multisegment"].replace(
        "population: 8", f"population: {value}"))
    config, resolved = load_config(path)
    assert config.algorithm.population == expected
    assert type(resolved["algorithm"]["population"]) is int
    if expected == 10**9:
        with pytest.raises(ConfigError) as error:
            sizing.check_size(config, available=64 * 2**30)
        assert error.value.key == "algorithm.population"
        assert "would need about" in error.value.message


@pytest.mark.parametrize("value", ["2.5", "1.0e+400", "many", "true"])
def test_non_integers_are_still_refused(tmp_path, value):
    path = write(tmp_path, "run.yaml", CONFIGS["multisegment"].replace(
        "population: 8", f"population: {value}"))
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert error.value.key == "algorithm.population" and "integer" in error.value.message
