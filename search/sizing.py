"""What a config will cost, checked before anything is allocated or any folder is made.

A config that asks for more memory than this machine has (``population: 1e9``), or for a
family too fine for its grid to resolve (``via_points: 1e6``), is refused with the key named,
rather than ending in a MemoryError, a swap storm or an hour-long hang after its results
folder was created.
"""
from __future__ import annotations

import os

from .build import build_family
from .config import MIN_BLEND_STEPS, ConfigError, RunConfig

#: Bytes per gene of a generation: the numpy genome arrays plus DEAP's individuals (a list of
#: Python floats each) and the clones and offspring a generation makes of them.
BYTES_PER_GENE = 160
#: Bytes per sample of the task grid: the angles, derivatives and temporaries of the numpy
#: paths (Table 1, the fine-grid re-evaluation, figures), about 64 doubles a sample.
BYTES_PER_SAMPLE = 512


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


def estimate_memory(config: RunConfig) -> dict[str, int]:
    """Peak bytes by cause: ``generation`` (the genomes of one generation and their copies) and
    ``grid`` (samples of the task grid, on the finest grid the run evaluates)."""
    samples = config.task.steps * config.refine_factor + 1
    if config.job != "search":          # no generations, and the family section is unused
        return {"generation": 0, "grid": samples * BYTES_PER_SAMPLE}
    n_joints = len(config.robot.masses)
    genes = build_family(config).n_genes(n_joints)   # a small dataclass, whatever its size
    knots = (config.family.via_points or config.family.knots or 0) + 2
    algorithm = config.algorithm
    size = algorithm.batch_size if algorithm.name == "random" else algorithm.population
    if algorithm.name == "cmaes":   # IPOP doubles lambda at each restart
        size *= 2 ** algorithm.restarts
    knots = knots * (n_joints + 1) * 24
    return {"generation": size * (genes * BYTES_PER_GENE + knots),
            "grid": samples * BYTES_PER_SAMPLE}


def check_size(config: RunConfig, available: int | None = None) -> None:
    """Refuse a config whose run would not fit in memory, or whose family the grid cannot
    resolve.

    Raises:
        ConfigError: naming the key to lower and the figures behind the refusal.
    """
    if config.job == "search":
        most = max(1, config.task.steps // MIN_BLEND_STEPS)
        for key in ("via_points", "knots"):
            value = getattr(config.family, key)
            if value is not None and value > most:
                raise ConfigError(None, f"family.{key}",
                                  f"{value} {key.replace('_', ' ')} on {config.task.steps} steps "
                                  f"leave pieces under {MIN_BLEND_STEPS} steps, which the grid "
                                  f"cannot resolve; at most {most}")
    available = available_memory() if available is None else available
    need = estimate_memory(config)
    if sum(need.values()) > 0.8 * available:
        key = ("task.steps" if need["grid"] >= need["generation"] else
               "algorithm.batch_size" if config.algorithm.name == "random"
               else "algorithm.population")
        raise ConfigError(None, key, f"the run would need about {sum(need.values()) / 2**30:.3g} "
                          f"GiB, more than the {available / 2**30:.3g} GiB this machine has "
                          f"free; lower it")
