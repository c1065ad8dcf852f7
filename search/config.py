"""Run configurations: YAML in, frozen dataclasses out, validated once here.

Every key a config may hold is a field below, with its meaning, unit and default in the field's
``doc``; ``search keys`` prints them all (that page is generated from these classes, so the two
cannot drift). The core never sees a raw dict.

Angles are given in degrees in YAML (``*_deg`` keys) and held in radians from here on.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import paper
from .algorithms import ALGORITHMS
from .algorithms.base import COMMON_KEYS
from .algorithms.deap_setup import OPERATORS as _OPERATOR_REGISTRY
from .arm import MAX_JOINTS
from .families import FAMILIES
from .measures import DEFAULT_OBJECTIVES, MEASURE_UNITS, OBJECTIVES, WORK_MEASURES
from .robot import Robot
from .task import Task


class ConfigError(ValueError):
    """A config that cannot be used: names the file, the key path and, when known, the line."""

    def __init__(self, file: str | Path | None, key: str, message: str, line: int | None = None):
        self.file, self.key, self.line, self.message = file, key, line, message
        #: the override (``--set`` or an experiment's) that supplied the bad value, if any
        self.override: str | None = None
        where = str(file) if file else ""
        if file and line is not None:
            where += f":{line}"
        text = ": ".join(part for part in (where, key, message) if part)
        # One line, whatever the file name, key or value held.
        super().__init__(text.replace("\r", "\\r").replace("\n", "\\n"))


def _describe(value: Any) -> str:
    """A short, one-line description of a YAML value for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _doc(text: str, check: typing.Callable[[Any], str | None] | None = None, **kwargs: Any) -> Any:
    metadata = {"doc": text}
    if check is not None:
        metadata["check"] = check
    return field(metadata=metadata, **kwargs)


