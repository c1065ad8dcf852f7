"""Differential evolution (``algorithm.name: de``): its operators, Deb's rules, convergence on
the paper's task, reproducibility and resume, and the commands that draw its folder."""
import json
from pathlib import Path

import numpy as np
import pytest

from search import run
from search.algorithms import ALGORITHMS
from search.algorithms.constraints import deb_not_worse
from search.algorithms.de import distinct_others, reflect
from search.cli import main
from search.config import ConfigError, load_config
from search.config.build import build_problem

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_nsga2.yaml"
#: The paper's task on a coarse grid, DE with a small population.
SMALL = [("algorithm", {"name": "de", "population": 16, "generations": 12,
                        "checkpoint_every": 2}),
         ("task.steps", 200), ("family.blend_bounds", [1.0, 10.0])]


def make(seed=3, extra=()):
    config, _ = load_config(CONFIG, SMALL + list(extra))
    problem = build_problem(config)
    return problem, ALGORITHMS["de"](*problem.bounds(), config.algorithm, seed)


def evolve(problem, algorithm):
    """Run to the end; returns the population's best objective after each generation."""
    best = []
    while not algorithm.done:
        genomes = algorithm.ask()
        algorithm.tell(genomes, problem.evaluate(genomes))
        feasible = algorithm.violation == 0
        best.append(algorithm.values[feasible].min() if feasible.any() else np.inf)
    return best


def test_distinct_others_are_distinct_and_never_the_target():
    rng = np.random.default_rng(0)
    picks = distinct_others(rng, 5, 3)
    assert picks.shape == (5, 3)
    for i, row in enumerate(picks):
        assert len(set(row.tolist()) | {i}) == 4
    # Uniform over the others: every index but the target is drawn, about equally often.
    many = np.concatenate([distinct_others(rng, 6, 3)[0] for _ in range(3000)])
    assert not (many == 0).any()
    assert np.bincount(many, minlength=6)[1:].min() > 0.9 * len(many) / 5


def test_reflection_keeps_genes_in_bounds():
    low, high = np.array([0.0, -1.0]), np.array([1.0, 1.0])
    genes = np.array([[-0.25, 1.5], [1.25, -3.5], [0.5, 0.0]])
    np.testing.assert_allclose(reflect(genes, low, high), [[0.25, 0.5], [0.75, 0.5],
                                                          [0.5, 0.0]])


def test_deb_not_worse_is_deb_order():
    """Feasible beats infeasible whatever the values; of two infeasible the smaller violation;
    of two feasible the smaller value; ties are not worse."""
    values = np.array([5.0, 1.0, 1.0, 2.0, 3.0])
    violation = np.array([0.0, 0.5, 0.2, 0.0, 0.0])
    other_values = np.array([1.0, 0.0, 9.0, 1.0, 3.0])
    other_violation = np.array([0.1, 0.0, 0.3, 0.0, 0.0])
    np.testing.assert_array_equal(
        deb_not_worse(values, violation, other_values, other_violation),
        [True, False, True, False, True])


def test_de_lowers_the_work_and_beats_random_search_at_equal_budget():
    """On the paper's task the best W of the population never rises and falls well below the
    first generation's; with as many evaluations, random search's best is higher."""
    problem, algorithm = make(seed=1, extra=[("algorithm.generations", 30)])
    best = evolve(problem, algorithm)
    assert all(b <= a for a, b in zip(best, best[1:]))
    assert best[-1] < 0.2 * best[0]
    budget = algorithm.told
    config, _ = load_config(CONFIG, SMALL[1:] + [("algorithm", {
        "name": "random", "evaluations": budget, "batch_size": budget})])
    genomes = ALGORITHMS["random"](*problem.bounds(), config.algorithm, 1).ask()
    drawn = problem.evaluate(genomes)
    assert best[-1] < 0.8 * drawn.first[drawn.feasible].min()


