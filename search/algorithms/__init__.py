"""Search algorithms, registered by the name a config gives them (``algorithm.name``).

Each is an ask/tell object (see ``base.Algorithm``); a new one is a module here and a line below.
"""
from search.algorithms.base import Algorithm
from search.algorithms.cmaes import CMAES
from search.algorithms.ga import GeneticAlgorithm
from search.algorithms.nsga2 import NSGA2
from search.algorithms.random_search import RandomSearch

ALGORITHMS: dict[str, type[Algorithm]] = {
    cls.name: cls for cls in (RandomSearch, GeneticAlgorithm, NSGA2, CMAES)
}

__all__ = ["ALGORITHMS", "Algorithm"]