def _positive(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    bad = [v for v in values if not v > 0]
    return None if not bad else f"must be positive, got {bad[0]}"


def _non_negative(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    bad = [v for v in values if not v >= 0]
    return None if not bad else f"must be >= 0, got {bad[0]}"


def _at_least(limit: int) -> typing.Callable[[Any], str | None]:
    return lambda value: None if value >= limit else f"must be at least {limit}, got {value}"


def _probability(value: Any) -> str | None:
    return None if value is None or 0.0 <= value <= 1.0 else f"must be in [0, 1], got {value}"


def _interval(value: Any) -> str | None:
    if value is None:
        return None
    low, high = value
    return None if low < high else f"low ({low}) must be below high ({high})"


def _unknown(value: Any, names: typing.Sequence[str], what: str = "value") -> str:
    close = difflib.get_close_matches(str(value), names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown {what} {_describe(value)}{hint}; choose one of {', '.join(names)}"


def _one_of(*names: str) -> typing.Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return None if value in names else _unknown(value, names)
    return check


def _objectives_problem(value: tuple[str, str]) -> str | None:
    for index, name in enumerate(value):
        if name not in OBJECTIVES:
            return f"[{index}]: " + _unknown(name, list(OBJECTIVES), "objective")
    if value[0] not in WORK_MEASURES:
        return (f"the first objective is the energy measure minimised: one of "
                f"{', '.join(WORK_MEASURES)}, got {value[0]!r} (put it second)")
    if value[0] == value[1]:
        return f"names {value[0]!r} twice; a front needs two different objectives"
    return None


def _file_name(value: str) -> str | None:
    """Names become directory names (results/NAME, batch groups)."""
    if not value.strip() or value in (".", "..") or any(c in value for c in "/\\\0"):
        return f"must be a non-empty name usable as a directory, got {_describe(value)}"
    return None


#: Operator names, per operator key of ``algorithm``: exactly the registered ones.
OPERATORS = {key: tuple(names) for key, names in _OPERATOR_REGISTRY.items()}

#: Largest config or robot file read (bytes): anything bigger is not one.
MAX_YAML_BYTES = 1 << 20

#: The range of time steps dt = T / N in s: outside it dt^2 (in the accelerations) leaves the
#: range where double precision keeps its digits, and no manipulator moves on such scales.
DT_RANGE = (1e-9, 1e6)

#: The shortest blend, in time steps, whose work forward differences resolve.
MIN_BLEND_STEPS = 10


@dataclass(frozen=True)
class RobotConfig:
    """The arm: a planar serial chain of 1 to 6 revolute links (see search.arm)."""

    masses: tuple[float, ...] = _doc(f"link masses in kg, one per link (1 to {MAX_JOINTS} links)",
                                     _positive)
    lengths: tuple[float, ...] = _doc("link lengths in m, one per link", _positive)
    name: str = _doc("a label for reports", default="robot")
    com_offsets: tuple[float, ...] | None = _doc(
        "per link, the distance in m of its centre of mass from its joint along the link "
        "(negative: behind the joint, as a counterweight); null: l_i / 2, a homogeneous bar",
        default=None)
    inertias: tuple[float, ...] | None = _doc(
        "per link, its inertia in kg m^2 about its centre of mass, normal to the plane; null: "
        "m_i l_i^2 / 12, a homogeneous bar", _non_negative, default=None)
    payload_mass: float = _doc("a point mass in kg rigidly held at the tip (the far end of the "
                               "last link)", _non_negative, default=0.0)
    payload_inertia: float = _doc("the payload's inertia in kg m^2 about the tip",
                                  _non_negative, default=0.0)
    gravity: float = _doc("g in m/s^2 along -y: 0 is an arm in the horizontal plane (the "
                          "paper's), 9.81 one in a vertical plane with +y up (theta1 from the "
                          "horizontal +x axis, counter-clockwise)", _non_negative, default=0.0)
    joint_limits_deg: tuple[tuple[float, float], ...] | None = _doc(
        "per joint [low, high] in degrees on its angle (theta1 absolute, the others relative, as "
        "the task's): a trajectory leaving them at any sample is infeasible; null: none",
        default=None)
    torque_limits: tuple[float, ...] | None = _doc(
        "per-joint limits on abs(Gamma_i) in Nm, a constraint (with algorithm.torque_limit too, "
        "the tighter applies); null: none", _positive, default=None)


@dataclass(frozen=True)
class TaskConfig:
    """The manoeuvre: from rest at one posture to rest at another in a fixed time."""

    start_deg: tuple[float, ...] = _doc("initial joint angles in degrees",
                                        default=(-60.0, 100.0, -20.0))
    end_deg: tuple[float, ...] = _doc("final joint angles in degrees", default=(75.0, 60.0, 20.0))
    duration: float = _doc("manoeuvre time T_F in s", _positive, default=20.0)
    steps: int = _doc("time steps N (the grid has N + 1 samples)", _at_least(3), default=2000)


@dataclass(frozen=True)
class FamilyConfig:
    """The trajectory family searched over (see search.families and search.spline for the gene
    layouts). Keys a family does not read are refused when given a value of their own."""

    name: str = _doc(", ".join(FAMILIES) + ": blended via-point lines (bilinear, multisegment), a "
                     "spline path with per-joint timing (spline), or a dense spline of knot "
                     "accelerations (dense)", _one_of(*FAMILIES), default="multisegment")
    via_points: int | None = _doc("K, interior via points (multisegment, spline); null: 3 for "
                                  "multisegment, 6 for spline; bilinear is K = 1, and only 1 "
                                  "may be written with it", _at_least(0), default=None)
    via_bounds: tuple[float, float] = _doc(
        "bounds of every via gene, as fractions of each joint's start-to-end displacement "
        "(bilinear, multisegment)", _interval, default=(-1.0, 2.0))
    blend_duration: float = _doc("blend duration in s when it is not searched (bilinear, "
                                 "multisegment); at most T/2 and, for a search, at least 10 time "
                                 "steps (10 T / N)", _positive, default=paper.BLEND_DURATION)
    blend_bounds: tuple[float, float] | None = _doc(
        "bounds in s of the blend-duration gene, within [10 T / N, T/2]; null keeps "
        "blend_duration fixed (multisegment)", _interval, default=None)
    segment_weight_bounds: tuple[float, float] | None = _doc(
        "bounds of the relative segment-duration genes; null spaces via points equally "
        "(multisegment)", _interval, default=None)
    swing: float | None = _doc("spline: how far via angles may leave the straight line, in "
                               "units of the largest joint displacement; null: 1", _positive,
                               default=None)
    min_phase_steps: int | None = _doc("spline, dense: the shortest ramp (spline) or knot "
                                       "interval (dense), in time steps of the task's grid; "
                                       "null: 10", _at_least(1), default=None)
    max_phase_fraction: float | None = _doc("spline: the longest ramp up or down, as a fraction "
                                            "of T, below 1/2; null: 0.45", _positive,
                                            default=None)
    shape_bounds: tuple[float, float] | None = _doc(
        "spline: bounds of the ramp-shape genes (1, 1 is a linear ramp); null: [-3, 3]",
        _interval, default=None)
    knots: int | None = _doc("dense: interior knots per joint; null: 24", _at_least(1),
                             default=None)
    end_density: float | None = _doc("dense: how much closer knots lie at the ends of the "
                                     "motion than in the middle; null: 8", _positive,
                                     default=None)
    accel_swing: float | None = _doc("dense: half-width of the knot-acceleration bounds, in "
                                     "velocity changes of the mean speed of the joint that "
                                     "moves most; null: 8", _positive, default=None)


@dataclass(frozen=True)
class OperatorConfig:
    """A DEAP operator and its rates."""

    name: str = _doc("operator name (selection: tournament, best; crossover: sbx, blend, "
                     "uniform; mutation: polynomial, gaussian)")
    probability: float | None = _doc("probability of applying it to a pair (crossover) or an "
                                     "individual (mutation); null: 0.9 for crossover, 1.0 for "
                                     "mutation", _probability, default=None)
    eta: float | None = _doc("distribution index of sbx and polynomial; null: 15 (sbx), "
                             "20 (polynomial)", _positive, default=None)
    gene_probability: float | None = _doc(
        "per-gene probability (mutation, uniform crossover); null: 1/D (mutation), 0.5 "
        "(uniform)", _probability, default=None)
    size: int | None = _doc("tournament size; null: 3", _at_least(2), default=None)
    sigma: float | None = _doc("gaussian mutation: standard deviation as a fraction of each "
                               "gene's range; null: 0.1", _positive, default=None)
    alpha: float | None = _doc("blend crossover alpha; null: 0.5", _positive, default=None)


@dataclass(frozen=True)
class AlgorithmConfig:
    """The search algorithm and its budget."""

    name: str = _doc(", ".join(ALGORITHMS), _one_of(*ALGORITHMS), default="ga")
    population: int = _doc("individuals per generation (ga, nsga2); cmaes: the first "
                           "restart's population (lambda, doubled at each restart)",
                           _at_least(2), default=100)
    generations: int = _doc("generations after the initial one (ga, nsga2)", _at_least(0),
                            default=50)
    evaluations: int = _doc("number of random draws (random); evaluation budget (cmaes: a "
                            "generation under way is finished)", _at_least(1), default=2000)
    batch_size: int = _doc("draws evaluated per vectorized call and log row (random)",
                           _at_least(1), default=200)
    elites: int = _doc("best individuals copied unchanged into the next generation (ga); "
                       "below population", _at_least(0), default=2)
    selection: OperatorConfig = _doc("parent selection",
                                     default=OperatorConfig(name="tournament", size=3))
    crossover: OperatorConfig = _doc("crossover", default=OperatorConfig(
        name="sbx", probability=0.9, eta=15.0))
    mutation: OperatorConfig = _doc("mutation", default=OperatorConfig(
        name="polynomial", probability=1.0, eta=20.0))
    torque_limit: tuple[float, ...] | None = _doc(
        "per-joint limits on |Gamma_i| in Nm (a constraint); null for none", _positive,
        default=None)
    hypervolume_reference: tuple[float, float] | None = _doc(
        "hypervolume reference point (W in J, peak torque in Nm); null: 1.1 x the worst of the "
        "paper's four techniques on this task", _positive, default=None)
    checkpoint_every: int = _doc("generations between checkpoints", _at_least(1), default=5)
    sigma0: float = _doc("cmaes: initial step size, as a fraction of every gene's range",
                         _positive, default=0.2)
    restarts: int = _doc("cmaes: IPOP restarts at most, per stage (each doubles the population)",
                         _at_least(0), default=9)
    peak_limits: tuple[float, ...] | None = _doc(
        "cmaes: peak-torque limits in Nm for a constraint sweep (one stage per limit, loosest "
        "first, each minimising W with max |Gamma| <= the limit); null: minimise W alone",
        _positive, default=None)


@dataclass(frozen=True)
class Table1Config:
    """Choices of the Table 1 reproduction."""

    blend_duration: float = _doc("blend duration in s of the linear and bilinear rows",
                                 _positive, default=paper.BLEND_DURATION)
    bilinear_midpoint_deg: tuple[float, ...] = _doc(
        "joint angles at T/2 of the bilinear row, in degrees",
        default=paper.BEST_BILINEAR_MIDPOINT_DEG)


@dataclass(frozen=True)
class RunConfig:
    """One run: what to move, how, by which search, from which seed."""

    name: str = _doc("run name (a directory name); default: the file's stem", _file_name,
                     default="")
    job: str = _doc("search (an optimisation) or table1 (the paper's Table 1)",
                    _one_of("search", "table1"), default="search")
    seed: int = _doc("seed of every random draw of the run", _at_least(0), default=0)
    objectives: tuple[str, str] = _doc(
        "the two objectives of a search: first the energy measure minimised (absolute_work, the "
        "paper's W = sum_i sum_k abs(Gamma_i thetadot_i) dt in J; positive_work, sum_i sum_k "
        "max(0, Gamma_i thetadot_i) dt in J, only what the drives deliver; squared_torque, "
        "sum_i sum_k Gamma_i^2 dt in N^2 m^2 s, a proxy for copper losses), then the other axis "
        "of a front (peak_torque, max_i max_t abs(Gamma_i) in Nm, or another of those "
        "measures); ga, cmaes and random minimise the first", _objectives_problem,
        default=DEFAULT_OBJECTIVES)
    robot: RobotConfig = _doc("the arm, inline or as a path to a robot YAML",
                              default=RobotConfig(masses=(0.1, 0.1, 0.05),
                                                  lengths=(0.08, 0.07, 0.03), name="paper"))
    task: TaskConfig = _doc("the manoeuvre", default=TaskConfig())
    family: FamilyConfig = _doc("the trajectory family", default=FamilyConfig())
    algorithm: AlgorithmConfig = _doc("the search", default=AlgorithmConfig())
    table1: Table1Config = _doc("Table 1 choices", default=Table1Config())
    refine_factor: int = _doc("the best trajectory is re-evaluated on a grid this many times "
                              "finer", _at_least(2), default=10)
    plots: bool = _doc("draw figures at the end of the run", default=True)

    # Derived views for the core, in SI units.
    def robot_model(self) -> Robot:
        return robot_model(self.robot)

    def task_model(self) -> Task:
        return Task(start=tuple(np.radians(self.task.start_deg)),
                    end=tuple(np.radians(self.task.end_deg)),
                    duration=self.task.duration, steps=self.task.steps)


def robot_model(robot: RobotConfig) -> Robot:
    """The :class:`Robot` a validated robot config describes, in SI units (limits in rad)."""
    limits = None
    if robot.joint_limits_deg is not None:
        limits = tuple((math.radians(low), math.radians(high))
                       for low, high in robot.joint_limits_deg)
    return Robot(masses=robot.masses, lengths=robot.lengths, name=robot.name,
                 com_offsets=robot.com_offsets, inertias=robot.inertias,
                 payload_mass=robot.payload_mass, payload_inertia=robot.payload_inertia,
                 gravity=robot.gravity, joint_limits=limits, torque_limits=robot.torque_limits)


@dataclass(frozen=True)
class ExperimentConfig:
    """A batch: configs x seeds x a grid of overrides, run together by ``search batch``."""

    configs: tuple[str, ...] = _doc("run configs, as paths relative to the experiment file")
    seeds: tuple[int, ...] = _doc("seeds, distinct and >= 0; every config runs once per seed",
                                  default=(0,))
    overrides: dict[str, tuple[Any, ...]] = _doc(
        "dotted config key -> list of values; the batch runs every combination", default=None)
    name: str = _doc("experiment name (a directory name); default: the file's stem",
                     _file_name, default="")


# ----------------------------------------------------------------------------- loading


def _key_lines(node: yaml.Node | None, prefix: str = "",
               _seen: set[int] | None = None) -> dict[str, int]:
    """Map dotted key paths, and ``key[i]`` list items, to 1-based YAML line numbers."""
    seen = set() if _seen is None else _seen
    lines: dict[str, int] = {}
    if node is None or id(node) in seen:  # an alias walked before (aliases may be recursive)
        return lines
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = f"{prefix}.{key_node.value}" if prefix else str(key_node.value)
            lines[path] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, path, seen))
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            path = f"{prefix}[{index}]"
            lines[path] = item.start_mark.line + 1
            lines.update(_key_lines(item, path, seen))
    return lines


def _find_duplicate(node: yaml.Node | None) -> tuple[str, int, int] | None:
    """The first key given twice in one mapping: (dotted key, first line, second line)."""
    stack, seen = [(node, "")], set()
    while stack:
        node, prefix = stack.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for key_node, value_node in node.value:
                key = key_node.value if isinstance(key_node, yaml.ScalarNode) else id(key_node)
                path = f"{prefix}.{key}" if prefix else str(key)
                line = key_node.start_mark.line + 1
                if key in first and key != "<<":
                    return path, first[key], line
                first[key] = line
                stack.append((value_node, path))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{prefix}[{i}]") for i, item in enumerate(node.value))
    return None


_LAST_PART = re.compile(r"(\[\d+\]|\.[^.\[\]]*)$")


def _line_of(lines: dict[str, int], key: str) -> int | None:
    """The line of ``key``, else of its nearest ancestor in the YAML (``a.b[1]`` -> ``a.b``)."""
    while key:
        if key in lines:
            return lines[key]
        parent = _LAST_PART.sub("", key, count=1)
        if parent == key:
            return None
        key = parent
    return None


def _under(key: str, ancestor: str) -> bool:
    return key == ancestor or key.startswith((ancestor + ".", ancestor + "["))


def _type_name(hint: Any) -> str:
    """A reader's name for a config type: 'number', 'list of numbers', '[number, number] or null'."""
    names = {float: "number", int: "integer", str: "string", bool: "true/false", Any: "value"}
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}s"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is dict:
        return f"mapping of key to {_type_name(args[1])}"
    if dataclasses.is_dataclass(hint):
        return "mapping"
    return names.get(hint, getattr(hint, "__name__", str(hint)))


