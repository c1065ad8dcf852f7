"""The trajectory families a config may name (``family.name``), each an entry that owns what
is its own: how it is built from the ``family`` section, the keys it reads, its checks against
the task, its cost estimates and its description. The loader, ``search keys``, sizing and the
reports ask the entry; a new family is a module and one :func:`register` call::

    register(FamilyEntry("mine", build=lambda section: Mine(section.amplitude),
                         keys=frozenset({"amplitude"}), Parameters=MineKeys,
                         description="..."))

What ``build`` returns is a family object: :mod:`search.trajectories.protocol` defines what it
gives (``Family``: genomes (P, D) to joint angles (P, N + 1, J) in rad; ``AnalyticFamily`` where
it has exact states and a quadrature of its own).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from search.dynamics.quadrature import CHUNK_SAMPLES as STATE_CHUNK_SAMPLES, rule_size
from search.trajectories.checks import FamilyCheck, check_dense, check_spline, check_via_points
from search.trajectories.dense import DenseSpline
from search.trajectories.protocol import Family
from search.trajectories.spline import ViaSpline
from search.trajectories.via_points import MultiSegment

#: A number formatter for descriptions (the report's: 4 significant digits).
Number = Callable[[float], str]


@dataclass(frozen=True)
class FamilyEntry:
    """A trajectory family as the config names it.

    Attributes:
        name: its ``family.name``.
        build: the family from the config's ``family`` section.
        keys: the ``family`` keys it reads (besides ``name``); the loader refuses any other one
            given a value of its own.
        description: what it is, one line (``search keys``).
        via_points: its number of via points when the config leaves ``via_points`` null.
        Parameters: a dataclass of keys of its own, which the shared ``family`` keys lack, each
            with a default and a doc (``search.dynamics.keys.key``); only its configs list them.
        validate: its checks against the task; returns the section, completed where a key
            follows from the others.
        text: its description with the settings it was built with, for reports:
            ``text(section, family, number)``.
        pieces_key: the key whose growth makes a generation dearer (sizing names it).
        memory: bytes of its matrices that do not depend on the genomes, on a grid of
            ``finest`` samples: ``memory(family, finest)``.
        memory_what: what ``memory`` counts, for the message refusing a run too large.
        seconds: seconds on one core of a generation of ``size`` genomes, by what drives them
            (``"pieces"``: ``pieces_key``; ``"size"``: the population):
            ``seconds(family, size, joints, samples)``.
        gene_key: the key whose value sets a gene's bounds, by gene name (a bound that is not
            finite names it).
        alternatives: pairs of its keys that give one setting two ways (in s, and as a
            fraction of T): a config writes at most one of each pair (its ``validate`` refuses
            both), and an override of one replaces the other where the file writes it.
    """

    name: str
    build: Callable[[Any], Family]
    keys: frozenset[str]
    description: str = ""
    via_points: int | None = None
    Parameters: type | None = None
    validate: Callable[[FamilyCheck], Any] | None = None
    text: Callable[[Any, Any, Number], str] | None = None
    pieces_key: str = "family.via_points"
    memory: Callable[[Any, int], int] | None = None
    memory_what: str = ""
    seconds: Callable[[Any, int, int, int], dict[str, float]] | None = None
    gene_key: Callable[[str], str] | None = None
    alternatives: tuple[tuple[str, str], ...] = ()

    def alternative(self, key: str) -> str | None:
        """The key of ``alternatives`` paired with ``key``, or None."""
        for pair in self.alternatives:
            if key in pair:
                return pair[1 - pair.index(key)]
        return None


# -- the shipped families' costs, measured on one core of a 2-core AMD EPYC VM (numpy with one
# BLAS thread)
#: per sample and trajectory of a via-point family: generation and evaluation (the compiled
#: knots kernel; the numpy path of a general arm is slower, so this is rounded up) ...
SAMPLE_SECONDS = 3e-7
#: ... and per segment of each sample (the kernel walks every segment at every sample).
SEGMENT_SECONDS = 1e-8
#: per quadrature node and trajectory of the analytic families (states, torques, measures).
NODE_SECONDS = 6e-6
#: per (knots + 2)^3 of the spline's path solve, done once per chunk of genomes.
SOLVE_SECONDS = 4e-10
#: per multiply of an einsum of a (M x M) matrix with (P, M, J) knot values.
EINSUM_SECONDS = 2e-8
#: per element of a dense-family basis matrix built (once per chunk), and per multiply-add of
#: applying the three bases to the genomes' knot accelerations (BLAS).
BASIS_SECONDS = 4e-9
MATMUL_SECONDS = 4e-10
#: (samples x knots) double matrices alive at once while the dense family builds its bases
#: (search.trajectories.dense.acceleration_basis: the three bases and their temporaries; 8
#: measured).
DENSE_BASIS_ARRAYS = 9


def _chunks(size: int, nodes: int) -> int:
    """Chunks of genomes the analytic families evaluate a generation in."""
    return math.ceil(size / max(1, STATE_CHUNK_SAMPLES // nodes))


def spline_nodes(family: ViaSpline, n_joints: int) -> int:
    """Quadrature nodes of one spline genome (``ViaSpline.quadrature``)."""
    cuts = (family.quadrature_pieces + 1 + 2 * family.ramp_pieces * n_joints
            + family.via_points * n_joints)
    return (cuts - 1) * rule_size(family.quadrature_order)


def dense_nodes(family: DenseSpline) -> int:
    """Quadrature nodes of the dense family (shared by every genome)."""
    return (family.knots + 1) * rule_size(family.quadrature_order)


def _via_point_seconds(family: MultiSegment, size: int, joints: int,
                       samples: int) -> dict[str, float]:
    return {"pieces": size * samples * (family.via_points + 1) * SEGMENT_SECONDS,
            "size": size * samples * SAMPLE_SECONDS * joints / 3}


def _spline_seconds(family: ViaSpline, size: int, joints: int, samples: int) -> dict[str, float]:
    nodes = spline_nodes(family, joints)
    n = family.via_points + 2
    via_nodes = family.via_points * joints * rule_size(family.quadrature_order)
    return {"pieces": _chunks(size, nodes) * n ** 3 * SOLVE_SECONDS
            + 2 * size * n * n * joints * EINSUM_SECONDS + size * via_nodes * NODE_SECONDS,
            "size": size * (nodes - via_nodes) * NODE_SECONDS}


def _dense_seconds(family: DenseSpline, size: int, joints: int, samples: int) -> dict[str, float]:
    nodes, m = dense_nodes(family), family.genes_per_joint()
    return {"pieces": _chunks(size, nodes) * DENSE_BASIS_ARRAYS * nodes * m * BASIS_SECONDS
            + 3 * size * nodes * m * joints * MATMUL_SECONDS
            + 2 * size * m * m * joints * EINSUM_SECONDS,
            "size": size * nodes * NODE_SECONDS}


def _spline_memory(family: ViaSpline, finest: int) -> int:
    return 4 * (family.via_points + 2) ** 2 * 8


def _dense_memory(family: DenseSpline, finest: int) -> int:
    return DENSE_BASIS_ARRAYS * max(dense_nodes(family), finest) * family.genes_per_joint() * 8


# -- building and describing them
def _given(**values: Any) -> dict[str, Any]:
    """The keyword arguments the config sets (null keeps the family's own default)."""
    return {k: v for k, v in values.items() if v is not None}


def _via_point_family(config: Any) -> MultiSegment:
    if (getattr(config, "blend_fraction", None) is not None
            or getattr(config, "blend_fractions", None) is not None):
        raise ValueError("the blend is given as fractions of T: the config loader "
                         "(search.config.load_config) turns them into s on the task")
    return MultiSegment(via_points=config.via_points, via_bounds=config.via_bounds,
                        blend_duration=config.blend_duration, blend_bounds=config.blend_bounds,
                        segment_weight_bounds=config.segment_weight_bounds, name=config.name)


def _spline_family(config: Any) -> ViaSpline:
    return ViaSpline(**_given(via_points=config.via_points, swing=config.swing,
                              min_phase_steps=config.min_phase_steps,
                              max_phase_fraction=config.max_phase_fraction,
                              shape_bounds=config.shape_bounds))


def _dense_family(config: Any) -> DenseSpline:
    return DenseSpline(**_given(knots=config.knots, end_density=config.end_density,
                                accel_swing=config.accel_swing,
                                min_interval_steps=config.min_phase_steps, jumps=config.jumps))


def _via_point_text(section: Any, family: Any, g: Number) -> str:
    text = ("bilinear (1 via point at T/2)" if section.name == "bilinear" else
            f"{section.name}, {section.via_points} via point(s)")
    if section.blend_bounds is not None:
        text += f", blend searched in [{g(section.blend_bounds[0])}, {g(section.blend_bounds[1])}] s"
    else:
        text += f", blend {g(section.blend_duration)} s"
    if section.segment_weight_bounds is not None:
        text += ", segment durations searched"
    return text


def _via_point_gene_key(gene: str) -> str:
    return ("family.via_bounds" if gene.startswith("via") else
            "family.blend_bounds" if gene.startswith("blend") else
            "family.segment_weight_bounds")


def _spline_gene_key(gene: str) -> str:
    return ("family.swing" if gene.startswith("via") else
            "family.shape_bounds" if "alpha" in gene or "beta" in gene else
            "family.max_phase_fraction")


_VIA_POINT_KEYS = frozenset({"via_points", "via_bounds", "blend_duration", "blend_bounds",
                             "blend_fraction", "blend_fractions", "segment_weight_bounds"})
#: The blend in s, or as a fraction of T (which the loader turns into s on the task).
_BLEND_ALTERNATIVES = (("blend_duration", "blend_fraction"), ("blend_bounds", "blend_fractions"))
_VIA_POINTS = dict(build=_via_point_family, keys=_VIA_POINT_KEYS, text=_via_point_text,
                   seconds=_via_point_seconds, gene_key=_via_point_gene_key,
                   alternatives=_BLEND_ALTERNATIVES)

#: The families a config may name (``family.name``), name -> entry, in the order ``search
#: keys`` lists them.
FAMILIES: dict[str, FamilyEntry] = {}


def register(entry: FamilyEntry) -> FamilyEntry:
    """Make ``entry`` the family a config names ``entry.name``; returns it.

    Raises:
        ValueError: if another entry has the name.
    """
    if not isinstance(entry.name, str) or not entry.name:
        raise ValueError("a family needs a name")
    if FAMILIES.get(entry.name, entry) is not entry:
        raise ValueError(f"family {entry.name!r} is registered already")
    FAMILIES[entry.name] = entry
    return entry


def unregister(name: str) -> None:
    """Forget the family registered as ``name`` (a test's or a plugin's)."""
    del FAMILIES[name]


for _entry in (
        FamilyEntry("bilinear", via_points=1, **_VIA_POINTS,
                    description="straight lines through 1 via point at T/2, blended",
                    validate=lambda check: check_via_points(check, bilinear=True)),
        FamilyEntry("multisegment", via_points=3, **_VIA_POINTS,
                    description="straight lines through K via points, blended",
                    validate=check_via_points),
        FamilyEntry("spline", _spline_family,
                    frozenset({"via_points", "swing", "min_phase_steps", "max_phase_fraction",
                               "shape_bounds"}),
                    description="a cubic-spline path through K via points, each joint on its "
                                "own ramp-cruise-ramp time law",
                    via_points=ViaSpline.via_points, validate=check_spline,
                    text=lambda section, family, g: (
                        f"spline, {family.via_points} via point(s) on a cubic-spline path, "
                        f"each joint on its own ramp-cruise-ramp time law"),
                    memory=_spline_memory, memory_what="the spline's path matrix",
                    seconds=_spline_seconds, gene_key=_spline_gene_key),
        FamilyEntry("dense", _dense_family,
                    frozenset({"knots", "knot_budget", "end_density", "accel_swing",
                               "min_phase_steps", "jumps"}),
                    description="cubic splines of the joint accelerations at knots, denser at "
                                "the ends",
                    validate=check_dense,
                    text=lambda section, family, g: (
                        f"dense, cubic splines of the accelerations at {family.knots} interior "
                        f"knots, {g(family.end_density)} times denser at the ends"
                        + (", free to jump at the knots" if family.jumps else "")),
                    pieces_key="family.knots", memory=_dense_memory,
                    memory_what="the dense family's (samples x knots) bases",
                    seconds=_dense_seconds, gene_key=lambda gene: "family.accel_swing")):
    register(_entry)
