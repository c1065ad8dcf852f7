"""What a config will cost, checked before anything is allocated or any folder is made.

A config that asks for more memory than this machine has (``population: 1e9``, a dense family
of 4000 knots on a fine grid), for a family too fine for its grid to resolve
(``via_points: 1e6``), or for generations that would each take many minutes (a spline through
4000 via points) is refused with the key named, rather than ending in a MemoryError, a swap
storm or a run that shows no sign of life for hours after its results folder was created.

The estimates are arithmetic on the config's sizes (nothing here allocates the arrays it
counts): per family, the arrays of one generation and the matrices that do not depend on the
genomes (the dense family's (nodes x knots) bases, the spline's path matrix, CMA-ES's
covariance), and the time of one generation on one core from the costs measured of each stage.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from search.algorithms import ALGORITHMS
from search.config.build import build_family
from search.config import ConfigError, RunConfig, TaskConfig
from search.trajectories.registry import FAMILIES, FamilyEntry
from search.trajectories.checks import budget_share, too_many_pieces

#: Bytes per gene of a generation: the numpy genome arrays plus DEAP's individuals (a list of
#: Python floats each) and the clones and offspring a generation makes of them.
BYTES_PER_GENE = 160
#: Bytes per sample of the task grid: the angles, derivatives and temporaries of the numpy
#: paths (Table 1, the fine-grid re-evaluation, figures), about 64 doubles a sample.
BYTES_PER_SAMPLE = 512
DEFAULT_REFINE = RunConfig.refine_factor
DEFAULT_STEPS = TaskConfig.steps

#: The longest a generation may take, in s on one core (estimated): beyond it a run shows no
#: sign of progress for minutes at a time and a usual budget of generations takes days.
GENERATION_SECONDS = 60.0

def available_memory() -> int:
    """Bytes this process may still allocate: MemAvailable where Linux reports it, else the
    physical memory."""
    try:
        with open("/proc/meminfo") as stream:
            for line in stream:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


@dataclass(frozen=True)
class _Sizes:
    """The sizes of a search the estimates need."""

    size: int            # genomes in a generation (see _sizes)
    size_key: str        # the key that sets it
    genes: int           # D
    joints: int          # J
    samples: int         # N + 1, the task's grid
    finest: int          # N refine + 1, the finest grid the run evaluates
    family: object       # the family (a small dataclass)
    entry: FamilyEntry   # its registry entry


def _pieces_key(config: RunConfig) -> str:
    """The family key that sets its pieces (``FamilyEntry.pieces_key``), or the dense family's
    ``knot_budget`` where that decided its knots (budget / J at least the knots it resolved
    to, see ``checks.check_dense``): the key the user wrote."""
    budget = getattr(config.family, "knot_budget", None)
    if budget is not None and budget_share(budget, config.n_joints) >= config.family.knots:
        return "family.knot_budget"
    return FAMILIES[config.family.name].pieces_key


def _sizes(config: RunConfig, largest: bool = True) -> _Sizes:
    """The sizes of a search; ``largest``: CMA-ES's generations as large as IPOP's restarts
    make them within the budget (for memory), else its first (for time: what a run shows
    progress after)."""
    n_joints = config.n_joints
    family = build_family(config)          # a small dataclass, whatever its size
    genes = family.n_genes(n_joints)
    size, key = ALGORITHMS[config.algorithm.name].generation_size(config.algorithm, largest,
                                                                  genes)
    entry = FAMILIES[config.family.name]
    return _Sizes(size, key or _pieces_key(config), genes, n_joints, config.task.steps + 1,
                  config.task.steps * config.refine_factor + 1, family,
                  entry)


def estimate_memory(config: RunConfig) -> dict[str, int]:
    """Peak bytes by cause: ``generation`` (the genomes of one generation and their copies),
    ``grid`` (samples of the task grid, on the finest grid the run evaluates), ``family``
    (matrices that do not depend on the genomes: the dense family's (samples x knots) bases on
    the finest grid it is sampled on, the spline's path matrix) and ``algorithm`` (the
    algorithm's own state that grows with the genes, e.g. CMA-ES's (D x D) covariance)."""
    samples = config.task.steps * config.refine_factor + 1
    if config.job != "search":          # no generations, and the family section is unused
        return {"generation": 0, "grid": samples * BYTES_PER_SAMPLE, "family": 0, "algorithm": 0}
    s = _sizes(config)
    knots = (config.family.via_points or config.family.knots or 0) + 2
    generation = s.size * (s.genes * BYTES_PER_GENE + knots * (s.joints + 1) * 24)
    family = s.entry.memory(s.family, s.finest) if s.entry.memory is not None else 0
    return {"generation": generation, "grid": samples * BYTES_PER_SAMPLE, "family": family,
            "algorithm": ALGORITHMS[config.algorithm.name].memory_bytes(s.genes)}


def estimate_generation_seconds(config: RunConfig) -> dict[str, float]:
    """Seconds one generation of a search takes on one core (CMA-ES: its first generation,
    before any restart doubles it), by the key that drives each part (``algorithm.population``,
    ``family.via_points``, ``family.knots``, ...); {} for Table 1."""
    if config.job != "search":
        return {}
    s = _sizes(config, largest=False)
    family_key = _pieces_key(config)
    parts: dict[str, float] = {}

    def add(key: str, seconds: float) -> None:
        parts[key] = parts.get(key, 0.0) + seconds

    if s.entry.seconds is not None:
        for driver, seconds in s.entry.seconds(s.family, s.size, s.joints, s.samples).items():
            add({"pieces": family_key, "size": s.size_key}[driver], seconds)
    driven = {"size": s.size_key, "genes": family_key}
    for driver, seconds in ALGORITHMS[config.algorithm.name].generation_seconds(
            s.size, s.genes).items():
        add(driven[driver], seconds)
    return parts


def check_size(config: RunConfig, available: int | None = None) -> None:
    """Refuse a config whose run would not fit in memory, whose family the grid cannot
    resolve, or whose generations would each take over ``GENERATION_SECONDS``.

    Raises:
        ConfigError: naming the key to lower and the figures behind the refusal.
    """
    over = too_many_pieces(config.family, config.task.steps) if config.job == "search" else None
    if over is not None:
        key, value, most, why = over
        raise ConfigError(None, f"family.{key}",
                          f"{value} {key.replace('_', ' ')} on {config.task.steps} steps {why}, "
                          f"which the grid cannot resolve; at most {most}")
    available = available_memory() if available is None else available
    need = estimate_memory(config)
    if sum(need.values()) > 0.8 * available:
        cause = max(need, key=need.get)
        detail = ""
        if cause in ("family", "algorithm"):
            entry = FAMILIES[config.family.name]
            key = _pieces_key(config)
            if cause == "family" and getattr(config.family, key.partition(".")[2], 0) is None:
                key = "task.steps"       # the default pieces, on a grid of many samples
            what = (ALGORITHMS[config.algorithm.name].memory_what if cause == "algorithm" else
                    entry.memory_what)
            detail = f", {need[cause] / 2**30:.3g} GiB of it for {what}"
        elif cause == "grid":   # steps x refine_factor samples: the one further above its default
            key = ("refine_factor" if config.refine_factor / DEFAULT_REFINE
                   > config.task.steps / DEFAULT_STEPS else "task.steps")
        else:   # genomes x genes: blame the larger factor
            sizes = _sizes(config)
            key = sizes.size_key if sizes.size >= sizes.genes else _pieces_key(config)
        raise ConfigError(None, key, f"the run would need about {sum(need.values()) / 2**30:.3g} "
                          f"GiB{detail}, more than the {available / 2**30:.3g} GiB this "
                          f"machine has free; lower it")
    parts = estimate_generation_seconds(config)
    total = sum(parts.values())
    if total > GENERATION_SECONDS:
        key = max(parts, key=parts.get)
        raise ConfigError(None, key, f"a generation would take about {total:.3g} s on one core "
                          f"({parts[key]:.3g} s of it from this key), over the "
                          f"{GENERATION_SECONDS:g} s a generation may take; lower it")
