"""The README's numbers are the code's: the cheap examples it quotes are run here and every figure
it gives for them is formatted as the README prints it and looked for in the README's text.

A change of the code that moves a quoted number fails here until the README says the new one;
a README edit that quotes a number the code does not give fails too.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import search
from search.dynamics import paper
from search.dynamics.bound import potential_energy_change
from search.config import load_config
from search.results.reader import knee_index, technique_motions
from search.trajectories.paper_table import compute_table1
from search.runs.table1 import table1_markdown

from conftest import ROOT

CONFIGS = ROOT / "configs"


def readme_text() -> str:
    """The README with every run of white space made one space (its paragraphs are wrapped)."""
    return " ".join((ROOT / "README.md").read_text().split())


def assert_quoted(quotes: list[str]) -> None:
    text = readme_text()
    missing = [quote for quote in quotes if " ".join(quote.split()) not in text]
    assert not missing, f"the README does not say (or no longer says) {missing}"


def run_example(tmp_path: Path, name: str, **overrides):
    out = tmp_path / (name + "".join(f"-{key}" for key in overrides))
    result = search.run(CONFIGS / f"{name}.yaml", out, progress=False, plots=False,
                        overrides=overrides)
    config, _ = load_config(CONFIGS / f"{name}.yaml", list(overrides.items()))
    front = result.front_objectives
    return result, config, front


def technique_works(config) -> dict[str, float]:
    return {name: motion.total_work for name, motion in technique_motions(config).items()}


def technique_peaks(config) -> dict[str, float]:
    return {name: motion.max_peak for name, motion in technique_motions(config).items()}


def test_table1_as_printed_is_the_readmes():
    """The rows `search run configs/paper_table1.yaml` prints are the README's, cell by cell."""
    config, _ = load_config(CONFIGS / "paper_table1.yaml")
    rows = compute_table1(config.robot_model(), config.task_model(), config.table1.blend_duration,
                          np.radians(config.table1.bilinear_midpoint_deg))
    printed = table1_markdown(rows, config.table1.blend_duration, config.task.steps)
    table = [line for line in printed.splitlines() if line.startswith("|") or line.startswith("[")]
    readme = (ROOT / "README.md").read_text().splitlines()
    assert len(table) == 2 + len(paper.TABLE1) + 1
    for line in table:
        assert line in readme, f"README's Table 1 lacks the printed line {line!r}"


def test_two_link_example_numbers(tmp_path):
    result, config, front = run_example(tmp_path, "two_link_front")
    low_work, low_peak = front[0], front[np.argmin(front[:, 1])]
    knee = front[knee_index(front)]
    works = technique_works(config)
    bound = result.best["work_lower_bound"]
    blend = result.best["genes"]["blend_duration"]
    assert_quoted([
        f"runs from W = {low_work[0]:.3f} J at {low_work[1]:.3f} Nm to {low_peak[1]:.3f} Nm at "
        f"{low_peak[0]:.2f} J, knee at ({knee[0]:.3f} J, {knee[1]:.3f} Nm)",
        f"needs {1 - low_work[0] / min(works.values()):.0%} less work",
        f"(cos_var {works['cos_var']:.3f} J, linear {works['linear']:.3f} J)",
        f"W is {low_work[0] / bound:.1f} times the lower bound of {bound:.3f} J",
        f"({blend:.1f} s of {config.task.duration:g} s)",
    ])


def test_four_link_example_numbers(tmp_path):
    result, config, front = run_example(tmp_path, "four_link_front")
    loose, _, loose_front = run_example(tmp_path, "four_link_front",
                                        **{"robot.torque_limits": None})
    low_work, low_peak = front[0], front[np.argmin(front[:, 1])]
    works, peaks = technique_works(config), technique_peaks(config)
    bound = result.best["work_lower_bound"]
    best_technique = "linear"        # bilinear's midpoint is on linear's line here: a tie
    assert works["linear"] <= min(works.values()) * (1 + 1e-12)
    assert front[:, 1].max() < min(peaks.values())   # "every front point has a lower peak"
    assert_quoted([
        f"from W = {low_work[0]:.3f} J at {low_work[1]:.3f} Nm to {low_peak[0]:.3f} J at "
        f"{low_peak[1]:.3f} Nm",
        f"the search reaches {loose_front[0, 0]:.3f} J at {loose_front[0, 1]:.3f} Nm",
        f"exceed that limit ({min(peaks.values()):.2f} to {max(peaks.values()):.2f} Nm)",
        f"the low-work end {1 - low_work[0] / works[best_technique]:.0%} less work than the best "
        f"({best_technique}, {works[best_technique]:.2f} J)",
        f"W is {low_work[0] / bound:.2f} times the bound of {bound:.3f} J",
    ])


