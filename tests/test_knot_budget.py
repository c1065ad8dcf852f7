"""The dense family's ``knot_budget``: knots over all joints, so that the front config gives an
arm of few joints more knots a joint (its lowest peak switches torques between them) at the
cost of a program on a larger arm. Resolved once, when the config loads: each joint gets
budget / J knots rounded up, at least ``knots``, at most what the task's grid resolves (never a
refusal for a value the user did not write), and a saved config loads to the same knots."""
import pytest
import yaml

from search.config import ConfigError, load_config
from search.trajectories.checks import _budgeted_knots

from conftest import ROOT

TWO_LINK_VERTICAL = {"name": "two_link_vertical", "masses": [1.2, 0.8],
                     "lengths": [0.30, 0.25], "gravity": 9.81}
TWO_LINK_TASK = {"start_deg": [-80, 20], "end_deg": [30, 40], "duration": 1.5, "steps": 300}


def front(tmp_path, robot=None, task=None, overrides=()):
    """The shipped front config, with only robot and task changed (None: as shipped)."""
    data = yaml.safe_load((ROOT / "configs" / "paper_spline_front.yaml").read_text())
    data["robot"] = robot or str(ROOT / "configs" / data["robot"])
    if task is not None:
        data["task"] = task
    path = tmp_path / "front.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_config(path, list(overrides))[0], path


def test_the_front_config_gives_a_two_link_arm_48_knots_and_three_links_32(tmp_path):
    two, _ = front(tmp_path, TWO_LINK_VERTICAL, TWO_LINK_TASK)
    assert (two.family.knots, two.family.knot_budget) == (48, 96)
    three, _ = front(tmp_path)
    assert three.family.knots == 32
    four, _ = front(tmp_path, str(ROOT / "configs" / "robots" / "four_link_payload.yaml"),
                    {"start_deg": [-30, 60, 30, -20], "end_deg": [90, -30, 40, 20],
                     "duration": 3.0, "steps": 600})
    assert four.family.knots == 32                      # at least knots


def test_a_budget_past_the_grid_gets_the_most_knots_it_resolves(tmp_path):
    """On 300 steps of 1.5 s, 4x denser at the ends, the shortest interval of 2 steps (0.01 s)
    holds 59 knots and not 60; a budget of 10^9 gets them too (by bisection: a loop over the
    budget would not end in the suite's time)."""
    from search.trajectories.dense import dense_knot_times
    import numpy as np

    def shortest(k):
        return np.diff(dense_knot_times(1.5, k, 4.0)).min()

    assert shortest(59) >= 0.01 > shortest(60)
    for budget in (120, 10**9):
        config, _ = front(tmp_path, TWO_LINK_VERTICAL, TWO_LINK_TASK,
                          [("family.knot_budget", budget)])
        assert config.family.knots == 59


def test_a_saved_config_loads_to_the_same_knots(tmp_path):
    """A run folder's config.yaml (the resolved config, as the run directory writes it) holds
    the resolved knots beside the budget, and loads to them."""
    from search.results.folder import plain
    data = yaml.safe_load((ROOT / "configs" / "paper_spline_front.yaml").read_text())
    data.update(robot=TWO_LINK_VERTICAL, task=TWO_LINK_TASK)
    path = tmp_path / "front.yaml"
    path.write_text(yaml.safe_dump(data))
    config, resolved = load_config(path)
    saved = tmp_path / "saved.yaml"
    saved.write_text(yaml.safe_dump(plain(resolved), sort_keys=False))
    assert yaml.safe_load(saved.read_text())["family"]["knots"] == 48
    again, _ = load_config(saved)
    assert again.family == config.family


def test_budgeted_knots_exact_cases():
    assert _budgeted_knots(96, 2, 32, lambda k: True) == 48
    assert _budgeted_knots(97, 2, 32, lambda k: True) == 49        # rounded up
    assert _budgeted_knots(96, 4, 32, lambda k: True) == 32        # at least knots
    assert _budgeted_knots(96, 1, 32, lambda k: k <= 70) == 70      # the most that fits
    assert _budgeted_knots(96, 1, 32, lambda k: k <= 32) == 32


def test_a_budget_on_another_family_is_refused_naming_it(tmp_path):
    path = tmp_path / "spline.yaml"
    path.write_text("family: {name: spline, knot_budget: 96}\nalgorithm: {name: cmaes}\n")
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert error.value.key == "family.knot_budget"


def test_a_budget_too_costly_for_a_generation_is_refused_naming_it(tmp_path, capsys):
    """On the paper's 2000-step task a budget of 10^30 resolves to the grid's most knots, whose
    generation would take minutes: refused in one line naming family.knot_budget (the key the
    user wrote, not the knots it set), exit 2, no folder made."""
    from search.cli import main
    out = tmp_path / "run"
    capsys.readouterr()
    status = main(["run", str(ROOT / "configs" / "paper_spline_front.yaml"), "--out", str(out),
                   "--set", "family.knot_budget=1e30", "--quiet", "--no-plots"])
    error = capsys.readouterr().err.strip()
    assert status == 2 and len(error.splitlines()) == 1, error
    assert ": family.knot_budget: " in error and "Traceback" not in error
    assert not out.exists()
