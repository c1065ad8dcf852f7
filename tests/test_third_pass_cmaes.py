"""Issue 18, items 2, 3 and 14: CMA-ES ranks feasibility first whatever the objective's scale,
run extension of a CMA-ES run equals a fresh run or is refused, gene bounds too wide to draw
from are refused.

Item -> tests:
  2: test_cmaes_asks_the_same_genomes_in_any_units_of_the_objective,
     test_no_infeasible_genome_ranks_ahead_of_a_feasible_one_above_a_million,
     test_deb_ranks_orders_feasible_then_violation_then_diverged
  3: test_extending_a_peak_limit_sweep_is_refused_naming_the_budget,
     test_extending_a_cmaes_run_equals_a_run_given_the_budget_from_the_start,
     test_a_restored_strategy_counts_flat_generations_as_the_original
  14: test_gene_bounds_wider_than_a_double_are_refused_without_a_warning
"""
import json
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from search import cli
from search.algorithms import ALGORITHMS
from search.algorithms.constraints import deb_ranks, deb_tiers
from search.config.build import build_problem
from search.runs.checkpoint import decode, encode
from search.config import load_config

from conftest import ROOT


# A heavy arm in a vertical plane: squared torque Q ~ 2.5e5 N^2 m^2 s, and a torque limit on the
# first joint near what gravity needs, so that generations mix feasible and infeasible genomes.
HEAVY = {"name": "heavy",
         "robot": {"masses": [40.0, 20.0], "lengths": [1.0, 0.8], "gravity": 9.81},
         "task": {"start_deg": [-20.0, -20.0], "end_deg": [40.0, 40.0], "duration": 1.0,
                  "steps": 100},
         "family": {"name": "multisegment", "via_points": 1, "blend_bounds": [0.1, 0.5]},
         "table1": {"blend_duration": 0.2},
         "objectives": ["squared_torque", "peak_torque"],
         "algorithm": {"name": "cmaes", "population": 8, "evaluations": 1200, "sigma0": 0.2,
                       "torque_limit": [700.0, 1000.0], "hypervolume_reference": [1e9, 1e4]}}


def heavy(tmp_path, **algorithm):
    data = json.loads(json.dumps(HEAVY))
    data["algorithm"].update(algorithm)
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(data))
    config, _ = load_config(path)
    problem = build_problem(config)
    return problem, ALGORITHMS["cmaes"](*problem.bounds(), config.algorithm, 1,
                                        problem.initial_genome())


def scaled(objectives, factor):
    """What CMA-ES reads of ``objectives``, with the objective in units ``factor`` times
    smaller (the constraints as they were)."""
    return SimpleNamespace(first=objectives.first * factor, second=objectives.second,
                           violation=objectives.violation, feasible=objectives.feasible)


def asked_genomes(problem, algorithm, factor):
    asked, feasible, restarts = [], [], set()
    while not algorithm.done:
        genomes = algorithm.ask()
        objectives = problem.evaluate(genomes)
        algorithm.tell(genomes, scaled(objectives, factor))
        asked.append(genomes)
        feasible.append(objectives.feasible.mean())
        restarts.add((algorithm.stage, algorithm.restart))
    return np.concatenate(asked), np.array(feasible), restarts


@pytest.mark.parametrize("extra", [{}, {"peak_limits": [760.0, 720.0], "restarts": 2}])
def test_cmaes_asks_the_same_genomes_in_any_units_of_the_objective(tmp_path, extra):
    """The same problem with the objective in units 1e-4 and 1e4 times as large (and 1e-12:
    cma's absolute tolerances would stop it early): the search asks the same genomes, bit for
    bit, through restarts (and the sweep's stages); Q reaches 2.5e9 in the larger units, beyond
    any constant penalty."""
    runs = {}
    for factor in (1e-12, 1e-4, 1.0, 1e4):
        problem, algorithm = heavy(tmp_path, **extra)
        runs[factor] = asked_genomes(problem, algorithm, factor)
    asked, feasible, restarts = runs[1.0]
    assert 0 < feasible.mean() < 1                    # both kinds, in most generations
    assert len(restarts) >= 2                         # stop tests were passed and restarted
    for factor in (1e-12, 1e-4, 1e4):
        np.testing.assert_array_equal(runs[factor][0], asked)
        assert runs[factor][2] == restarts


