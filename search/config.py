"""Run configurations: YAML in, frozen dataclasses out, validated once here.

Every key a config may hold is a field below, with its meaning, unit and default in the field's
``doc``; ``search keys`` prints them all (that page is generated from these classes, so the two
cannot drift). The core never sees a raw dict.

Angles are given in degrees in YAML (``*_deg`` keys) and held in radians from here on.
"""
from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import paper
from .robot import Robot
from .task import Task


class ConfigError(ValueError):
    """A config that cannot be used: names the file, the key path and, when known, the line."""

    def __init__(self, file: str | Path | None, key: str, message: str, line: int | None = None):
        self.file, self.key, self.line = file, key, line
        where = str(file) if file else "<config>"
        if line is not None:
            where += f":{line}"
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")


def _doc(text: str, check: typing.Callable[[Any], str | None] | None = None, **kwargs: Any) -> Any:
    metadata = {"doc": text}
    if check is not None:
        metadata["check"] = check
    return field(metadata=metadata, **kwargs)


def _positive(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    return None if all(v > 0 for v in values) else "must be positive"


def _at_least(limit: int) -> typing.Callable[[Any], str | None]:
    return lambda value: None if value >= limit else f"must be at least {limit}"


def _probability(value: Any) -> str | None:
    return None if value is None or 0.0 <= value <= 1.0 else "must be in [0, 1]"


def _interval(value: Any) -> str | None:
    if value is None:
        return None
    low, high = value
    return None if low < high else f"low ({low}) must be below high ({high})"


def _one_of(*names: str) -> typing.Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        if value in names:
            return None
        close = difflib.get_close_matches(str(value), names, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        return f"unknown value '{value}'{hint}; choose one of {', '.join(names)}"
    return check


@dataclass(frozen=True)
class RobotConfig:
    """The arm: one homogeneous bar per link."""

    masses: tuple[float, ...] = _doc("link masses in kg, one per link", _positive)
    lengths: tuple[float, ...] = _doc("link lengths in m, one per link", _positive)
    name: str = _doc("a label for reports", default="robot")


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
    """The trajectory family searched over (see search.families for the gene layout)."""

    name: str = _doc("bilinear or multisegment", _one_of("bilinear", "multisegment"),
                     default="multisegment")
    via_points: int = _doc("K, interior via points (multisegment; bilinear is K = 1)",
                           _at_least(0), default=3)
    via_bounds: tuple[float, float] = _doc(
        "bounds of every via gene, as fractions of each joint's start-to-end displacement",
        _interval, default=(-1.0, 2.0))
    blend_duration: float = _doc("blend duration in s when it is not searched", _positive,
                                 default=paper.BLEND_DURATION)
    blend_bounds: tuple[float, float] | None = _doc(
        "bounds in s of the blend-duration gene; null keeps blend_duration fixed", _interval,
        default=None)
    segment_weight_bounds: tuple[float, float] | None = _doc(
        "bounds of the relative segment-duration genes; null spaces via points equally",
        _interval, default=None)


@dataclass(frozen=True)
class OperatorConfig:
    """A DEAP operator and its rates."""

    name: str = _doc("operator name (selection: tournament, best; crossover: sbx, blend, "
                     "uniform; mutation: polynomial, gaussian)")
    probability: float | None = _doc("probability of applying it to an individual or pair",
                                     _probability, default=None)
    eta: float | None = _doc("distribution index of sbx and polynomial", _positive, default=None)
    gene_probability: float | None = _doc(
        "per-gene probability (mutation, uniform crossover); null means 1/D", _probability,
        default=None)
    size: int | None = _doc("tournament size", _at_least(2), default=None)
    sigma: float | None = _doc("gaussian mutation: standard deviation as a fraction of each "
                               "gene's range", _positive, default=None)
    alpha: float | None = _doc("blend crossover alpha", _positive, default=None)


@dataclass(frozen=True)
class AlgorithmConfig:
    """The search algorithm and its budget."""

    name: str = _doc("random, ga or nsga2", _one_of("random", "ga", "nsga2"), default="ga")
    population: int = _doc("individuals per generation (ga, nsga2)", _at_least(2), default=100)
    generations: int = _doc("generations after the initial one (ga, nsga2)", _at_least(0),
                            default=50)
    evaluations: int = _doc("number of random draws (random)", _at_least(1), default=2000)
    batch_size: int = _doc("draws evaluated per vectorized call and log row (random)",
                           _at_least(1), default=200)
    elites: int = _doc("best individuals copied unchanged into the next generation (ga)",
                       _at_least(0), default=2)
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
    checkpoint_every: int = _doc("generations between checkpoints (ga, nsga2)", _at_least(1),
                                 default=5)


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

    name: str = _doc("run name; default: the file's stem", default="")
    job: str = _doc("search (an optimisation) or table1 (the paper's Table 1)",
                    _one_of("search", "table1"), default="search")
    seed: int = _doc("seed of every random draw of the run", _at_least(0), default=0)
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
        return Robot(masses=self.robot.masses, lengths=self.robot.lengths, name=self.robot.name)

    def task_model(self) -> Task:
        return Task(start=tuple(np.radians(self.task.start_deg)),
                    end=tuple(np.radians(self.task.end_deg)),
                    duration=self.task.duration, steps=self.task.steps)


@dataclass(frozen=True)
class ExperimentConfig:
    """A batch: configs x seeds x a grid of overrides, run together by ``search batch``."""

    configs: tuple[str, ...] = _doc("run configs, as paths relative to the experiment file")
    seeds: tuple[int, ...] = _doc("seeds; every config runs once per seed", default=(0,))
    overrides: dict[str, tuple[Any, ...]] = _doc(
        "dotted config key -> list of values; the batch runs every combination", default=None)
    name: str = _doc("experiment name; default: the file's stem", default="")


# ----------------------------------------------------------------------------- loading


def _key_lines(node: yaml.Node, prefix: str = "") -> dict[str, int]:
    """Map dotted key paths to 1-based YAML line numbers."""
    lines: dict[str, int] = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = f"{prefix}.{key_node.value}" if prefix else str(key_node.value)
            lines[path] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, path))
    return lines


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", str(hint)).replace("typing.", "")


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
            raise fail(key, f"expected a mapping, got {type(value).__name__}")
        return {str(k): _coerce(v, args[1], f"{key}.{k}", fail) for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise fail(key, f"expected a mapping, got {type(value).__name__}")
        return _build(hint, value, key, fail)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise fail(key, f"expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not value:
                raise fail(key, "expected a non-empty list")
            return tuple(_coerce(v, args[0], f"{key}[{i}]", fail) for i, v in enumerate(value))
        if len(value) != len(args):
            raise fail(key, f"expected a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{key}[{i}]", fail) for i, (v, a) in enumerate(zip(value, args)))
    if hint is bool:
        if not isinstance(value, bool):
            raise fail(key, f"expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(key, f"expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(key, f"expected a number, got {value!r}")
        if not np.isfinite(value):
            raise fail(key, f"expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise fail(key, f"expected a string, got {value!r}")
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
            raise fail(path, f"unknown key{hint}")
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
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise fail_file("", "file not found") from None
    except OSError as error:
        raise fail_file("", f"cannot read: {error.strerror}") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or "invalid YAML"
        raise fail_file("", f"YAML syntax error: {problem}",
                        mark.line + 1 if mark is not None else None) from None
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
    if not sep or not key:
        raise ConfigError(None, "--set", f"expected KEY=VALUE, got '{text}'")
    try:
        return key.strip(), yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ConfigError(None, f"--set {key}", f"cannot read value '{raw}'") from None


def load_config(path: str | Path, overrides: typing.Sequence[tuple[str, Any]] = (),
                seed: int | None = None) -> tuple[RunConfig, dict]:
    """Load and validate a run config.

    Args:
        path: the YAML file.
        overrides: (dotted key, value) pairs applied after reading, as ``--set`` does.
        seed: replaces the config's seed when given.

    Returns:
        (config, resolved): the validated config and the plain dict it was built from, with the
        robot file inlined, to be saved beside the results.

    Raises:
        ConfigError: with the file, key path and line of the first problem.
    """
    path = Path(path)
    lines: dict[str, int] = {}

    def fail(key: str, message: str, line: int | None = None) -> ConfigError:
        return ConfigError(path, key, message, line if line is not None else lines.get(key))

    data, node = _read_yaml(path, fail)
    lines.update(_key_lines(node))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise fail("", "expected a mapping of keys at the top level")
    for key, value in overrides:
        set_key(data, key, value)
    if seed is not None:
        data["seed"] = seed
    robot = data.get("robot")
    if isinstance(robot, str):
        robot_path = (path.parent / robot) if not Path(robot).is_absolute() else Path(robot)

        def fail_robot(key: str, message: str, line: int | None = None) -> ConfigError:
            return ConfigError(robot_path, key, message, line)

        robot_data, _ = _read_yaml(robot_path, fail_robot)
        if not isinstance(robot_data, dict):
            raise fail("robot", f"{robot_path} does not hold a mapping")
        data["robot"] = robot_data
    data.setdefault("name", path.stem)
    config = _build(RunConfig, data, "", fail)
    _check_consistency(config, fail)
    resolved = dataclasses.asdict(config)
    return config, resolved


def _check_consistency(config: RunConfig, fail: typing.Callable[..., ConfigError]) -> None:
    n_joints = len(config.robot.masses)
    if len(config.robot.lengths) != n_joints:
        raise fail("robot.lengths", f"has {len(config.robot.lengths)} values for {n_joints} masses")
    for key in ("start_deg", "end_deg"):
        if len(getattr(config.task, key)) != n_joints:
            raise fail(f"task.{key}", f"needs {n_joints} angles, one per joint")
    if n_joints != 3:
        raise fail("robot.masses", "the paper's closed-form dynamics supports 3 links only")
    if len(config.table1.bilinear_midpoint_deg) != n_joints:
        raise fail("table1.bilinear_midpoint_deg", f"needs {n_joints} angles")
    limit = config.algorithm.torque_limit
    if limit is not None and len(limit) != n_joints:
        raise fail("algorithm.torque_limit", f"needs {n_joints} values, one per joint")
    half = config.task.duration / 2
    if config.family.blend_duration > half:
        raise fail("family.blend_duration", f"must be at most T/2 = {half} s")
    if config.table1.blend_duration > half:
        raise fail("table1.blend_duration", f"must be at most T/2 = {half} s")
    bounds = config.family.blend_bounds
    if bounds is not None and (bounds[0] <= 0 or bounds[1] > half):
        raise fail("family.blend_bounds", f"must lie in (0, T/2 = {half}] s")
    weights = config.family.segment_weight_bounds
    if weights is not None and weights[0] <= 0:
        raise fail("family.segment_weight_bounds", "must be positive")
    if config.algorithm.name == "nsga2" and config.algorithm.population % 4:
        raise fail("algorithm.population", "must be a multiple of 4 for nsga2")


def load_experiment(path: str | Path) -> ExperimentConfig:
    """Load and validate an experiment file; every config it names is loaded once to check it.

    Raises:
        ConfigError: for the experiment file or any config it names.
    """
    path = Path(path)
    lines: dict[str, int] = {}

    def fail(key: str, message: str, line: int | None = None) -> ConfigError:
        return ConfigError(path, key, message, line if line is not None else lines.get(key))

    data, node = _read_yaml(path, fail)
    lines.update(_key_lines(node))
    if not isinstance(data, dict):
        raise fail("", "expected a mapping of keys at the top level")
    data.setdefault("name", path.stem)
    experiment = _build(ExperimentConfig, data, "", fail)
    experiment = dataclasses.replace(
        experiment, overrides=experiment.overrides or {},
        configs=tuple(str((path.parent / c).resolve()) for c in experiment.configs))
    if not experiment.configs:
        raise fail("configs", "needs at least one config")
    if not experiment.seeds or len(set(experiment.seeds)) != len(experiment.seeds):
        raise fail("seeds", "needs distinct seeds")
    for key, values in experiment.overrides.items():
        if not values:
            raise fail(f"overrides.{key}", "needs at least one value")
    for config in experiment.configs:
        for combination in override_grid(experiment.overrides):
            load_config(config, combination)
    return experiment


def override_grid(overrides: dict[str, tuple[Any, ...]]) -> list[list[tuple[str, Any]]]:
    """Every combination of the override values, as lists of (key, value)."""
    import itertools
    keys = list(overrides)
    return [list(zip(keys, values)) for values in itertools.product(*overrides.values())]


def describe_keys() -> str:
    """A Markdown reference of every config key, generated from the dataclasses above."""
    out = ["# Config keys", "", "Generated by `search keys` from `search/config.py`.", ""]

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
                default = f"`{f.default!r}`"
            kind = hint.__name__ if dataclasses.is_dataclass(hint) else _type_name(hint)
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
