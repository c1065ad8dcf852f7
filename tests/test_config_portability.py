"""Issue 20, item 1: a shipped config is a recipe for any arm. With only ``robot`` and ``task``
changed it still loads, builds its problem and evaluates; no absolute unit the user did not write
(a blend in s, a reference point in J and Nm, a torque limit in Nm) stays in the method's
settings. The blend is written as fractions of T (``family.blend_fraction(s)``), which on the
paper's task give the genes the bounds the configs gave in s before.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from search.cli import main
from search.config import MIN_BLEND_STEPS, ConfigError, load_config
from search.config.build import build_problem
from search.trajectories.via_points import MultiSegment

from conftest import PREFIX, ROOT

ROBOTS = ROOT / "configs" / "robots"
#: Every shipped run config but the paper's own Table 1 spec.
SHIPPED = sorted(p for p in (ROOT / "configs").glob("*.yaml") if p.name != "paper_table1.yaml")
PAPER_POSTURES = {"start_deg": [-60, 100, -20], "end_deg": [75, 60, 20]}

#: Other arms and tasks: (robot file, task section).
ELSEWHERE = {
    "two_link": (ROBOTS / "two_link.yaml",
                 {"start_deg": [-45, 110], "end_deg": [60, 30], "duration": 2.0, "steps": 400}),
    "four_link": (ROBOTS / "four_link_payload.yaml",
                  {"start_deg": [-30, 60, 30, -20], "end_deg": [90, -30, 40, 20],
                   "duration": 3.0, "steps": 600}),
    "paper_3s": (ROBOTS / "paper.yaml", {**PAPER_POSTURES, "duration": 3.0, "steps": 300}),
}

#: The seconds the shipped configs wrote before, on their own tasks: the genes' bounds must not
#: move (the blend's lower bound of the 2- and 4-link tasks was their grid's 10 steps, 0.05 s).
SECONDS_BEFORE = {
    "four_link_front": {"blend_bounds": (0.05, 1.5)},
    "paper_cmaes_multisegment": {"blend_bounds": (0.1, 10.0)},
    "paper_ga_multisegment": {"blend_bounds": (0.1, 10.0)},
    "paper_nsga2": {"blend_bounds": (0.1, 10.0)},
    "paper_nsga2_torque_limit": {"blend_bounds": (0.1, 10.0)},
    "paper_random_bilinear": {"blend_duration": 0.64},
    "paper_vertical_front": {"blend_bounds": (0.1, 10.0)},
    "two_link_front": {"blend_bounds": (0.05, 1.0)},
}


@pytest.mark.parametrize("arm", list(ELSEWHERE))
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_a_shipped_config_runs_on_another_arm_and_task(path, arm):
    """Robot and task replaced: the config loads, its genes have finite, ordered bounds inside
    the task's limits, and a few genomes evaluate to finite objectives."""
    robot, task = ELSEWHERE[arm]
    config, _ = load_config(path, [("robot", str(robot)), ("task", task)])
    problem = build_problem(config, threads=1)
    low, high = problem.bounds()
    assert np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()
    blend = config.family.blend_bounds
    if config.family.name in ("bilinear", "multisegment") and blend is not None:
        dt = task["duration"] / task["steps"]
        assert MIN_BLEND_STEPS * dt * (1 - 1e-12) <= blend[0] < blend[1]
        assert blend[1] <= task["duration"] / 2
    genomes = np.random.default_rng(0).uniform(low, high, size=(4, low.size))
    genomes = np.vstack([genomes, np.clip(problem.initial_genome(), low, high)])
    objectives = problem.evaluate(genomes)
    assert objectives.matrix().shape == (5, 2) and np.isfinite(objectives.matrix()).all()
    assert np.isfinite(objectives.violation).all()


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_no_absolute_unit_in_a_shipped_method(path):
    """No blend in s, no reference point, no run torque limit: the task and the robot set them."""
    data = yaml.safe_load(path.read_text())
    family, algorithm = data.get("family", {}), data.get("algorithm", {})
    assert not {"blend_duration", "blend_bounds"} & set(family), path.name
    assert not {"hypervolume_reference", "torque_limit"} & set(algorithm), path.name


@pytest.mark.parametrize("name", list(SECONDS_BEFORE))
def test_on_the_paper_task_the_genes_keep_their_seconds(name):
    """On its own task a shipped config's fractions give exactly the seconds it wrote before:
    the same family, the same gene bounds, bit for bit."""
    config, resolved = load_config(ROOT / "configs" / f"{name}.yaml")
    for key, seconds in SECONDS_BEFORE[name].items():
        assert getattr(config.family, key) == seconds, key
    assert config.family.blend_fraction is None and config.family.blend_fractions is None
    family = config.family
    before = MultiSegment(via_points=family.via_points, via_bounds=family.via_bounds,
                          **SECONDS_BEFORE[name])
    assert config.family_model() == before
    n_joints = config.task_model().n_joints
    for ours, theirs in zip(config.family_model().bounds(n_joints), before.bounds(n_joints)):
        assert np.array_equal(ours, theirs)
    assert resolved["family"]["blend_fractions"] is None   # the saved config holds the seconds