def test_no_infeasible_genome_ranks_ahead_of_a_feasible_one_above_a_million(tmp_path,
                                                                           monkeypatch):
    """Feasible genomes of W from 2e6 to 3e9 against infeasible ones of small W: cma's own
    ordering of each generation (``fit.idx``) puts every feasible one first (by W), then those
    above the stage's peak limit (by excess), then the violators (by violation), then the
    diverged ones."""
    import cma
    problem, algorithm = heavy(tmp_path, peak_limits=[760.0, 720.0])
    orders = []
    original = cma.CMAEvolutionStrategy.tell

    def spy(es, solutions, values, *args, **kwargs):
        original(es, solutions, values, *args, **kwargs)
        orders.append(np.array(es.fit.idx))
    monkeypatch.setattr(cma.CMAEvolutionStrategy, "tell", spy)
    rng = np.random.default_rng(0)
    for _ in range(6):
        genomes = algorithm.ask()
        p = genomes.shape[0]
        kind = rng.permutation(np.arange(p) % 4)      # 0 feasible, 1 over the limit, 2, 3
        work = np.where(kind == 0, rng.uniform(2e6, 3e9, p), rng.uniform(1e-3, 1.0, p))
        limit = algorithm.limits[algorithm.stage]
        peak = np.where(kind == 1, limit * rng.uniform(1.01, 2.0, p), limit * 0.9)
        violation = np.select([kind == 2, kind == 3], [rng.uniform(0.1, 5.0, p), np.inf], 0.0)
        work = np.where(kind == 3, np.nan, work)
        objectives = SimpleNamespace(first=work, second=peak, violation=violation,
                                     feasible=violation == 0)
        algorithm.tell(genomes, objectives)
        order = orders[-1]
        assert (np.diff(kind[order]) >= 0).all(), kind[order]
        for k, values in ((0, work), (1, peak), (2, violation)):
            ranked = values[order][kind[order] == k]
            assert (np.diff(ranked) >= 0).all()
    assert len(orders) == 6


