"""The vectorized NSGA-II selection makes DEAP's choices, in DEAP's order, bit for bit."""
import numpy as np
import pytest
from deap import creator, tools

import search.algorithms.deap_setup  # noqa: F401  (creates the creator classes)
from search.algorithms.nondominated import crowding_distances, fronts_of, select_nsga2


def deap_choice(values, k):
    individuals = [creator.WorkPeakIndividual([float(i)]) for i in range(len(values))]
    for individual, row in zip(individuals, values):
        individual.fitness.values = tuple(row)
    chosen = tools.selNSGA2(individuals, k)
    return [int(c[0]) for c in chosen], [c.fitness.crowding_dist for c in chosen]


@pytest.mark.parametrize("seed", range(6))
def test_select_nsga2_equals_deap_on_random_populations_with_ties(seed):
    """Continuous values, and values on a coarse lattice (many equal fitnesses and ties in
    crowding), for every k from 0 to P."""
    rng = np.random.default_rng(seed)
    for trial in range(60):
        size = int(rng.integers(1, 50))
        if trial % 2:
            values = rng.integers(0, int(rng.integers(2, 8)), size=(size, 2)) * 0.37
        else:
            values = rng.random((size, 2))
        k = int(rng.integers(0, size + 1))
        expected, distances = deap_choice(values, k)
        chosen, crowding = select_nsga2(values, k)
        assert chosen.tolist() == expected
        np.testing.assert_array_equal(crowding[chosen], np.array(distances, dtype=float))


def test_fronts_of_a_known_case():
    """(1,3) and (2,2) and (3,1) are mutually non-dominated; (2,3) is dominated by two of
    them; (3,3) by all; an equal pair stays together."""
    values = np.array([[3.0, 3.0], [1.0, 3.0], [2.0, 2.0], [2.0, 3.0], [3.0, 1.0], [2.0, 2.0]])
    fronts = fronts_of(values, 6)
    assert [f.tolist() for f in fronts] == [[1, 2, 5, 4], [3], [0]]


def test_crowding_of_three_points():
    values = np.array([[0.0, 2.0], [1.0, 1.0], [2.0, 0.0]])
    np.testing.assert_array_equal(crowding_distances(values), [np.inf, 1.0, np.inf])