def test_the_torque_limit_belongs_to_the_robot():
    """paper_nsga2_torque_limit.yaml's limits are its inline robot's: another robot takes them
    away (or brings its own)."""
    path = ROOT / "configs" / "paper_nsga2_torque_limit.yaml"
    config, _ = load_config(path)
    assert config.robot.torque_limits == (5.0e-5, 2.2e-5, 3.0e-6)
    assert build_problem(config, threads=1).torque_limits.tolist() == [5.0e-5, 2.2e-5, 3.0e-6]
    robot, task = ELSEWHERE["two_link"]
    other, _ = load_config(path, [("robot", str(robot)), ("task", task)])
    assert build_problem(other, threads=1).torque_limits is None
    robot, task = ELSEWHERE["four_link"]
    four, _ = load_config(path, [("robot", str(robot)), ("task", task)])
    assert build_problem(four, threads=1).torque_limits.tolist() == [1.0, 0.6, 0.3, 0.1]


def test_a_short_task_scales_the_blend_instead_of_refusing_it():
    """The issue's command: the GA config on T = 3 s over 400 steps. The upper bound is T/2, the
    lower one the grid's 10 steps (0.005 T = 0.015 s is shorter than 10 x 7.5 ms)."""
    path = ROOT / "configs" / "paper_ga_multisegment.yaml"
    config, _ = load_config(path, [("task.duration", 3), ("task.steps", 400)])
    assert config.family.blend_bounds == (10 * 3 / 400, 1.5)
    config, _ = load_config(path, [("task.duration", 100.0)])      # 0.005 T is 10 steps
    assert config.family.blend_bounds == (0.5, 50.0)
    config, _ = load_config(path, [("task.duration", 100.0), ("task.steps", 20000)])
    assert config.family.blend_bounds == (0.5, 50.0)                # above the grid's 0.05 s
    bilinear = ROOT / "configs" / "paper_random_bilinear.yaml"
    config, _ = load_config(bilinear, [("task.duration", 3), ("task.steps", 300)])
    assert config.family.blend_duration == 10 * 3 / 300     # 0.032 T = 0.096 s: under 10 steps
    config, _ = load_config(bilinear, [("task.duration", 3), ("task.steps", 400)])
    assert config.family.blend_duration == 0.032 * 3        # over 10 steps of 7.5 ms


def test_seconds_the_user_writes_keep_their_checks():
    """An override in s replaces the file's fractions, and keeps today's refusals."""
    path = ROOT / "configs" / "paper_ga_multisegment.yaml"
    config, _ = load_config(path, [("family.blend_bounds", [0.5, 10.0]), ("task.steps", 400)])
    assert config.family.blend_bounds == (0.5, 10.0)
    with pytest.raises(ConfigError) as error:
        load_config(path, [("task.duration", 3), ("family.blend_bounds", [0.1, 10.0])])
    assert error.value.key == "family.blend_bounds[1]" and "T/2" in error.value.message
    with pytest.raises(ConfigError) as error:
        load_config(path, [("task.steps", 400), ("family.blend_bounds", [0.1, 10.0])])
    assert error.value.key == "family.blend_bounds[0]" and "10 time steps" in error.value.message
    bilinear = ROOT / "configs" / "paper_random_bilinear.yaml"
    config, _ = load_config(bilinear, [("family.blend_duration", 1.0)])
    assert config.family.blend_duration == 1.0


def test_both_ways_at_once_is_one_line_naming_both(tmp_path, capsys):
    text = (ROOT / "configs" / "paper_nsga2.yaml").read_text().replace(
        "family:\n", "family:\n  blend_bounds: [0.1, 10.0]\n")
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "paper.yaml").write_text((ROBOTS / "paper.yaml").read_text())
    path = tmp_path / "both.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(PREFIX) and str(path) in lines[0], lines
    assert "family.blend_fractions" in lines[0] and "family.blend_bounds" in lines[0], lines[0]
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError) as error:     # two overrides: both given, refused too
        load_config(ROOT / "configs" / "paper_random_bilinear.yaml",
                    [("family.blend_duration", 0.5), ("family.blend_fraction", 0.01)])
    assert error.value.key == "family.blend_fraction" and "blend_duration" in error.value.message


def test_a_grid_too_coarse_for_any_blend_names_the_steps():
    path = ROOT / "configs" / "paper_nsga2.yaml"
    with pytest.raises(ConfigError) as error:
        load_config(path, [("task.steps", 15), ("family.via_points", 1)])
    assert error.value.key == "task.steps" and "at least 21" in error.value.message
    with pytest.raises(ConfigError) as error:
        load_config(ROOT / "configs" / "paper_random_bilinear.yaml", [("task.steps", 19)])
    assert error.value.key == "task.steps" and "at least 20" in error.value.message
    load_config(ROOT / "configs" / "paper_random_bilinear.yaml", [("task.steps", 20)])


@pytest.mark.parametrize("key, value, words", [
    ("family.blend_fractions", [0.0, 0.5], "[0]: must be a fraction of T in (0, 1/2]"),
    ("family.blend_fractions", [0.1, 0.6], "[1]: must be a fraction of T in (0, 1/2]"),
    ("family.blend_fractions", [0.3, 0.2], "must be below"),
    ("family.blend_fraction", 0.75, "must be a fraction of T in (0, 1/2]"),
])
def test_fractions_out_of_range_are_refused(key, value, words):
    with pytest.raises(ConfigError) as error:
        load_config(ROOT / "configs" / "paper_nsga2.yaml", [(key, value)])
    assert error.value.key == key and words in error.value.message
