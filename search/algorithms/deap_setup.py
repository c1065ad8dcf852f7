"""The one place DEAP's global state is touched.

* ``creator`` classes are created here, once, at import: ``FitnessWork`` (minimise W),
  ``FitnessWorkPeak`` (minimise W and peak torque), both ``constraints.ConstrainedFitness``
  (Deb's rules on a violation beside the values), and list-based individuals for each.
* DEAP's operators draw from the ``random`` their modules imported. Each run owns a private
  ``random.Random`` state; for one step, :func:`own_random` points that name, in DEAP's
  operator modules only, at the run's generator, and puts the module back after. A lock lets
  one thread at a time hold DEAP's operators (they are pure Python, so under the GIL this costs
  no parallelism), so runs in several threads of one process never share or leak random state;
  and other threads drawing from the global ``random`` (a Dask worker's event loop does) never
  touch a run's generator, nor the run theirs.
"""
from __future__ import annotations

import contextlib
import itertools
import random
import threading
from typing import Iterator

import numpy as np
from deap import algorithms, base, creator, tools
from deap.tools import crossover, emo, mutation, selection

from search.algorithms.constraints import ConstrainedFitness

if not hasattr(creator, "FitnessWork"):
    creator.create("FitnessWork", ConstrainedFitness, weights=(-1.0,))
    creator.create("FitnessWorkPeak", ConstrainedFitness, weights=(-1.0, -1.0))
    creator.create("WorkIndividual", list, fitness=creator.FitnessWork)
    creator.create("WorkPeakIndividual", list, fitness=creator.FitnessWorkPeak)


#: The DEAP modules whose ``random`` the operators draw from.
_OPERATOR_MODULES = (crossover, emo, mutation, selection, algorithms)
#: Held while a run's generator is in DEAP's modules (re-entrant: a step may nest one).
_HOLD = threading.RLock()


@contextlib.contextmanager
def own_random(state: list) -> Iterator[random.Random]:
    """Run a block with DEAP's operators drawing from ``state[0]``; store the new state back.

    The global ``random`` is not touched, and no other thread's DEAP block runs meanwhile. A
    lock rather than a thread-local stand-in for ``random``: the stand-in's attribute lookup
    would be paid on every draw.

    Args:
        state: a one-element list holding a ``random.getstate()`` tuple; updated in place.

    Yields:
        The generator in that state, for the block's own draws.
    """
    generator = random.Random(0)   # a seed of its own costs an os.urandom call; replaced next
    generator.setstate(state[0])
    with _HOLD:
        outside = [module.random for module in _OPERATOR_MODULES]
        for module in _OPERATOR_MODULES:
            module.random = generator
        try:
            yield generator
        finally:
            state[0] = generator.getstate()
            for module, previous in zip(_OPERATOR_MODULES, outside):
                module.random = previous


def python_random_state(seed_sequence: np.random.SeedSequence) -> tuple:
    """A fresh ``random`` state derived from the run's seed sequence."""
    generator = random.Random(int(seed_sequence.generate_state(1, dtype=np.uint64)[0]))
    return generator.getstate()


def clone(individual: list) -> list:
    """A copy of an individual and its fitness, for the toolbox's ``clone``.

    What DEAP's default (a deepcopy) and the creator's constructor produce, a new list of the
    same genes with a new fitness of the same weighted values and violation, built directly:
    both of those cost a noticeable share of a generation.
    """
    twin = list.__new__(type(individual))
    twin[:] = individual
    fitness = object.__new__(type(individual.fitness))
    fitness.wvalues = individual.fitness.wvalues
    fitness.violation = individual.fitness.violation
    twin.fitness = fitness
    return twin


def genome_array(individuals: list, n_genes: int) -> np.ndarray:
    """The genes of a list of individuals as a (P, D) float array."""
    flat = np.fromiter(itertools.chain.from_iterable(individuals), dtype=float,
                       count=len(individuals) * n_genes)
    return flat.reshape(len(individuals), n_genes)