_LOOKS_NUMERIC = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def _coerce(value: Any, hint: Any, key: str, fail: typing.Callable[[str, str], ConfigError]) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, key, fail)
    if hint is Any:
        return value
    if origin is dict:
        if not isinstance(value, dict):
            raise fail(key, f"expected a mapping, got {_describe(value)}")
        return {str(k): _coerce(v, args[1], f"{key}.{k}", fail) for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise fail(key, f"expected a mapping of {hint.__name__} keys, got {_describe(value)}")
        return _build(hint, value, key, fail)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise fail(key, f"expected a list, got {_describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not value:
                raise fail(key, "expected a non-empty list")
            return tuple(_coerce(v, args[0], f"{key}[{i}]", fail) for i, v in enumerate(value))
        if len(value) != len(args):
            raise fail(key, f"expected a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{key}[{i}]", fail)
                     for i, (v, a) in enumerate(zip(value, args)))
    if hint is bool:
        if not isinstance(value, bool):
            raise fail(key, f"expected true or false, got {_describe(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(key, f"expected an integer, got {_describe(value)}")
        return value
    if hint is float:
        if isinstance(value, str) and _LOOKS_NUMERIC.match(value):
            raise fail(key, f"expected a number, got the string {_describe(value)} (YAML reads "
                            f"1e-4 as text: write 1.0e-4)")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(key, f"expected a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise fail(key, f"expected a finite number, got {_describe(value)}")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise fail(key, f"expected a string, got {_describe(value)}")
        return value
    raise TypeError(f"unsupported config type {_type_name(hint)}")  # a bug here, not in the YAML


def _build(cls: type, data: dict, prefix: str, fail: typing.Callable[[str, str], ConfigError]):
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            path = f"{prefix}.{key}" if prefix else str(key)
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise fail(path, f"unknown key{hint}; valid keys here: {', '.join(fields)}")
    values = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        if name in data:
            value = _coerce(data[name], hints[name], path, fail)
            check = f.metadata.get("check")
            if check is not None and value is not None:
                problem = check(value)
                if problem:
                    raise fail(path, problem)
            values[name] = value
        elif f.default is dataclasses.MISSING:
            raise fail(path, "required key is missing")
    return cls(**values)


def _read_yaml(path: Path, fail_file: typing.Callable[..., ConfigError]) -> tuple[Any, yaml.Node]:
    """Read one YAML file; ``fail_file(key, message, line=None)`` makes the errors."""
    try:
        regular, size = path.is_file(), path.stat().st_size if path.is_file() else 0
    except (OSError, ValueError):
        regular, size = False, 0
    if path.exists() and not path.is_dir() and not regular:  # /dev/zero, a FIFO: never ends
        raise fail_file("", "not a regular file")
    if size > MAX_YAML_BYTES:
        raise fail_file("", f"over {MAX_YAML_BYTES // 2**20} MiB: not a config")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise fail_file("", "file not found") from None
    except IsADirectoryError:
        raise fail_file("", "is a directory, not a YAML file") from None
    except UnicodeDecodeError:
        raise fail_file("", "cannot read: not a UTF-8 text file") from None
    except OSError as error:
        raise fail_file("", f"cannot read: {error.strerror or error}") from None
    except ValueError as error:  # e.g. a NUL in the path
        raise fail_file("", f"cannot read: {error}") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        problem = ", ".join(p for p in (error.context, error.problem) if p) or "invalid YAML"
        raise fail_file("", f"YAML syntax error: {problem}",
                        mark.line + 1 if mark is not None else None) from None
    except yaml.YAMLError as error:
        raise fail_file("", f"YAML syntax error: {error}") from None
    except RecursionError:
        raise fail_file("", "YAML syntax error: nested too deeply") from None
    duplicate = _find_duplicate(node)
    if duplicate is not None:
        key, first, line = duplicate
        raise fail_file(key, f"duplicate key (first given on line {first})", line)
    return data, node


def set_key(data: dict, dotted: str, value: Any) -> None:
    """Set ``a.b.c = value`` in a nested dict, creating mappings on the way."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``a.b=v`` (v read as YAML) into ("a.b", v)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(None, "--set", f"expected KEY=VALUE, got {text!r}")
    try:
        return key, yaml.safe_load(raw)
    except yaml.MarkedYAMLError as error:
        raise ConfigError(None, f"--set {key}", f"cannot read value {raw!r} as YAML: "
                          f"{error.problem or error.context}") from None
    except (yaml.YAMLError, RecursionError):
        raise ConfigError(None, f"--set {key}", f"cannot read value {raw!r} as YAML") from None


def _dotted_problem(key: Any) -> str | None:
    if not isinstance(key, str) or not key:
        return f"expected a dotted config key such as task.steps, got {_describe(key)}"
    if any(not part.strip() for part in key.split(".")):
        return f"{key!r} has an empty part; expected a dotted key such as task.steps"
    return None


def load_config(path: str | Path, overrides: typing.Sequence[tuple[str, Any]] = (),
                seed: int | None = None,
                shared: typing.Sequence[tuple[str, Any]] = ()) -> tuple[RunConfig, dict]:
    """Load and validate a run config.

    A key given a value of its own (not its default) that the config's algorithm, or its job,
    does not read is refused: ``population`` for random search, ``algorithm.*`` for Table 1.

    Args:
        path: the YAML file.
        overrides: (dotted key, value) pairs applied after reading, as ``--set`` does.
        seed: replaces the config's seed when given.
        shared: overrides an experiment gives every config: applied like ``overrides`` where
            they apply to the config's algorithm and job, left out where they do not.

    Returns:
        (config, resolved): the validated config and the plain dict it was built from, with the
        robot file inlined, to be saved beside the results.

    Raises:
        ConfigError: with the file, key path and line of the first problem. A value that came
        from an override names it (and has no line); one from the robot file names that file.
    """
    path = Path(path)
    lines: dict[str, int] = {}
    overridden: list[tuple[str, str]] = []        # (dotted key, where its value came from)
    robot_file: list[tuple[Path, dict[str, int]]] = []  # set when robot came from a file

    def fail(key: str, message: str, line: int | None = None) -> ConfigError:
        for dotted, label in reversed(overridden):
            if key and (_under(key, dotted) or _under(dotted, key)):
                if dotted == "robot" and robot_file and key.startswith("robot."):
                    break  # the override named a robot file: the value is from that file
                error = ConfigError(path, key, f"{message} (from {label})")
                error.override = dotted
                return error
        if robot_file and key.startswith("robot."):
            robot_path, robot_lines = robot_file[0]
            return ConfigError(robot_path, key, message,
                               line if line is not None else _line_of(robot_lines, key[6:]))
        return ConfigError(path, key, message, line if line is not None else _line_of(lines, key))

    def inline_robot() -> None:
        robot = data.get("robot")
        if not isinstance(robot, str):
            return
        robot_path = Path(robot) if Path(robot).is_absolute() else path.parent / robot

        def fail_robot(key: str, message: str, line: int | None = None) -> ConfigError:
            if line is None:  # the file itself is the problem: point at the key naming it
                return fail("robot", f"robot file {robot_path}: {message}")
            return ConfigError(robot_path, f"robot.{key}" if key else "robot", message, line)

        robot_data, robot_node = _read_yaml(robot_path, fail_robot)
        if not isinstance(robot_data, dict):
            raise ConfigError(robot_path, "robot", "expected a mapping with masses and lengths, "
                              f"got {_describe(robot_data)}")
        data["robot"] = robot_data
        robot_file[:] = [(robot_path, _key_lines(robot_node))]

    data, node = _read_yaml(path, fail)
    lines.update(_key_lines(node))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise fail("", f"expected a mapping of keys at the top level, got {_describe(data)}")
    if shared:
        shared = _applicable(shared, data, overrides)
        overrides = list(shared) + list(overrides)
    for key, value in overrides:
        problem = _dotted_problem(key)
        if problem:
            raise ConfigError(path, "override", problem)
        if key.startswith("robot."):
            inline_robot()  # so that robot.* overrides edit the robot file's values
        elif key == "robot":
            robot_file.clear()
        set_key(data, key, value)
        overridden.append((key, f"override {key}"))
    if seed is not None:
        data["seed"] = seed
        overridden.append(("seed", "--seed"))
    inline_robot()
    data.setdefault("name", path.stem)
    config = _build(RunConfig, data, "", fail)
    config = _check_consistency(config, data, fail)
    _check_applicable(config, data, fail)
    resolved = dataclasses.asdict(config)
    return config, resolved


def _reads(job: str, algorithm: str, family_name: str) -> dict[str, frozenset[str] | None]:
    """The keys of each section the job and its algorithm read (None: all of them)."""
    if job == "table1":
        return {"algorithm": frozenset(), "family": frozenset()}
    entry = ALGORITHMS.get(algorithm)
    family = FAMILIES.get(family_name)
    return {"algorithm": None if entry is None else COMMON_KEYS | entry.keys,
            "family": None if family is None else family.keys | {"name"}}


def _section_value(data: dict, section: str, key: str, overrides) -> Any:
    for dotted, value in reversed(list(overrides)):
        if dotted == f"{section}.{key}":
            return value
    written = data.get(section)
    return written.get(key) if isinstance(written, dict) else None


def _applicable(shared, data: dict, overrides) -> list[tuple[str, Any]]:
    """The experiment-wide overrides that mean something for this config."""
    everything = list(shared) + list(overrides)
    job = next((v for k, v in reversed(everything) if k == "job"), data.get("job", "search"))
    algorithm = _section_value(data, "algorithm", "name", everything) or "ga"
    family = _section_value(data, "family", "name", everything) or "multisegment"
    reads = _reads(job, algorithm, family)
    kept = []
    for key, value in shared:
        section, _, rest = key.partition(".")
        wanted = reads.get(section)
        if wanted is not None and rest.split(".")[0] not in wanted:
            continue
        kept.append((key, value))
    return kept


def _check_applicable(config: RunConfig, data: dict,
                      fail: typing.Callable[..., ConfigError]) -> None:
    """Refuse keys with values of their own that the job or the algorithm never reads."""
    reads = _reads(config.job, config.algorithm.name, config.family.name)
    for section, wanted in reads.items():
        written = data.get(section)
        if wanted is None or not isinstance(written, dict):
            continue
        defaults = {f.name: f.default for f in dataclasses.fields(type(getattr(config, section)))}
        for key in written:
            if key in wanted or key not in defaults:
                continue
            if getattr(getattr(config, section), key) == defaults[key]:
                continue
            user = ("job table1" if config.job == "table1" else
                    f"algorithm {config.algorithm.name}" if section == "algorithm" else
                    f"family {config.family.name}")
            if section == "algorithm" and config.job != "table1":
                users = [n for n, c in ALGORITHMS.items() if key in c.keys]
                hint = f" (read by {', '.join(users)})" if users else ""
            else:
                hint = ""
            raise fail(f"{section}.{key}", f"does not apply to {user}{hint}; remove it")


def _check_robot(robot: RobotConfig, fail: typing.Callable[..., ConfigError],
                 prefix: str = "robot.") -> None:
    """1 to 6 links, one value per link in every per-link key, joint limits low < high; link
    inertias m l^2 (and the arm's reach) finite, positive doubles."""
    n_joints = len(robot.masses)
    if not 1 <= n_joints <= MAX_JOINTS:
        raise fail(f"{prefix}masses", f"has {n_joints} values: an arm has 1 to {MAX_JOINTS} "
                                      f"links")
    if len(robot.lengths) != n_joints:
        raise fail(f"{prefix}lengths", f"has {len(robot.lengths)} values for {n_joints} masses")
    for key in ("com_offsets", "inertias", "joint_limits_deg", "torque_limits"):
        values = getattr(robot, key)
        if values is not None and len(values) != n_joints:
            raise fail(f"{prefix}{key}", f"has {len(values)} values for {n_joints} links, one per "
                                         f"link")
    for index, (low, high) in enumerate(robot.joint_limits_deg or ()):
        if not low < high:
            raise fail(f"{prefix}joint_limits_deg[{index}]",
                       f"low ({low}) must be below high ({high}) deg")
    with np.errstate(all="ignore"):
        masses, lengths = (np.asarray(v, dtype=float) for v in (robot.masses, robot.lengths))
        inertia = masses * lengths ** 2 * masses.sum() * lengths.sum() ** 2
    for index, value in enumerate(inertia):
        if not (np.isfinite(value) and value > 0):
            raise fail(f"{prefix}lengths[{index}]",
                       f"mass {masses[index]:g} kg and length {lengths[index]:g} m give inertias "
                       f"outside double precision; give them in kg and m")
    try:
        robot_model(robot)
    except ValueError as error:  # what the checks above do not catch; the arm says which field
        raise fail(prefix.rstrip(".") or "robot", str(error)) from None


def _check_consistency(config: RunConfig, data: dict,
                       fail: typing.Callable[..., ConfigError]) -> RunConfig:
    """Checks across keys; returns the config with bilinear's via_points set to its K = 1."""
    _check_robot(config.robot, fail)
    n_joints = len(config.robot.masses)
    written_task = data.get("task") if isinstance(data.get("task"), dict) else {}
    for key in ("start_deg", "end_deg"):
        got = len(getattr(config.task, key))
        if got != n_joints and key not in written_task:
            raise fail("robot.masses", f"a {n_joints}-link arm, but task.{key} is the paper's "
                                       f"default, {got} angles: give task.start_deg and "
                                       f"task.end_deg {n_joints} angles each")
        if got != n_joints:
            raise fail(f"task.{key}", f"needs {n_joints} angles, one per joint, got {got}")
    written_table1 = data.get("table1") if isinstance(data.get("table1"), dict) else {}
    got = len(config.table1.bilinear_midpoint_deg)
    if got != n_joints and "bilinear_midpoint_deg" not in written_table1:
        # The paper's midpoint is for its 3 links: another arm's bilinear technique (a reference
        # on its fronts) goes through the middle of the straight line instead.
        midpoint = tuple(0.5 * (a + b) for a, b in zip(config.task.start_deg,
                                                      config.task.end_deg))
        config = dataclasses.replace(config, table1=dataclasses.replace(
            config.table1, bilinear_midpoint_deg=midpoint))
    elif got != n_joints:
        raise fail("table1.bilinear_midpoint_deg", f"needs {n_joints} angles, got {got}")
    limit = config.algorithm.torque_limit
    if limit is not None and len(limit) != n_joints:
        raise fail("algorithm.torque_limit", f"needs {n_joints} values, one per joint, "
                                             f"got {len(limit)}")
    objectives = tuple(config.objectives)
    if objectives != DEFAULT_OBJECTIVES and config.job == "table1":
        raise fail("objectives", "does not apply to job table1 (the paper's W and peaks); "
                                 "remove it")
    if config.algorithm.peak_limits is not None and objectives[1] != "peak_torque":
        raise fail("algorithm.peak_limits", f"limit the peak torque, but the second objective is "
                                            f"{objectives[1]}: use objectives [..., peak_torque]")
    units = tuple(MEASURE_UNITS[OBJECTIVES[name]] for name in objectives)
    if units != ("J", "Nm") and config.algorithm.hypervolume_reference is None \
            and config.job == "search":
        raise fail("objectives", f"are in {units[0]} and {units[1]}: give "
                                 f"algorithm.hypervolume_reference in those units (the default "
                                 f"is measured in J and Nm, on the paper's techniques)")

    task, family = config.task, config.family
    if not all(map(math.isfinite, task.start_deg + task.end_deg)):
        raise fail("task.start_deg", "angles must be finite numbers")
    if tuple(task.start_deg) == tuple(task.end_deg):
        raise fail("task.end_deg", "equals task.start_deg: the arm would not move")
    dt = task.duration / task.steps
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise fail("task.duration", f"{task.duration} s over {task.steps} steps gives a time "
                   f"step of {dt:.3g} s, outside [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] s")
    half = task.duration / 2
    shortest = MIN_BLEND_STEPS * task.duration / task.steps
    search = config.job == "search"

    def too_short(value: float) -> str:
        return (f"{value} s is under {MIN_BLEND_STEPS} time steps ({MIN_BLEND_STEPS} x "
                f"{task.duration} s / {task.steps} steps = {shortest:.6g} s): forward "
                f"differences under-report the work of blends only a few samples long; raise it "
                f"or make task.steps larger")

    entry = FAMILIES[family.name]
    if family.via_points is None and entry.via_points is not None and search:
        family = dataclasses.replace(family, via_points=entry.via_points)
        config = dataclasses.replace(config, family=family)
    blended = family.name in ("bilinear", "multisegment")
    bounds = family.blend_bounds
    if blended and bounds is not None:
        if bounds[0] <= 0:
            raise fail("family.blend_bounds[0]", f"must be positive, got {bounds[0]}")
        if bounds[1] > half:
            raise fail("family.blend_bounds[1]", f"{bounds[1]} s is over T/2 = {half} s")
        if search and bounds[0] < shortest * (1 - 1e-9):
            raise fail("family.blend_bounds[0]", too_short(bounds[0]))
    elif blended:
        if family.blend_duration > half:
            raise fail("family.blend_duration",
                       f"{family.blend_duration} s is over T/2 = {half} s")
        if search and family.blend_duration < shortest * (1 - 1e-9):
            raise fail("family.blend_duration", too_short(family.blend_duration))
    if family.name == "spline" and family.max_phase_fraction is not None \
            and not family.max_phase_fraction < 0.5:
        raise fail("family.max_phase_fraction", f"must be below 1/2, got "
                                                f"{family.max_phase_fraction}")
    if family.name == "spline" and family.via_points is not None and family.via_points < 2:
        raise fail("family.via_points", f"the spline path needs at least 2 via points, got "
                                        f"{family.via_points}")
    if config.table1.blend_duration > half:
        raise fail("table1.blend_duration", f"{config.table1.blend_duration} s is over "
                                            f"T/2 = {half} s")
    weights = family.segment_weight_bounds
    if weights is not None and weights[0] <= 0:
        raise fail("family.segment_weight_bounds[0]", f"must be positive, got {weights[0]}")
    if family.name == "bilinear":
        written = data.get("family")
        if isinstance(written, dict) and "via_points" in written and family.via_points != 1:
            raise fail("family.via_points", f"is {family.via_points}, but bilinear has exactly "
                                            "1 via point (K = 1): drop the key, or use "
                                            "family.name: multisegment")
        config = dataclasses.replace(config, family=dataclasses.replace(family, via_points=1))

    algorithm = config.algorithm
    for key, names in OPERATORS.items():
        operator = getattr(algorithm, key)
        if operator.name not in names:
            raise fail(f"algorithm.{key}.name", _unknown(operator.name, names, key))
    if algorithm.name == "ga" and algorithm.elites >= algorithm.population:
        raise fail("algorithm.elites", f"must be below algorithm.population "
                                       f"({algorithm.population}), got {algorithm.elites}")
    if algorithm.name == "nsga2" and algorithm.population % 4:
        raise fail("algorithm.population", f"must be a multiple of 4 for nsga2, "
                                           f"got {algorithm.population}")
    return config


def _read_mapping(path: Path, expected: str
                  ) -> tuple[dict, typing.Callable[..., ConfigError]]:
    """A YAML file holding a mapping, and the error maker that gives its keys' lines."""
    lines: dict[str, int] = {}

    def fail(key: str, message: str, line: int | None = None) -> ConfigError:
        return ConfigError(path, key, message, line if line is not None else _line_of(lines, key))

    data, node = _read_yaml(path, fail)
    lines.update(_key_lines(node))
    if not isinstance(data, dict):
        raise fail("", f"expected {expected}, got {_describe(data)}")
    return data, fail


def load_robot(path: str | Path) -> Robot:
    """A robot YAML (the ``robot`` keys), validated as a run config's robot is.

    Raises:
        ConfigError: naming the file, the key and the line.
    """
    data, fail = _read_mapping(Path(path), "a mapping with masses and lengths")
    robot = _build(RobotConfig, data, "", fail)
    _check_robot(robot, fail, prefix="")
    return robot_model(robot)


def load_saved_config(path: str | Path) -> RunConfig:
    """A run directory's ``config.yaml``, for drawing its results rather than running it.

    The file is a resolved config. Each key is still read with its type and per-key checks; if
    today's cross-key rules (added after the run was made) refuse it, it is accepted anyway.

    Raises:
        ConfigError: if the file is missing, not YAML, or a key fails its own checks.
    """
    path = Path(path)
    try:
        return load_config(path)[0]
    except ConfigError:
        def fail(key: str, message: str, line: int | None = None) -> ConfigError:
            return ConfigError(path, key, message, line)

        data, _ = _read_yaml(path, fail)
        if not isinstance(data, dict):
            raise fail("", "expected a mapping of keys at the top level") from None
        return _build(RunConfig, data, "", fail)


def load_experiment(path: str | Path) -> ExperimentConfig:
    """Load and validate an experiment file; every config it names is loaded once to check it.

    Raises:
        ConfigError: for the experiment file or any config it names. A problem that an override
        value causes names ``overrides.KEY`` of the experiment file.
    """
    path = Path(path)
    data, fail = _read_mapping(path, "a mapping of keys at the top level")
    if "overrides" in data and data["overrides"] is None:  # `overrides:` with nothing under it
        data = {k: v for k, v in data.items() if k != "overrides"}
    data.setdefault("name", path.stem)
    experiment = _build(ExperimentConfig, data, "", fail)
    written = experiment.configs
    experiment = dataclasses.replace(
        experiment, overrides=experiment.overrides or {},
        configs=tuple(str((path.parent / c).resolve()) for c in experiment.configs))
    if not experiment.configs:
        raise fail("configs", "needs at least one config")
    for index, seed in enumerate(experiment.seeds):
        if seed < 0:
            raise fail(f"seeds[{index}]", f"must be at least 0, got {seed}")
        if seed in experiment.seeds[:index]:
            raise fail(f"seeds[{index}]", f"seed {seed} is given twice; seeds must be distinct")
    for key, values in experiment.overrides.items():
        problem = _dotted_problem(key)
        if problem:
            raise fail(f"overrides.{key}", problem)
        if not values:
            raise fail(f"overrides.{key}", "needs at least one value")
    names: dict[str, int] = {}
    for index, config in enumerate(experiment.configs):
        if not Path(config).is_file():
            raise fail(f"configs[{index}]", f"config file {written[index]} not found "
                                            f"(paths are relative to the experiment file)")
        for combination in override_grid(experiment.overrides):
            try:
                name = load_config(config, shared=combination)[0].name
            except ConfigError as error:
                values = dict(combination)
                if error.override in values:
                    bare = error.message.removesuffix(f" (from override {error.override})")
                    raise fail(f"overrides.{error.override}",
                               f"value {_describe(values[error.override])} in "
                               f"{written[index]}: {error.key}: {bare}") from None
                context = ", ".join(f"{k}={v!r}" for k, v in combination)
                raise ConfigError(error.file, error.key, f"{error.message} (in experiment "
                                  f"{path}, configs[{index}]"
                                  + (f", with {context}" if context else "") + ")",
                                  error.line) from None
        if names.setdefault(name, index) != index:
            raise fail(f"configs[{index}]", f"{written[index]} is named '{name}' like "
                       f"{written[names[name]]}: their runs would share one directory; give one "
                       f"a `name:`")
    return experiment


def override_grid(overrides: dict[str, tuple[Any, ...]]) -> list[list[tuple[str, Any]]]:
    """Every combination of the override values, as lists of (key, value)."""
    import itertools
    keys = list(overrides)
    return [list(zip(keys, values)) for values in itertools.product(*overrides.values())]


def _yaml_value(value: Any) -> str:
    """A default as it would be written in YAML: [1.0, 2.0], null, true, ''."""
    if isinstance(value, tuple):
        value = list(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
    return text[:-4].strip() if text.endswith("\n...") or text.endswith(" ...") else text


def describe_keys() -> str:
    """A Markdown reference of every config key, generated from the dataclasses above."""
    out = ["# Config keys", "",
           "Generated by `search keys > configs/README.md` from `search/config.py` (a test checks "
           "that this page and the loader agree). Angles are in degrees in YAML, everything else "
           "in SI units.", ""]

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        out.append(f"## `{prefix or 'top level'}`: {cls.__doc__.strip().splitlines()[0]}")
        out.append("")
        out.append("| key | type | default | meaning |")
        out.append("|---|---|---|---|")
        nested = []
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            path = f"{prefix}.{f.name}" if prefix else f.name
            if f.default is dataclasses.MISSING:
                default = "required"
            elif dataclasses.is_dataclass(f.default):
                default = "see below"
            else:
                default = f"`{_yaml_value(f.default)}`"
            kind = _type_name(hint)
            out.append(f"| `{path}` | {kind} | {default} | {f.metadata.get('doc', '')} |")
            if dataclasses.is_dataclass(hint):
                nested.append((hint, path))
        out.append("")
        seen = set()
        for hint, path in nested:
            if hint is OperatorConfig and hint in seen:
                continue
            seen.add(hint)
            walk(hint, path if hint is not OperatorConfig else "algorithm.<operator>")

    walk(RunConfig, "")
    out.append("# Experiment keys (`search batch`)")
    out.append("")
    walk(ExperimentConfig, "experiment")
    return "\n".join(out) + "\n"
