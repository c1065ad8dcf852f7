"""Search algorithms, registered by the name a config gives them (``algorithm.name``).

Each is an ask/tell class (see ``base.Algorithm``) that owns its parameter dataclass, its
checks, its description and its cost estimates; the loader, ``search keys``, sizing and reports
ask the class. A new one is a module and one :func:`register` call, here or in user code
before the config is loaded::

    from search.algorithms import register
    register(MyAlgorithm)
"""
from __future__ import annotations

import dataclasses

from search.algorithms.base import COMMON_KEYS, Algorithm, parameter_keys
from search.algorithms.cmaes import CMAES
from search.algorithms.de import DifferentialEvolution
from search.algorithms.ga import GeneticAlgorithm
from search.algorithms.nsga2 import NSGA2
from search.algorithms.random_search import RandomSearch
from search.algorithms.slp import SequentialLP

#: The algorithms a config may name, name -> class, in the order ``search keys`` lists them.
ALGORITHMS: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    """Make ``cls`` the algorithm a config names ``cls.name``; returns it (usable as a class
    decorator).

    Raises:
        ValueError: if the name is taken by another class, or ``cls.Parameters`` is not a
            dataclass of keys (one holding a common ``algorithm`` key, or an own key without a
            default).
    """
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name or name == Algorithm.name:
        raise ValueError(f"{cls.__name__} needs a name of its own")
    if ALGORITHMS.get(name, cls) is not cls:
        raise ValueError(f"algorithm {name!r} is registered already ({ALGORITHMS[name].__name__})")
    parameters = getattr(cls, "Parameters", None)
    if not dataclasses.is_dataclass(parameters):
        raise ValueError(f"{cls.__name__}.Parameters must be a dataclass of its keys")
    keys = parameter_keys(parameters)
    if keys & COMMON_KEYS:
        raise ValueError(f"{cls.__name__}.Parameters holds common keys "
                         f"{', '.join(sorted(keys & COMMON_KEYS))}")
    cls.keys = keys
    ALGORITHMS[name] = cls
    return cls


def unregister(name: str) -> None:
    """Forget the algorithm registered as ``name`` (a test's or a plugin's)."""
    del ALGORITHMS[name]


for _cls in (RandomSearch, GeneticAlgorithm, NSGA2, CMAES, DifferentialEvolution, SequentialLP):
    register(_cls)

__all__ = ["ALGORITHMS", "Algorithm", "register", "unregister"]