def make_individuals(genomes: np.ndarray, kind: type) -> list:
    return [kind(map(float, row)) for row in genomes]


def set_fitness(individuals: list, values: np.ndarray, violation: np.ndarray) -> None:
    """Give each individual its objective values (row of ``values``, (P, M)) and violation
    ((P,)); the fitness compares them by Deb's rules."""
    for individual, row, excess in zip(individuals, values.tolist(), violation.tolist()):
        individual.fitness.values = tuple(row)
        individual.fitness.violation = excess


def _clip(individual: list, low: np.ndarray, high: np.ndarray) -> list:
    individual[:] = np.clip(individual, low, high).tolist()
    return individual


#: Operator rates used where the config leaves ``probability`` null.
DEFAULT_CROSSOVER_PROBABILITY = 0.9
DEFAULT_MUTATION_PROBABILITY = 1.0


def _given(value, default):
    return default if value is None else value


def rates(parameters) -> tuple[float, float]:
    """(crossover probability per pair, mutation probability per individual) of an
    algorithm's parameters."""
    return (_given(parameters.crossover.probability, DEFAULT_CROSSOVER_PROBABILITY),
            _given(parameters.mutation.probability, DEFAULT_MUTATION_PROBABILITY))


def _tournament(operator, low, high):
    return tools.selTournament, {"tournsize": operator.size or 3}


def _best(operator, low, high):
    return tools.selBest, {}


def _sbx(operator, low, high):
    return tools.cxSimulatedBinaryBounded, {"eta": operator.eta or 15.0, "low": low.tolist(),
                                            "up": high.tolist()}


def _blend(operator, low, high):
    alpha = operator.alpha or 0.5

    def blend(a, b):
        tools.cxBlend(a, b, alpha)
        return _clip(a, low, high), _clip(b, low, high)
    return blend, {}


def _uniform(operator, low, high):
    return tools.cxUniform, {"indpb": _given(operator.gene_probability, 0.5)}


def _gene_probability(operator, low):
    return _given(operator.gene_probability, 1.0 / low.size)


def _polynomial(operator, low, high):
    return tools.mutPolynomialBounded, {"eta": operator.eta or 20.0, "low": low.tolist(),
                                        "up": high.tolist(),
                                        "indpb": _gene_probability(operator, low)}


def _gaussian(operator, low, high):
    sigma = ((operator.sigma or 0.1) * (high - low)).tolist()
    rate = _gene_probability(operator, low)

    def gaussian(individual):
        tools.mutGaussian(individual, mu=0.0, sigma=sigma, indpb=rate)
        return (_clip(individual, low, high),)
    return gaussian, {}


#: The operators a config may name, per operator key of ``algorithm``: name -> a builder
#: (operator config, low, high) -> (DEAP function, its keyword arguments). The config loader
#: accepts exactly these names.
OPERATORS = {
    "selection": {"tournament": _tournament, "best": _best},
    "crossover": {"sbx": _sbx, "blend": _blend, "uniform": _uniform},
    "mutation": {"polynomial": _polynomial, "gaussian": _gaussian},
}
#: The toolbox alias each operator key is registered under.
TOOLBOX_NAMES = {"selection": "select", "crossover": "mate", "mutation": "mutate"}


def build_toolbox(parameters, low: np.ndarray, high: np.ndarray) -> base.Toolbox:
    """The operators an algorithm's parameters name (selection, crossover, mutation: those it
    has), on genes bounded by [low, high]."""
    toolbox = base.Toolbox()
    toolbox.register("clone", clone)
    for key, alias in TOOLBOX_NAMES.items():
        operator = getattr(parameters, key, None)
        if operator is None:
            continue
        function, arguments = OPERATORS[key][operator.name](operator, low, high)
        toolbox.register(alias, function, **arguments)
    return toolbox
