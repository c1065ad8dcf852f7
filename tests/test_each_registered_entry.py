"""Every entry of the registries, by name: each algorithm with each trajectory family runs in a
tiny budget and its folder loads and plots; each objective can be chosen.

The tests iterate ``ALGORITHMS``, ``FAMILIES`` and ``OBJECTIVES`` as mappings of names, so a new
entry is tested without a line here. The budget is passed as shared overrides: each applies where
the config reads it (``population`` to the GA, ``evaluations`` to CMA-ES, ...).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import search
from search.algorithms import ALGORITHMS
from search.config import ConfigError, load_config
from search.config.build import build_problem
from search.dynamics.measures import DEFAULT_OBJECTIVES, OBJECTIVES
from search.trajectories.registry import FAMILIES

from conftest import ROOT, cli, strict_json

BASE = ROOT / "configs" / "paper_nsga2.yaml"
#: A budget of tens of evaluations on a coarse grid (blends of at least 10 time steps).
TINY = [("task.steps", 400), ("family.blend_bounds", [0.5, 10.0]),
        ("algorithm.population", 8), ("algorithm.generations", 2),
        ("algorithm.evaluations", 24), ("algorithm.batch_size", 8)]
#: A reference point beyond any front of these runs, for every pair of objectives (J, Nm, ...).
REFERENCE = ("algorithm.hypervolume_reference", [1.0e3, 1.0e3])


def tiny_config(folder: Path, algorithm: str, family: str, *overrides):
    """The paper's task with ``algorithm`` and ``family`` at their defaults, on a tiny budget
    (written into ``folder``: the budget applies to the sections as the file gives them)."""
    data = yaml.safe_load(BASE.read_text())
    data.update(algorithm={"name": algorithm}, family={"name": family})
    if isinstance(data.get("robot"), str):      # a robot file, relative to the config's folder
        data["robot"] = str(BASE.parent / data["robot"])
    path = folder / f"{algorithm}_{family}.yaml"
    path.write_text(yaml.safe_dump(data))
    config, _ = load_config(path, list(overrides), shared=TINY)
    return config


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_each_algorithm_with_each_family_runs(tmp_path, algorithm, family):
    """A run of every (algorithm, family) pair ends with a finite best and a front, its folder
    marked completed."""
    out = tmp_path / "run"
    result = search.run(tiny_config(tmp_path, algorithm, family), out, progress=False,
                        plots=False)
    assert result.best_genome is not None and len(result.front_genomes) >= 1
    best = strict_json((out / "best.json").read_text())
    assert math.isfinite(best["total_work"]) and best["total_work"] > 0
    assert json.loads((out / "manifest.json").read_text())["completed"]


#: Each algorithm and each family once (drawing a folder takes seconds): the k-th algorithm
#: with the k-th family, the shorter list taken round again.
COVERING = [(list(ALGORITHMS)[k % len(ALGORITHMS)], list(FAMILIES)[k % len(FAMILIES)])
            for k in range(max(len(ALGORITHMS), len(FAMILIES)))]


@pytest.mark.parametrize("algorithm, family", COVERING)
def test_each_algorithm_and_each_family_loads_and_plots(tmp_path, capsys, algorithm, family):
    """`search plot` reads the folder of a run of each algorithm and of each family back and
    draws its figures and reports."""
    out = tmp_path / "run"
    search.run(tiny_config(tmp_path, algorithm, family), out, progress=False, plots=False)
    status, _, err = cli(capsys, "plot", out, "--no-animation")
    assert status == 0, err
    assert len(list((out / "plots").glob("*.png"))) >= 2, "the run's figures"
    assert (out / "report.md").is_file() and (out / "report.html").is_file()


def chosen_pair(folder: Path, name: str):
    """The config of a tiny NSGA-II run with objective ``name`` first, or, where it may not come
    first, second (beside one of the default pair)."""
    first, second = DEFAULT_OBJECTIVES
    pairs = [(name, second if name != second else first), (first if name != first else second,
                                                           name)]
    errors = []
    for pair in pairs:
        try:
            return tiny_config(folder, "nsga2", "multisegment", ("objectives", list(pair)),
                               REFERENCE)
        except ConfigError as error:
            errors.append(str(error))
    pytest.fail(f"objective {name!r} cannot be chosen: {errors}")


@pytest.mark.parametrize("name", list(OBJECTIVES))
def test_each_objective_can_be_chosen(tmp_path, name):
    """A front (NSGA-II) with each objective: the run completes, and pareto.csv's columns are
    the chosen objectives' totals of its genomes, in the order chosen."""
    config = chosen_pair(tmp_path, name)
    assert name in config.objectives
    result = search.run(config, tmp_path / "run", progress=False, plots=False)
    assert result.front_objectives.shape[1] == 2
    assert np.isfinite(result.front_objectives).all()
    computed = build_problem(config).evaluate(result.front_genomes)
    for k, objective in enumerate(config.objectives):
        np.testing.assert_array_equal(result.front_objectives[:, k], computed.total(objective))
