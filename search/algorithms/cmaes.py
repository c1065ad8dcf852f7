"""CMA-ES (Hansen and Ostermeier 2001) through the reference implementation, ``cma``, with
IPOP restarts (Auger and Hansen 2005), ask/tell, and an optional constraint sweep for fronts.

Genes are searched in normalised coordinates, x = (gene - low) / (high - low) in [0, 1]^D, with
``cma``'s own bound handling, so one ``sigma0`` (a fraction of every gene's range) fits every
family. The first start is the family's initial genome (a straight line, or a geodesic when the
family offers one); each restart (when ``cma`` reports a stop condition) begins at the best
genome found so far with twice the population (IPOP with warm restarts: random restart points
are hopeless in the dense family's space of knot accelerations), at most ``restarts`` times per
stage.

Fitness is the first objective (by default the total work W, J) in Deb's order, folded into
the one number per genome a rank-based strategy needs: feasible genomes by W; then those above
the stage's peak limit, by relative excess; then those violating the problem's constraints, by
``Objectives.violation``; diverged ones last (``constraints.deb_ranks``). ``cma`` updates from
the ranks of a generation and uses the values only in its stop tests (all relative here:
``tolfunrel``, ``tolfunhist`` as a fraction of the first median, ``tolflatfitness``,
``tolstagnation``), so feasible genomes keep their W and the
others get values above the generation's worst feasible W, in steps of its largest |W| per
tier (see :func:`deb_fitness`): the order never depends on the objective's scale, and
multiplying the objective by any c > 0 multiplies every value by c, so the search asks the same
genomes in any units. With ``peak_limits`` [P_1, ...] the budget is split into one
stage per limit, loosest first, each minimising W subject to peak torque <= P_k and
warm-started from the
previous stage's best genome: the runner's archive of every evaluation then holds a front of work
against peak torque.

With ``polish`` > 0, that share of the budget is kept for a local polish at the end: slp's
lowest-work stage (``search.algorithms.slp``: sequential linear programs on the objectives'
nodes, the robot's torque, joint and velocity limits rows of each program) from CMA-ES's best
genome, then again from the geodesic start (``geodesic_start``, as slp's own first stage; on
an arm with gravity, which has none, from the straight line under slp's smooth time law), the
better kept, ending by itself once converged. CMA-ES steps by ranks
and crawls in its last percent, and on an arm with torque limits its start far outside them (the
straight line's trapezoid law) can hold it at a poor motion: on the 4-link example of
``tests/data/optima`` it stopped at 1.51 times the collocation optimum. The run hands CMA-ES the
polish's directions and geodesic start only where it has a polish (``handed``).

Randomness: ``cma`` draws its samples through the ``randn`` option, here the run's own numpy
``Generator``; ``cma``'s global-seeding path is switched off (``seed: nan``), and it writes no
files and reads no signal file (``verbose: -10``, ``verb_log: 0``).

Checkpoints are plain data: a restart's starting point, population and generator state, and the
fitness of every generation told since. ``restore`` rebuilds the strategy and replays those
generations (``ask`` then ``tell`` with the recorded fitness, no evaluation), which reproduces
the strategy's state bit for bit.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from search.problem.problem import Objectives
from search.algorithms.base import Algorithm, parameter_keys
from search.algorithms.constraints import deb_tiers, dense_ranks
from search.algorithms.slp import SequentialLP
from search.dynamics.keys import key

#: (D x D) double matrices CMA-ES keeps (covariance, eigenvectors, their updates).
CMAES_MATRICES = 4
#: Seconds per D^2 of a CMA-ES generation on one core (a 2-core AMD EPYC VM).
CMAES_SECONDS = 8e-8

#: ``cma``'s ``tolfunhist`` (its default, 1e-12, for values of order 1) as a fraction of each
#: restart's first median value: the best values of the last generations spanning less stop it.
TOLFUNHIST = 1e-12


def deb_fitness(values: np.ndarray, tier: np.ndarray, key: np.ndarray,
                ranks: np.ndarray) -> np.ndarray:
    """Finite numbers in Deb's order for ``cma``, in the objective's unit, shape (P,).

    Genomes of tier 0 (feasible) keep their value. One of tier t >= 1 with key v gets
    base + s (t + v / (2 (v + V_t))): base is the generation's largest feasible value and s its
    largest feasible |value| (none feasible: base 0, s the median finite |value|; s = 1 when
    that is 0 or none is finite), and V_t the median key of tier t in the generation (the last
    tier's keys are all 0). So every infeasible value lies above every feasible one, the tiers
    never overlap, multiplying the objective by c > 0 multiplies the values by c, and violations
    that converge give values that converge (as ``cma``'s stop tests need).

    Args:
        values: the objective, shape (P,).
        tier, key, ranks: ``constraints.deb_tiers`` of the generation and their
            ``dense_ranks``.
    """
    values = np.asarray(values, dtype=float)
    feasible = tier == 0
    if feasible.all():
        return values.copy()
    if feasible.any():
        base = float(values[feasible].max())
        scale = float(np.abs(values[feasible]).max())
    else:
        finite = np.abs(values[np.isfinite(values)])
        base, scale = 0.0, float(np.median(finite)) if finite.size else 0.0
    if not (scale > 0 and math.isfinite(scale)):
        scale = 1.0
    within = np.zeros(values.shape)
    for t in np.unique(tier[~feasible]):
        members = tier == t
        reference = float(np.median(key[members]))
        if reference > 0:
            within[members] = key[members] / (2.0 * (key[members] + reference))
    fitness = np.where(feasible, values, base + scale * (tier + within))
    # Rounding may not invert Deb's order: make the values non-decreasing along the ranks.
    order = np.argsort(ranks, kind="stable")
    fitness[order] = np.maximum.accumulate(fitness[order])
    return fitness


@dataclass(frozen=True)
class CMAESParameters:
    """What CMA-ES reads from ``algorithm`` (units and meaning: ``search keys``)."""

    population: int                            # the first restart's lambda
    evaluations: int                           # the budget, all stages together
    sigma0: float                              # initial step, a fraction of each gene's range
    restarts: int                              # IPOP restarts at most, per stage
    peak_limits: tuple[float, ...] | None      # Nm, one stage each; None: W alone
    polish: float = key(
        "cmaes: the share of the budget kept for a local polish at its end, slp's lowest-work "
        "stage (sequential linear programs on the objectives' nodes, within the robot's limits) "
        "from CMA-ES's best genome, which ends once converged; needs the objectives "
        "absolute_work and peak_torque and no peak_limits; 0: none",
        lambda v: None if 0.0 <= v < 1.0 else f"must be in [0, 1), got {v}", default=0.0)


class CMAES(Algorithm):
    name = "cmaes"
    description = ("CMA-ES with IPOP restarts on the first objective, optionally a sweep of "
                   "peak-torque limits")
    Parameters = CMAESParameters
    keys = parameter_keys(CMAESParameters)
    memory_what = "CMA-ES's (genes x genes) covariance"

    @classmethod
    def budget_text(cls, config) -> str:
        return f"population {config.population}, {config.evaluations} evaluations"

    @classmethod
    def validate(cls, config, fail) -> None:
        if config.polish > 0 and config.peak_limits:
            raise fail("algorithm.polish", "the polish follows a single objective: set "
                                           "polish: 0 for a peak_limits sweep (or use slp, "
                                           "whose front needs no limits)")

    @classmethod
    def handed(cls, config) -> frozenset[str]:
        # what the polish's slp stage takes, and its second start where the arm has no geodesic
        return (frozenset({"directions", "work_start", "smooth_start"}) if config.polish > 0
                else frozenset())

    @classmethod
    def searched_objectives(cls, config):
        return SequentialLP.objectives if config.polish > 0 else None

    @classmethod
    def generation_size(cls, config, largest: bool = True, genes: int = 0
                        ) -> tuple[int, str]:
        size = config.population
        if largest:   # IPOP doubles lambda at each restart
            size = max(size, min(size * 2 ** min(config.restarts, 64), config.evaluations))
        return size, "algorithm.population"

    @classmethod
    def memory_bytes(cls, genes: int) -> int:
        return CMAES_MATRICES * genes ** 2 * 8

    @classmethod
    def generation_seconds(cls, size: int, genes: int) -> dict[str, float]:
        return {"genes": genes ** 2 * CMAES_SECONDS}

    def __init__(self, low, high, config, seed, initial: np.ndarray | None = None, *,
                 directions: np.ndarray | None = None,
                 direction_nodes: np.ndarray | None = None,
                 work_start: np.ndarray | None = None,
                 smooth_start: np.ndarray | None = None):
        super().__init__(low, high, config, seed, initial)
        self._span, self._initial = self._normalised_start(initial)
        # The polish (module docstring): its budget, what slp's stage takes beside its start,
        # and, once CMA-ES's share is spent, the stage itself.
        self._polish_budget = math.floor(self.parameters.polish * self.parameters.evaluations)
        self._handed = {"directions": directions, "direction_nodes": direction_nodes,
                        "work_start": smooth_start if work_start is None else work_start}
        self._polisher = None
        self._polish_start: np.ndarray | None = None
        self._polish_told = 0          # genomes CMA-ES had told when the polish began
        limits = self.parameters.peak_limits
        self.limits = sorted(limits, reverse=True) if limits else [None]
        self.stage = 0
        self.stage_told = 0            # evaluations told in the current stage
        self.stage_best: tuple[np.ndarray, float] | None = None   # (x, Deb key) of this stage
        self.stage_best_tier = 0       # its Deb tier (0: feasible, the key is its W)
        self.restart = 0
        self._record: dict = {}
        self._start_restart(self._initial, self._first_popsize())

    # -- budget
    @classmethod
    def extension_refused(cls, config, grown):
        key, stages = "algorithm.evaluations", len(config.peak_limits or ())
        if key in grown and config.polish > 0:
            return key, ("a polished run cannot be extended: its polish began once CMA-ES's "
                         "share of the budget it was given was spent; run the larger budget "
                         "afresh (another --out, or --force)")
        if key in grown and stages > 1:
            return key, (f"a peak_limits sweep of {stages} stages cannot be extended: each "
                         f"stage's budget, evaluations / {stages}, was fixed when the run "
                         f"began; run the larger budget afresh (another --out, or --force)")
        return None

    @property
    def stage_budget(self) -> int:
        return math.ceil(self.parameters.evaluations / len(self.limits))

    @property
    def done(self) -> bool:
        if self._polisher is not None and self._polisher.done:
            return True
        return self.told >= self.parameters.evaluations

    @property
    def total_generations(self) -> int:
        return max(1, math.ceil(self.parameters.evaluations / self._first_popsize()))

    def _first_popsize(self) -> int:
        return max(4, int(self.parameters.population))

    # -- the strategy
    def _new_strategy(self, x0: np.ndarray, popsize: int):
        import cma
        options = {"bounds": [0.0, 1.0], "popsize": popsize, "seed": np.nan,
                   "randn": lambda *shape: self.rng.standard_normal(shape),
                   "verbose": -10, "verb_log": 0, "verb_disp": 0, "maxfevals": np.inf,
                   # Works are ~1e-5 J: an absolute tolerance would be meaningless. Stop when the
                   # generation's spread is a millionth of what the strategy has gained so far.
                   "tolfun": 0.0, "tolfunrel": 1e-6, "tolx": 1e-9}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cma.CMAEvolutionStrategy(list(x0), self.parameters.sigma0, options)

    def _start_restart(self, x0: np.ndarray, popsize: int) -> None:
        self._record = {"x0": np.array(x0, dtype=float), "popsize": int(popsize),
                        "rng": self.rng.bit_generator.state, "fitness": []}
        self._es = self._new_strategy(x0, popsize)
        self._asked: list | None = None

    def ask(self) -> np.ndarray:
        if self._polisher is not None:
            return self._polisher.ask()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._asked = self._es.ask()
        x = np.array(self._asked, dtype=float)
        return self.low + np.clip(x, 0.0, 1.0) * self._span

    def _deb(self, objectives: Objectives) -> tuple[np.ndarray, np.ndarray]:
        """Deb's (tier, key) of each genome in the current stage (module docstring)."""
        levels = [objectives.violation]
        limit = self.limits[self.stage]
        if limit is not None:
            with np.errstate(invalid="ignore"):
                levels.append(np.maximum(objectives.second / limit - 1.0, 0.0))
        return deb_tiers(objectives.first, *levels)

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        if self._polisher is not None:
            self._polisher.tell(genomes, objectives)
            self._told(genomes)
            return
        tier, key = self._deb(objectives)
        ranks = dense_ranks(tier, key)
        fitness = deb_fitness(objectives.first, tier, key, ranks)
        self._tell_strategy(fitness)
        self._record["fitness"].append(fitness)
        x = np.array(self._asked, dtype=float)
        best = int(np.argmin(ranks))
        if self.stage_best is None or \
                (tier[best], key[best]) < (self.stage_best_tier, self.stage_best[1]):
            self.stage_best = (x[best].copy(), float(key[best]))
            self.stage_best_tier = int(tier[best])
        self.stage_told += genomes.shape[0]
        self._told(genomes)
        if self._polish_budget and \
                self.told >= self.parameters.evaluations - self._polish_budget:
            self._start_polish(self.stage_best[0], self.told)
            return
        self._next_restart_or_stage()

    def _start_polish(self, start: np.ndarray, told: int) -> None:
        """slp's lowest-work stage from ``start`` (normalised genes), with the budget left once
        CMA-ES had ``told`` genomes."""
        # slp's own parameters (what it reads of an ``algorithm`` section): its default
        # programs a stage, no front
        config = SequentialLP.Parameters(
            evaluations=max(1, self.parameters.evaluations - told), front_points=0)
        self._polish_start, self._polish_told = np.array(start, dtype=float), told
        self._polisher = SequentialLP(self.low, self.high, config, 0,
                                      self.low + self._polish_start * self._span,
                                      **self._handed)
        self.needs_nodes = True     # from now on the runner evaluates the node values too

    def _tell_strategy(self, fitness: np.ndarray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es.tell(self._asked, fitness.tolist())
        if self._es.countiter == 1:
            # cma's one absolute tolerance, made relative to the first generation's median:
            # a run in other units of the objective stops where this one does.
            self._es.opts["tolfunhist"] = TOLFUNHIST * abs(self._es.fit.median0)

    def _next_restart_or_stage(self) -> None:
        # Also after the last generation: a run extended to a larger budget then goes on as
        # one given that budget from the start would (the stop test has side effects in cma).
        if self.stage_told >= self.stage_budget and self.stage + 1 < len(self.limits):
            self.stage += 1
            self.stage_told, self.restart = 0, 0
            start = self.stage_best[0] if self.stage_best is not None else self._initial
            self.stage_best = None
            self._start_restart(start, self._first_popsize())
        elif self._es.stop() and self.restart < self.parameters.restarts:
            self.restart += 1
            x0 = self.stage_best[0] if self.stage_best is not None else self._initial
            self._start_restart(x0, 2 * self._record["popsize"])

    # -- plain-data state
    def state(self) -> dict:
        state = super().state()
        record = self._record
        state.update({
            "stage": self.stage, "stage_told": self.stage_told, "restart": self.restart,
            "stage_best_x": None if self.stage_best is None else self.stage_best[0],
            "stage_best_fitness": None if self.stage_best is None else self.stage_best[1],
            "stage_best_tier": self.stage_best_tier,
            "restart_x0": record["x0"], "restart_popsize": record["popsize"],
            "restart_rng": record["rng"],
            "restart_fitness": np.array(record["fitness"]).reshape(-1, record["popsize"]),
            "polish": None if self._polisher is None else {
                "start": self._polish_start, "told": self._polish_told,
                "state": self._polisher.state()},
        })
        return state

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.stage, self.stage_told = int(state["stage"]), int(state["stage_told"])
        self.restart = int(state["restart"])
        if not 0 <= self.stage < len(self.limits):
            raise ValueError("stage outside the config's peak limits")
        best_x = state["stage_best_x"]
        if "stage_best_tier" not in state:
            raise ValueError("a checkpoint of the earlier CMA-ES fitness (constant penalties)")
        self.stage_best = None if best_x is None else (
            np.asarray(best_x, dtype=float), float(state["stage_best_fitness"]))
        self.stage_best_tier = int(state["stage_best_tier"])
        now = self.rng.bit_generator.state
        x0 = np.asarray(state["restart_x0"], dtype=float)
        popsize = int(state["restart_popsize"])
        fitness = np.asarray(state["restart_fitness"], dtype=float).reshape(-1, popsize)
        if x0.shape != (self.n_genes,):
            raise ValueError("restart point of the wrong length")
        # Rebuild the strategy as it began, then replay its generations without evaluating.
        self.rng.bit_generator.state = state["restart_rng"]
        self._start_restart(x0, popsize)
        for row in fitness:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._asked = self._es.ask()
            self._tell_strategy(row)
            self._record["fitness"].append(row)
            with warnings.catch_warnings():   # as tell did: the stop test counts flat fitness
                warnings.simplefilter("ignore")
                self._es.stop()
        if self.rng.bit_generator.state != now:
            raise ValueError("replaying the strategy did not reach the saved generator state")
        polish = state.get("polish")        # absent from an earlier version's checkpoint
        if polish is not None:
            start = np.asarray(polish["start"], dtype=float)
            if start.shape != (self.n_genes,):
                raise ValueError("polish start of the wrong length")
            self._start_polish(start, int(polish["told"]))
            self._polisher.restore(polish["state"])
