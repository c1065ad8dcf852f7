"""Every registered algorithm: ask/tell, plain-data state, and resume that is exact.

Each test iterates over the registry, so a new algorithm is tested by default.
"""
import json

import numpy as np
import pytest

from search.algorithms import ALGORITHMS
from search.config.build import build_problem
from search.runs.checkpoint import decode, encode
from search.runs.runner import evaluate_for
from search.config import load_config

from conftest import ROOT

SMALL = [("task.steps", 200), ("family.blend_bounds", [1.0, 10.0]),
         ("algorithm.population", 8), ("algorithm.generations", 50),
         ("algorithm.evaluations", 400), ("algorithm.batch_size", 8)]


def make(name, seed=3, extra=()):
    """The paper's task on a coarse grid, with a small budget for algorithm ``name``."""
    config, _ = load_config(ROOT / "configs/paper_nsga2.yaml",
                            [("algorithm", {"name": name})] + list(extra), shared=SMALL)
    problem = build_problem(config)
    algorithm = ALGORITHMS[name](*problem.bounds(), config.algorithm, seed,
                                 problem.initial_genome())
    return problem, algorithm


def advance(problem, algorithm, generations):
    asked = []
    for _ in range(generations):
        genomes = algorithm.ask()
        asked.append(genomes)
        algorithm.tell(genomes, evaluate_for(algorithm, problem, genomes))
    return asked


def plain_round_trip(state):
    """What a checkpoint file does to a state: JSON text and back."""
    return decode(json.loads(json.dumps(encode(state))))


CASES = [(name, ()) for name in ALGORITHMS] + [
    ("cmaes", (("algorithm.peak_limits", [1e-4, 5e-5]), ("algorithm.evaluations", 200))),
    ("cmaes", (("algorithm.restarts", 3), ("algorithm.sigma0", 1e-9))),   # restarts at once
]


@pytest.mark.parametrize("name, extra", CASES)
def test_restored_state_continues_exactly(name, extra):
    """state() -> JSON -> restore() on a fresh instance, then the next generations are the
    same genomes, bit for bit, as those of the instance never stopped."""
    problem, original = make(name, extra=extra)
    advance(problem, original, 4)
    state = plain_round_trip(original.state())
    _, resumed = make(name, extra=extra)
    resumed.restore(state)
    for a, b in zip(advance(problem, original, 5), advance(problem, resumed, 5)):
        np.testing.assert_array_equal(a, b)
    assert original.generation == resumed.generation
    assert original.done == resumed.done


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_restore_sets_both_generators(name):
    """After restore, the numpy Generator and the private Python random state are the saved
    ones exactly (a restore that forgot either fails here), whatever the fresh seed drew."""
    problem, original = make(name, seed=1)
    advance(problem, original, 3)
    state = plain_round_trip(original.state())
    _, other = make(name, seed=99)
    other.restore(state)
    assert other.rng.bit_generator.state == original.rng.bit_generator.state
    assert other.random_state[0] == original.random_state[0]


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_a_state_is_plain_data(name):
    """The state survives JSON: only numbers, strings, lists, dicts and arrays."""
    problem, algorithm = make(name)
    advance(problem, algorithm, 2)
    text = json.dumps(encode(algorithm.state()))
    assert "pickle" not in text and len(text) < 2_000_000


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_the_same_seed_asks_the_same_and_another_seed_differs(name):
    """Seeded: two instances of one seed ask identical generations; another seed does not."""
    problem, first = make(name, seed=5)
    _, second = make(name, seed=5)
    _, third = make(name, seed=6)
    a, b, c = (advance(problem, x, 3) for x in (first, second, third))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    if not ALGORITHMS[name].deterministic:   # slp draws nothing: every seed asks the same
        assert any(not np.array_equal(x, z) for x, z in zip(a, c))


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_asked_genomes_stay_in_bounds(name):
    problem, algorithm = make(name)
    low, high = problem.bounds()
    for genomes in advance(problem, algorithm, 4):
        assert ((genomes >= low) & (genomes <= high)).all()


def test_cmaes_sweep_visits_every_peak_limit_and_meets_them():
    """A constraint sweep runs one stage per limit, loosest first; its last stage's best genome
    keeps its peak torque under the tightest limit."""
    limits = [2e-4, 8e-5]
    problem, algorithm = make("cmaes", extra=[("algorithm.peak_limits", limits),
                                              ("algorithm.evaluations", 1200)])
    stages = set()
    while not algorithm.done:
        stages.add(algorithm.stage)
        advance(problem, algorithm, 1)
    assert stages == {0, 1} and algorithm.limits == sorted(limits, reverse=True)
    x, fitness = algorithm.stage_best
    best = problem.evaluate(algorithm.low + x * (algorithm.high - algorithm.low))
    assert best.feasible[0] and best.second[0] <= limits[1]
    assert fitness == pytest.approx(best.first[0])


def test_cmaes_leaves_numpy_global_random_state_alone():
    """cma is given the run's Generator: the global numpy state is untouched by a run."""
    before = np.random.get_state()[1].copy()
    problem, algorithm = make("cmaes")
    advance(problem, algorithm, 3)
    np.testing.assert_array_equal(np.random.get_state()[1], before)


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_an_algorithm_holds_exactly_its_own_parameters(name):
    """Each algorithm's parameter dataclass: its fields are its ``keys``, each an ``algorithm``
    key of the config, filled with the config's values, and nothing else (no other algorithm's
    settings, no raw config)."""
    import dataclasses
    from search.config import AlgorithmConfig
    cls = ALGORITHMS[name]
    fields = {f.name for f in dataclasses.fields(cls.Parameters)}
    assert fields == cls.keys
    section = AlgorithmConfig.layout({"name": name})
    assert fields <= {f.name for f in dataclasses.fields(section)}
    config = dataclasses.replace(section(), name=name, population=8, evaluations=16,
                                 batch_size=4, generations=1)
    algorithm = cls(np.zeros(3), np.ones(3), config, 0)
    assert type(algorithm.parameters) is cls.Parameters
    assert {f: getattr(algorithm.parameters, f) for f in fields} == {
        f: getattr(config, f) for f in fields}
    assert not hasattr(algorithm, "config")


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_runs_in_threads_draw_only_from_their_own_generators(name):
    """Two runs in two threads at once, beside a thread drawing from the global ``random`` (as
    a Dask worker's event loop does), ask exactly what each asks alone."""
    import random
    import sys
    import threading

    def asked(seed):
        problem, algorithm = make(name, seed=seed)
        return np.concatenate(advance(problem, algorithm, 12))

    alone = {seed: asked(seed) for seed in (1, 2)}
    stop, together = threading.Event(), {}

    def noise():
        while not stop.is_set():
            random.random()
            random.choice([1, 2, 3])

    workers = [threading.Thread(target=lambda s=s: together.__setitem__(s, asked(s)))
               for s in (1, 2)]
    drawer = threading.Thread(target=noise)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)       # switch threads every few bytecodes: interleave them
    try:
        drawer.start()
        for worker in workers:
            worker.start()
        for worker in workers:
            worker.join()
    finally:
        stop.set()
        drawer.join()
        sys.setswitchinterval(interval)
    for seed in (1, 2):
        np.testing.assert_array_equal(together[seed], alone[seed])