def test_vertical_example_numbers(tmp_path):
    result, config, front = run_example(tmp_path, "paper_vertical_front")
    low_work, low_peak = front[0], front[np.argmin(front[:, 1])]
    lift = potential_energy_change(config.robot_model(), config.task_model())
    works = technique_works(config)
    assert_quoted([
        f"gains ΔV = {lift:.3f} J of potential energy",
        f"spends {low_work[0]:.3f} J, within {low_work[0] / lift - 1:.1%} of ΔV",
        f"techniques need {min(works.values()):.3f} to {max(works.values()):.3f} J",
        f"at the start posture ({low_work[1]:.3f} Nm)",
        f"trading W up to {low_peak[0]:.2f} J buys only {1 - low_peak[1] / low_work[1]:.0%} "
        f"lower peaks ({low_peak[1]:.3f} Nm)",
    ])


def test_the_quoted_bound_of_the_paper_task():
    from search.dynamics.bound import work_lower_bound
    config, _ = load_config(CONFIGS / "paper_table1.yaml")
    bound = work_lower_bound(config.robot_model(), config.task_model())
    quote = f"For the paper's task the floor is {bound.bound:.3e} J".replace("e-0", "e-")
    assert_quoted([quote])


def test_the_readmes_experiment_file_loads_and_makes_the_runs_it_says(tmp_path):
    """The experiment file shown under Batches is a valid one, of as many runs as the README
    counts."""
    from search.runs.batch import plan
    from search.config import load_experiment
    text = (ROOT / "README.md").read_text()
    block = text[text.index("name: budgets"):]
    block = block[:block.index("```")]
    (tmp_path / "experiments").mkdir()
    (tmp_path / "configs").symlink_to(CONFIGS)
    path = tmp_path / "experiments" / "budgets.yaml"
    path.write_text(block)
    runs = plan(load_experiment(path), tmp_path / "out")
    assert_quoted([f"= {len(runs)} runs"])


RESULTS = ROOT / "results"


def committed_front(name: str) -> np.ndarray:
    """The committed front of results/<name>/ (pareto.csv's objectives), by increasing work."""
    from search.results.files import read_csv
    rows = read_csv(RESULTS / name / "pareto.csv")
    return np.array([[float(r["work"]), float(r["peak_torque"])] for r in rows])


@pytest.mark.parametrize("name", ["ur5_front", "panda_front"])
def test_real_arm_examples_quote_their_committed_fronts(name):
    """The UR5 and Panda sections quote the fronts committed under results/ (the runs take
    minutes, so they are read, not re-run) and the potential energy their tasks gain."""
    pytest.importorskip("pinocchio", reason="the urdf extra: pip install -e '.[urdf]'")
    import json
    front = committed_front(name)
    best = json.loads((RESULTS / name / "best.json").read_text())
    assert front[0, 0] == best["total_work"]
    low_work, low_peak = front[0], front[np.argmin(front[:, 1])]
    config, _ = load_config(CONFIGS / f"{name}.yaml")
    lift = potential_energy_change(config.robot_model(), config.task_model())
    assert_quoted([
        f"`{name}`: {len(front)} points from W = {low_work[0]:.2f} J at {low_work[1]:.1f} Nm "
        f"to {low_peak[1]:.1f} Nm at {low_peak[0]:.1f} J",
        f"gains ΔV = {lift:.2f} J of potential energy",
        f"within {low_work[0] / lift - 1:.1%} of ΔV",
        f"{best['evaluations']} evaluations",
    ])