def test_de_respects_a_torque_limit_by_debs_rules():
    """With a torque limit most of the first generation breaks, no slot of the population ever
    gets worse by Deb's rules, and the final population's best is feasible."""
    problem, algorithm = make(seed=2, extra=[("algorithm.torque_limit", [2e-4, 1e-4, 2e-5])])
    genomes = algorithm.ask()
    algorithm.tell(genomes, problem.evaluate(genomes))
    assert (algorithm.violation > 0).any()
    while not algorithm.done:
        before = (algorithm.values.copy(), algorithm.violation.copy())
        genomes = algorithm.ask()
        algorithm.tell(genomes, problem.evaluate(genomes))
        assert deb_not_worse(algorithm.values, algorithm.violation, *before).all()
    assert (algorithm.violation == 0).any()
    low, high = problem.bounds()
    assert ((algorithm.genomes >= low) & (algorithm.genomes <= high)).all()


def test_f_and_cr_are_des_own_keys():
    """F and CR live in DE's parameters, are checked, and only DE's configs list them."""
    config, resolved = load_config(CONFIG, SMALL + [("algorithm.F", 0.7),
                                                    ("algorithm.CR", 0.3)])
    assert (config.algorithm.F, config.algorithm.CR) == (0.7, 0.3)
    assert list(resolved["algorithm"])[-2:] == ["F", "CR"]
    _, algorithm = make(extra=[("algorithm.F", 0.7)])
    assert algorithm.parameters.F == 0.7 and algorithm.parameters.CR == 0.9
    assert "F" not in load_config(CONFIG)[1]["algorithm"]
    for key, value, words in (("algorithm.F", 2.5, "at most 2"),
                              ("algorithm.CR", 1.5, "[0, 1]"),
                              ("algorithm.population", 3, "at least 4")):
        with pytest.raises(ConfigError) as error:
            load_config(CONFIG, SMALL + [(key, value)])
        assert error.value.key == key and words in error.value.message
    with pytest.raises(ConfigError) as error:
        load_config(CONFIG, [("algorithm.F", 0.7)])
    assert error.value.key == "algorithm.F"
    assert "does not apply to algorithm nsga2 (read by de)" in str(error.value)


def small_run(out, **overrides):
    pairs = {"plots": False, **dict(SMALL[1:]), "algorithm.name": "de",
             "algorithm.population": 12, "algorithm.generations": 6,
             "algorithm.checkpoint_every": 2, **overrides}
    return run(CONFIG, out, progress=False, overrides=pairs)


def test_de_runs_are_reproducible_and_resume_equals_uninterrupted(tmp_path):
    """Two runs of one seed write identical results; a finished run of 3 generations resumed
    to 6 (from its checkpoint) writes those of a run of 6 from the start."""
    small_run(tmp_path / "a")
    small_run(tmp_path / "b")
    small_run(tmp_path / "short", **{"algorithm.generations": 3})
    run(CONFIG, tmp_path / "short", progress=False, resume=True, overrides={
        "plots": False, **dict(SMALL[1:]), "algorithm.name": "de", "algorithm.population": 12,
        "algorithm.generations": 6, "algorithm.checkpoint_every": 2})
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        reference = (tmp_path / "a" / name).read_text()
        assert (tmp_path / "b" / name).read_text() == reference, name
        assert (tmp_path / "short" / name).read_text() == reference, name
    best = json.loads((tmp_path / "a" / "best.json").read_text())
    assert best["evaluations"] == 12 * 7


def test_plot_and_report_of_a_de_folder(tmp_path, capsys):
    """search plot draws a DE run's figures, report.md and report.html."""
    small_run(tmp_path / "run")
    assert main(["plot", str(tmp_path / "run"), "--no-animation", "--quiet"]) == 0
    report = (tmp_path / "run" / "report.md").read_text()
    assert "de (population 12, 6 generations)" in report
    assert (tmp_path / "run" / "report.html").stat().st_size > 1000
    assert (tmp_path / "run" / "plots" / "convergence.png").exists()
