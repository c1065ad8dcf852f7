"""Deb's rules: a feasible genome beats an infeasible one, the smaller violation beats the larger,
feasible genomes compare by their objectives; in the GA's tournaments and elitism, in NSGA-II's
tournaments and sort, and in whole runs."""
import itertools

import numpy as np
import pytest
from deap import creator, tools

from search.algorithms import ALGORITHMS
from search.algorithms.constraints import ConstrainedFitness, constrained_dominance
from search.algorithms.deap_setup import clone, make_individuals, own_random, set_fitness
from search.algorithms.nondominated import select_nsga2
from search.config import load_config
from search.problem.archive import Archive
from search.config.build import build_problem
from search.runs.runner import one_generation

from conftest import ROOT


def individuals(values, violation, kind=None):
    values = np.asarray(values, dtype=float)
    kind = kind or (creator.WorkPeakIndividual if values.shape[1] == 2 else creator.WorkIndividual)
    population = make_individuals(np.arange(len(values), dtype=float)[:, None], kind)
    set_fitness(population, values, np.asarray(violation, dtype=float))
    return population


def test_the_three_rules_case_by_case():
    feasible_bad, feasible_good, slightly, badly = individuals(
        [[5.0, 5.0], [1.0, 1.0], [0.1, 0.1], [0.0, 0.0]], [0.0, 0.0, 0.5, 2.0])
    f = {n: i.fitness for n, i in zip(("bad", "good", "slightly", "badly"),
                                       (feasible_bad, feasible_good, slightly, badly))}
    assert f["good"].dominates(f["bad"]) and not f["bad"].dominates(f["good"])   # Pareto
    assert f["bad"].dominates(f["slightly"])           # feasible beats infeasible, whatever W
    assert f["slightly"].dominates(f["badly"])          # smaller violation
    assert not f["badly"].dominates(f["slightly"]) and not f["slightly"].dominates(f["bad"])
    twin = individuals([[9.0, 9.0]], [0.5])[0].fitness   # equal violation: neither dominates
    assert not twin.dominates(f["slightly"]) and not f["slightly"].dominates(twin)
    assert f["good"] > f["bad"] > f["slightly"] > f["badly"]       # the GA's ordering
    assert sorted([f["badly"], f["good"], f["slightly"], f["bad"]]) == [
        f["badly"], f["slightly"], f["bad"], f["good"]]


def test_constrained_dominance_is_the_fitness_dominates_for_every_pair():
    rng = np.random.default_rng(3)
    values = rng.integers(0, 3, size=(30, 2)) * 0.5
    violation = np.where(rng.random(30) < 0.5, 0.0, rng.integers(1, 4, size=30) * 0.25)
    population = individuals(values, violation)
    matrix = constrained_dominance(values, violation)
    for i, j in itertools.product(range(30), repeat=2):
        assert matrix[i, j] == population[i].fitness.dominates(population[j].fitness)


def test_all_feasible_is_plain_pareto_dominance():
    rng = np.random.default_rng(4)
    values = rng.random((25, 2))
    np.testing.assert_array_equal(constrained_dominance(values, np.zeros(25)),
                                  constrained_dominance(values))
    for k in (0, 7, 25):
        chosen, crowding = select_nsga2(values, k, np.zeros(25))
        plain, plain_crowding = select_nsga2(values, k)
        assert chosen.tolist() == plain.tolist()
        np.testing.assert_array_equal(crowding, plain_crowding)


@pytest.mark.parametrize("seed", range(4))
def test_vectorized_selection_equals_deap_on_constrained_fitnesses(seed):
    """select_nsga2 with violations makes the choices DEAP's own selNSGA2 makes on
    ConstrainedFitness individuals (its sort calls their ``dominates``): order and crowding."""
    rng = np.random.default_rng(seed)
    for trial in range(40):
        size = int(rng.integers(1, 40))
        values = (rng.integers(0, 5, size=(size, 2)) * 0.3 if trial % 2
                  else rng.random((size, 2)))
        violation = np.where(rng.random(size) < 0.6, 0.0,
                             rng.integers(1, 4, size=size) * 0.1 if trial % 3
                             else rng.random(size))
        k = int(rng.integers(0, size + 1))
        chosen_deap = tools.selNSGA2(individuals(values, violation), k)
        chosen, crowding = select_nsga2(values, k, violation)
        assert chosen.tolist() == [int(c[0]) for c in chosen_deap]
        np.testing.assert_array_equal(crowding[chosen],
                                      [c.fitness.crowding_dist for c in chosen_deap])


