"""What every search algorithm shares: the ask/tell protocol, seeding and plain-data state.

An algorithm proposes genomes and learns their objectives; it never evaluates anything itself::

    while not algorithm.done:
        genomes = algorithm.ask()                   # (P, D)
        algorithm.tell(genomes, problem.evaluate(genomes))

The runner (``search.runs.runner``) owns that loop, the archive of what was found, the log, the
checkpoints and the stop flag, so evaluation can happen anywhere (one vectorized call here, a
cluster elsewhere). ``state()`` is plain data (numbers, lists, numpy arrays) taken between
generations; ``restore(state)`` continues bit for bit where it stopped.

Every random draw comes from two sources, both derived from the run's seed with
``np.random.SeedSequence(seed)`` and both in the state: a numpy ``Generator`` (initial genomes,
random draws) and a private Python ``random`` state that DEAP's operators use (see
``deap_setup.own_random``). Nothing depends on which process or how many workers ran it.
"""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Callable, ClassVar, Sequence

import numpy as np

from search.problem.problem import Objectives
from search.algorithms.deap_setup import python_random_state

if TYPE_CHECKING:
    from search.config import AlgorithmConfig

#: Seconds per gene and individual of DEAP's operators, on one core (measured on a 2-core AMD
#: EPYC VM).
GENE_SECONDS = 1e-6

#: ``algorithm`` keys every algorithm's run reads (the runner and the problem read them).
COMMON_KEYS = frozenset({"name", "torque_limit", "hypervolume_reference", "checkpoint_every"})


def parameter_keys(parameters: type) -> frozenset[str]:
    """The ``algorithm`` keys a parameter dataclass holds: its field names."""
    return frozenset(field.name for field in dataclasses.fields(parameters))


def parameters_from(parameters: type, config: "AlgorithmConfig"):
    """An algorithm's parameter dataclass, filled from the validated ``algorithm`` section."""
    return parameters(**{key: getattr(config, key) for key in parameter_keys(parameters)})


def _random_state_from_plain(value) -> tuple:
    """A ``random.getstate()`` tuple from its JSON form (lists)."""
    version, internal, gauss = value
    internal = tuple(int(v) for v in internal)
    if len(internal) != 625:
        raise ValueError("Python random state of the wrong length")
    return int(version), internal, None if gauss is None else float(gauss)