def test_deb_ranks_orders_feasible_then_violation_then_diverged():
    """Dense ranks of Deb's order, two levels of constraints (the first the harder): ties
    share a rank; a NaN or infinite violation, or a feasible genome of NaN value, ranks last."""
    values = np.array([5.0, 1.0, 0.0, 9.0, 2.0, 3.0, np.nan, 1.0, 4.0])
    hard = np.array([0.0, 0.0, 0.3, 0.1, 0.0, np.inf, 0.0, 0.0, np.nan])
    soft = np.array([0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(deb_ranks(values, hard, soft), [1, 0, 4, 3, 2, 5, 5, 0, 5])
    tier, key = deb_tiers(values, hard, soft)
    np.testing.assert_array_equal(tier, [0, 0, 2, 2, 1, 3, 3, 0, 3])
    np.testing.assert_array_equal(key, [5.0, 1.0, 0.3, 0.1, 0.5, 0.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(deb_ranks(-1e9 * values[:2], hard[:2]), [0, 1])


# -- item 3: extending a finished run

BASE = ["run", str(ROOT / "configs/paper_cmaes_multisegment.yaml"), "--set", "task.steps=400",
        "--set", "family.blend_bounds=[0.5, 10.0]", "--set", "algorithm.population=8",
        "--no-plots", "--quiet"]


def files(folder: Path) -> dict:
    """The run's result files (convergence.csv without its wall_time column)."""
    got = {name: (folder / name).read_bytes()
           for name in ("pareto.csv", "best.json", "best_trajectory.csv")}
    rows = (folder / "convergence.csv").read_text().splitlines()
    got["convergence"] = [line.rsplit(",", 1)[0] for line in rows]
    return got


def test_extending_a_peak_limit_sweep_is_refused_naming_the_budget(tmp_path, capsys):
    """A sweep's stages each get evaluations / stages: more evaluations on a finished sweep
    would all go to its last stage, so `--resume` with a larger budget is refused in one line
    (exit 2) and the folder is left as it was."""
    sweep = BASE + ["--set", "algorithm.peak_limits=[2.0e-4, 1.0e-4]", "--out",
                    str(tmp_path / "sweep")]
    assert cli.main(sweep + ["--set", "algorithm.evaluations=64"]) == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "sweep").iterdir() if p.is_file()
              and p.name != ".lock"}
    capsys.readouterr()
    assert cli.main(sweep + ["--set", "algorithm.evaluations=128", "--resume"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "algorithm.evaluations" in err, err
    assert "peak_limits" in err and "Traceback" not in err
    after = {p.name: p.read_bytes() for p in (tmp_path / "sweep").iterdir() if p.is_file()
             and p.name != ".lock"}
    assert after == before
    assert cli.main(sweep + ["--set", "algorithm.evaluations=64", "--resume"]) == 0


@pytest.mark.parametrize("extra", [
    [],                                                          # one restart, no stop
    ["--set", "algorithm.sigma0=1.0e-12", "--set", "algorithm.restarts=3"],  # stops at once
    ["--set", "algorithm.peak_limits=[2.0e-4]"],                 # a sweep of one stage
])
def test_extending_a_cmaes_run_equals_a_run_given_the_budget_from_the_start(tmp_path, extra):
    """`--resume --set algorithm.evaluations=larger` on a finished single-stage CMA-ES run
    gives the files of a run of the larger budget, also when the strategy's stop test fired
    at the last generation of the shorter run (the restart then happens on extension)."""
    out, reference = str(tmp_path / "extended"), str(tmp_path / "reference")
    assert cli.main(BASE + extra + ["--out", out, "--set", "algorithm.evaluations=24"]) == 0
    assert cli.main(BASE + extra + ["--out", out, "--set", "algorithm.evaluations=120",
                                    "--resume"]) == 0
    assert cli.main(BASE + extra + ["--out", reference, "--set",
                                    "algorithm.evaluations=120"]) == 0
    assert files(Path(out)) == files(Path(reference))


def test_a_restored_strategy_counts_flat_generations_as_the_original(tmp_path):
    """A flat objective (every genome alike) makes cma stop after two flat generations
    (``tolflatfitness``), a count its stop test keeps: a strategy restored after one flat
    generation restarts where the original does."""
    problem, original = heavy(tmp_path, torque_limit=None, restarts=3)

    def flat(genomes):
        objectives = problem.evaluate(genomes)
        return SimpleNamespace(first=np.ones(len(genomes)), second=objectives.second,
                               violation=np.zeros(len(genomes)),
                               feasible=np.ones(len(genomes), bool))

    def advance(algorithm, generations):
        asked = []
        for _ in range(generations):
            genomes = algorithm.ask()
            algorithm.tell(genomes, flat(genomes))
            asked.append(genomes)
        return asked

    advance(original, 1)
    _, resumed = heavy(tmp_path, torque_limit=None, restarts=3)
    resumed.restore(decode(json.loads(json.dumps(encode(original.state())))))
    a, b = advance(original, 4), advance(resumed, 4)
    assert original.restart >= 1
    assert [x.shape for x in a] == [x.shape for x in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


# -- item 14: gene bounds whose width overflows a double

def test_gene_bounds_wider_than_a_double_are_refused_without_a_warning(tmp_path, capsys):
    """via_bounds [-1e308, 1e308]: high - low overflows, and uniform draws in it cannot be
    made. Refused at load in one line naming the key (exit 2), with warnings as errors; wide
    bounds that keep the joints within the loader's +-1e5 deg still run."""
    config = ROOT / "configs/paper_random_bilinear.yaml"
    base = ["run", str(config), "--quiet", "--no-plots", "--set", "task.steps=400",
            "--set", "algorithm.evaluations=16", "--set", "algorithm.batch_size=8"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status = cli.main(base + ["--out", str(tmp_path / "wide"), "--set",
                                  "family.via_bounds=[-1.0e+308, 1.0e+308]"])
        err = capsys.readouterr().err
        assert status == 2, err
        assert "family.via_bounds" in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "wide").exists()
        assert cli.main(base + ["--out", str(tmp_path / "fine"), "--set",
                                "family.via_bounds=[-100.0, 100.0]"]) == 0