def test_selection_keeps_every_feasible_genome_before_any_infeasible():
    values = np.array([[9.0, 9.0], [0.0, 0.0], [8.0, 1.0], [0.0, 0.1], [1.0, 8.0]])
    violation = np.array([0.0, 3.0, 0.0, 1.0, 0.0])
    chosen, _ = select_nsga2(values, 4, violation)
    assert set(chosen[:3].tolist()) == {0, 2, 4} and chosen[3] == 3


def test_tournaments_prefer_feasible_then_smaller_violation():
    """selTournament (the GA) and selTournamentDCD (NSGA-II) on a feasible genome with a poor
    W against infeasible ones with a better W: the feasible one wins every tournament it is
    in."""
    import random
    population = individuals([[5.0], [1.0], [0.5]], [0.0, 0.2, 0.1])
    state = [random.Random(0).getstate()]
    replay = random.Random()
    replay.setstate(state[0])
    with own_random(state):
        winners = [tools.selTournament(population, 1, tournsize=3)[0] for _ in range(60)]
    for winner in winners:      # selTournament draws 3 aspirants with replacement
        aspirants = [replay.choice(population) for _ in range(3)]
        best = (population[0] if population[0] in aspirants
                else population[2] if population[2] in aspirants else population[1])
        assert winner is best
    assert population[0] in winners and population[2] in winners
    two = individuals([[5.0, 5.0], [0.1, 0.1], [6.0, 6.0], [0.2, 0.2]], [0.0, 0.2, 0.0, 0.4])
    for individual in two:
        individual.fitness.crowding_dist = 0.0
    with own_random(state):
        chosen = tools.selTournamentDCD(two, 4)
    assert all(c.fitness.violation == 0 or c is two[1] for c in chosen)


def test_clone_and_deepcopy_keep_the_violation():
    import copy
    original = individuals([[1.0, 2.0]], [0.25])[0]
    for twin in (clone(original), copy.deepcopy(original)):
        assert twin.fitness.violation == 0.25 and twin.fitness == original.fitness
        assert isinstance(twin.fitness, ConstrainedFitness)


@pytest.mark.parametrize("name", ["ga", "nsga2"])
def test_a_constrained_run_ends_feasible_and_below_the_limit(tmp_path, name):
    """The paper task with a torque limit (0.8x the straight line's peaks): the first generation
    is mostly infeasible; after a few generations every kept individual is feasible, and the
    front respects the limit."""
    path = ROOT / f"configs/paper_{'ga_multisegment' if name == 'ga' else 'nsga2'}.yaml"
    config, _ = load_config(path, [("algorithm.population", 40), ("algorithm.generations", 12)])
    free = build_problem(config)
    straight = free.family.straight_line_genome(3)[None]
    peaks = free.evaluate(straight).evaluation.peak_torque[0]
    config, _ = load_config(path, [("algorithm.population", 40), ("algorithm.generations", 12),
                                   ("algorithm.torque_limit", [float(p) for p in 0.8 * peaks])])
    problem = build_problem(config)
    algorithm = ALGORITHMS[name](*problem.bounds(), config.algorithm, 5)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    infeasible = []
    while not algorithm.done:
        one_generation(algorithm, problem, archive)
        infeasible.append(archive.log_row(algorithm.generation, 0.0)["infeasible"])
    assert infeasible[0] > 0
    violations = [ind.fitness.violation for ind in algorithm.population]
    assert max(violations) == 0, "Deb's rules keep the feasible genomes"
    assert archive.objectives.size and (archive.objectives[:, 1] <= 0.8 * peaks.max()).all()
    front = problem.evaluate(archive.front()[0])
    assert front.feasible.all()