class Algorithm:
    """Base class; subclasses implement ``ask`` and ``tell``.

    Each algorithm reads its settings from one small frozen dataclass of its own,
    ``Parameters``, whose fields are exactly the ``algorithm`` keys it reads (``keys``): the
    config loader refuses any other key given a value of its own, and ``search keys`` lists
    them per algorithm.

    Args:
        low, high: gene bounds, shape (D,) each.
        config: the validated ``algorithm`` section; the algorithm keeps its ``Parameters``.
        seed: the run's seed.
        initial: a genome to start from, shape (D,), for algorithms that start from one point
            (cmaes); the population-based ones draw their first generation uniformly.
    """

    name: ClassVar[str] = "base"
    #: What it is, one line (``search keys``).
    description: ClassVar[str] = ""
    #: The algorithm's parameter dataclass (its fields: the ``algorithm`` keys it reads). A
    #: field the config's shared ``algorithm`` keys lack is a key of this algorithm's own: it
    #: needs a default and a doc (``search.dynamics.keys.key``), and only its runs' configs
    #: list it.
    Parameters: ClassVar[type]
    #: ``parameter_keys(Parameters)``: the keys of the config this algorithm reads, beside
    #: ``COMMON_KEYS``; the config loader refuses any other one given a value of its own.
    keys: ClassVar[frozenset[str]] = frozenset()
    #: What :meth:`memory_bytes` counts, for the message refusing a run too large.
    memory_what: ClassVar[str] = ""
    #: Whether :meth:`tell` needs the objectives' integrands at their nodes
    #: (``Objectives.nodes``, from ``Problem.node_values``), as gradient-based steps do.
    needs_nodes: ClassVar[bool] = False
    #: The kinds of robot limit (``"torque"``, ``"joint"``, ``"velocity"``) an algorithm that
    #: steps on a model of its constraints (``needs_nodes``) puts in that model (from
    #: ``NodeValues``' ``torque_limits``, ``joint_limits``, ``speed_limits``); the config loader
    #: refuses a robot with another kind. Algorithms that compare violations (Deb's rules)
    #: honour every kind, whatever this says.
    modelled_limits: ClassVar[frozenset[str]] = frozenset({"torque", "joint"})
    #: Whether the algorithm draws nothing at random (its runs do not depend on the seed).
    deterministic: ClassVar[bool] = False
    #: Whether the run hands the algorithm the smooth start (``Problem.initial_genome(smooth=
    #: True)``: the straight line under a time law of low peak acceleration, where the family
    #: has one) instead of the family's initial genome.
    smooth_start: ClassVar[bool] = False
    #: Whether the run hands the algorithm a start for the lowest work too (``work_start``,
    #: ``Problem.geodesic_genome``: the geodesic path under the smooth time law, or None).
    geodesic_start: ClassVar[bool] = False
    #: Whether the run hands the algorithm the problem's local step directions and the nodes
    #: each changes (``runner.direction_arguments``: ``directions`` (D, K) in normalised
    #: genes and ``direction_nodes`` (K, S), or None each).
    uses_directions: ClassVar[bool] = False
    #: The pair of objectives the algorithm can search (``config.objectives``), or None for
    #: any pair; the config loader refuses another one.
    objectives: ClassVar[tuple[str, str] | None] = None

    def __init__(self, low: np.ndarray, high: np.ndarray, config: "AlgorithmConfig", seed: int,
                 initial: np.ndarray | None = None):
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.parameters = parameters_from(self.Parameters, config)
        numpy_seed, python_seed = np.random.SeedSequence(seed).spawn(2)
        self.rng = np.random.Generator(np.random.PCG64(numpy_seed))
        self.random_state = [python_random_state(python_seed)]
        self.generation = -1       # the last generation told; -1 before the first
        self.told = 0              # genomes told so far

    @property
    def n_genes(self) -> int:
        return self.low.size

    # -- what the config loader, sizing and reports ask of an algorithm
    @classmethod
    def validate(cls, config: "AlgorithmConfig", fail: Callable[[str, str], Exception]) -> None:
        """Raise ``fail(dotted key, message)`` if the ``algorithm`` section's values do not fit
        together (each key's own check has passed)."""

    @classmethod
    def handed(cls, config: "AlgorithmConfig") -> frozenset[str]:
        """What the run hands a run with this ``algorithm`` section beside its start, as
        keyword arguments: ``"directions"`` (:attr:`uses_directions`), ``"work_start"``
        (:attr:`geodesic_start`) and ``"smooth_start"`` (``Problem.initial_genome(smooth=
        True)``, for an algorithm whose own start is another), unless some setting needs none
        of them."""
        return frozenset({"directions"} if cls.uses_directions else ()) \
            | frozenset({"work_start"} if cls.geodesic_start else ())

    @classmethod
    def searched_objectives(cls, config: "AlgorithmConfig") -> tuple[str, str] | None:
        """The pair of objectives a run with this ``algorithm`` section can search, or None
        for any pair: :attr:`objectives`, unless some setting needs others."""
        return cls.objectives

    @classmethod
    def budget_text(cls, config: "AlgorithmConfig") -> str:
        """The budget in words, for reports."""
        return f"population {config.population}, {config.generations} generations"

    @classmethod
    def generation_size(cls, config: "AlgorithmConfig", largest: bool = True, genes: int = 0
                        ) -> tuple[int, str]:
        """(genomes evaluated at once, the key that sets it); ``largest``: the largest a
        generation of the run gets, else its first; ``genes``: D, for algorithms whose
        generations it sets (their key is then "", the family's key of its genes)."""
        return config.population, "algorithm.population"

    @classmethod
    def memory_bytes(cls, genes: int) -> int:
        """Bytes of the algorithm's own state that grow with the genes D (beside the
        generation's genomes, which sizing counts)."""
        return 0

    @classmethod
    def generation_seconds(cls, size: int, genes: int) -> dict[str, float]:
        """Seconds on one core the algorithm's own work on a generation of ``size`` genomes of
        ``genes`` genes takes, by what drives it (``"size"`` or ``"genes"``)."""
        return {}

    @classmethod
    def extension_refused(cls, config: "AlgorithmConfig",
                          grown: Sequence[str]) -> tuple[str, str] | None:
        """(key, why) when a finished run cannot continue to the larger budgets of ``config``
        (``grown``: their dotted keys) as a run given them from the start would; else None."""
        return None

    # -- to implement
    def ask(self) -> np.ndarray:
        """The genomes of the next generation to evaluate, shape (P, D) (P may be 0)."""
        raise NotImplementedError

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        """Their objectives (None when ``genomes`` is empty); ends the generation."""
        raise NotImplementedError

    @property
    def done(self) -> bool:
        return self.generation >= self.parameters.generations

    @property
    def total_generations(self) -> int | None:
        """Generations of a whole run, the initial one included (for progress bars; None:
        not known before the run ends)."""
        return self.parameters.generations + 1

    def _normalised_start(self, initial: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """For searches in normalised genes x = (gene - low) / span: each gene's span (D,) (1
        where its bounds meet) and ``initial`` (None: the middle of the bounds) as x, clipped to
        [0, 1]."""
        span = self.high - self.low
        span = np.where(span > 0, span, 1.0)
        if initial is None:
            initial = 0.5 * (self.low + self.high)
        return span, np.clip((np.asarray(initial, dtype=float) - self.low) / span, 0, 1)

    def _told(self, genomes: np.ndarray) -> None:
        self.generation += 1
        self.told += genomes.shape[0]

    # -- plain-data state
    def state(self) -> dict:
        """Everything needed to continue, as plain data; taken between generations."""
        return {"algorithm": self.name, "generation": self.generation, "told": self.told,
                "numpy_random": self.rng.bit_generator.state,
                "python_random": list(self.random_state[0])}

    def restore(self, state: dict) -> None:
        """Continue from :meth:`state`; raises KeyError, TypeError or ValueError if it does not
        fit this algorithm."""
        if state["algorithm"] != self.name:
            raise ValueError(f"state of algorithm {state['algorithm']!r}, not {self.name!r}")
        self.generation = int(state["generation"])
        self.told = int(state["told"])
        self.rng.bit_generator.state = state["numpy_random"]
        self.random_state = [_random_state_from_plain(state["python_random"])]

    def _check_genomes(self, genomes) -> np.ndarray:
        genomes = np.asarray(genomes, dtype=float)
        if genomes.ndim != 2 or genomes.shape[1] != self.n_genes:
            raise ValueError(f"genomes of shape {genomes.shape}, expected (P, {self.n_genes})")
        return genomes


class PopulationAlgorithm(Algorithm):
    """An algorithm with a DEAP population and a toolbox of operators built from the config.

    The toolbox is rebuilt from the config, never checkpointed; the population is, as genome
    and fitness arrays.
    """

    #: The DEAP individual class (from deap_setup's creator classes).
    individual_class: ClassVar[str] = ""

    @classmethod
    def generation_seconds(cls, size: int, genes: int) -> dict[str, float]:
        return {"size": size * genes * GENE_SECONDS}

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        from search.algorithms.deap_setup import build_toolbox
        self.toolbox = build_toolbox(self.parameters, self.low, self.high)
        self.population: list = []
        self._pending: list = []    # asked individuals awaiting their objectives

    def state(self) -> dict:
        from search.algorithms.deap_setup import genome_array
        state = super().state()
        population = self.population
        state["genomes"] = genome_array(population, self.n_genes)
        state["fitness"] = np.array([ind.fitness.values for ind in population], dtype=float)
        state["violation"] = np.array([ind.fitness.violation for ind in population],
                                      dtype=float)
        state["crowding"] = np.array([getattr(ind.fitness, "crowding_dist", np.nan)
                                      for ind in population], dtype=float)
        return state

    def restore(self, state: dict) -> None:
        from deap import creator
        from search.algorithms.deap_setup import make_individuals, set_fitness
        super().restore(state)
        genomes = self._check_genomes(state["genomes"])
        fitness = np.asarray(state["fitness"], dtype=float)
        violation = np.asarray(state["violation"], dtype=float)
        crowding = np.asarray(state["crowding"], dtype=float)
        if fitness.shape[0] != genomes.shape[0] or crowding.shape != (genomes.shape[0],) \
                or violation.shape != crowding.shape:
            raise ValueError("population arrays of different lengths")
        population = make_individuals(genomes, getattr(creator, self.individual_class))
        set_fitness(population, fitness, violation)
        for individual, distance in zip(population, crowding.tolist()):
            if distance == distance:   # not NaN: DEAP's selNSGA2 had set it
                individual.fitness.crowding_dist = distance
        self.population = population
