"""Loading a run config: read, apply overrides, build, then the checks across keys.

:func:`load_config` is the one way a run config is read. After each key is built with its type
and its own check (search.config.convert), the checks here look at keys together: the robot's
per-link lengths and its doubles, the task's grid and angles against the arm, the family's blend
windows against T, the operators against the registry; and keys given a value of their own that
the job, algorithm or family never reads are refused. Also: a robot file on its own
(:func:`load_robot`) and a results folder's saved config (:func:`load_saved_config`).
"""
from __future__ import annotations

import copy
import dataclasses
import math
import typing
from pathlib import Path
from typing import Any

import numpy as np

from search.algorithms import ALGORITHMS
from search.algorithms.base import COMMON_KEYS
from search.dynamics.arm import MAX_JOINTS
from search.trajectories.registry import FAMILIES
from search.dynamics.measures import DEFAULT_OBJECTIVES, MEASURE_UNITS, OBJECTIVES
from search.dynamics.arm import Arm
from search.trajectories.dense import DenseSpline, dense_knot_times
from search.trajectories.spline import ViaSpline
from search.config.convert import _build, _dotted_problem, set_key
from search.config.errors import ConfigError, _describe, _unknown
from search.config.schema import (DT_RANGE, MAX_POSTURE_DEG, MIN_BLEND_STEPS, OPERATORS, AlgorithmConfig, FamilyConfig, RobotConfig, RunConfig, own_keys, robot_model)
from search.config.source import _key_lines, _line_of, _read_yaml


def _under(key: str, ancestor: str) -> bool:
    return key == ancestor or key.startswith((ancestor + ".", ancestor + "["))


def load_config(path: str | Path, overrides: typing.Sequence[tuple[str, Any]] = (),
                seed: int | None = None,
                shared: typing.Sequence[tuple[str, Any]] = (),
                text: str | None = None) -> tuple[RunConfig, dict]:
    """Load and validate a run config.

    A key given a value of its own (not its default) that the config's algorithm, or its job,
    does not read is refused: ``population`` for random search, ``algorithm.*`` for Table 1.

    Args:
        path: the YAML file.
        overrides: (dotted key, value) pairs applied after reading, as ``--set`` does.
        seed: replaces the config's seed when given.
        shared: overrides an experiment gives every config: applied like ``overrides`` where
            they apply to the config's algorithm and job, left out where they do not.
        text: the file's content when the caller has read it already; ``path`` still names it
            in errors.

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

    data, node = _read_yaml(path, fail, text)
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
        set_key(data, key, copy.deepcopy(value))   # later overrides edit data, not the caller's
        overridden.append((key, f"override {key}"))
    if seed is not None:
        data["seed"] = seed
        overridden.append(("seed", "--seed"))
    inline_robot()
    data.setdefault("name", path.stem)
    _refuse_foreign_keys(data, fail)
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


def _shared_readers(shared, data: dict, overrides) -> list[tuple[str, Any, str | None]]:
    """Each experiment-wide override (key, value) with None where this config reads it, else
    who does not: ``algorithm cmaes``, ``family dense``, ``job table1``."""
    everything = list(shared) + list(overrides)
    job = next((v for k, v in reversed(everything) if k == "job"), data.get("job", "search"))
    algorithm = _section_value(data, "algorithm", "name", everything) or "ga"
    family = _section_value(data, "family", "name", everything) or "multisegment"
    reads = _reads(job, algorithm, family)
    out = []
    for key, value in shared:
        section, _, rest = key.partition(".")
        wanted = reads.get(section)
        reader = None
        if wanted is not None and rest.split(".")[0] not in wanted:
            reader = ("job table1" if job == "table1" else
                      f"algorithm {algorithm}" if section == "algorithm" else f"family {family}")
        out.append((key, value, reader))
    return out


def _applicable(shared, data: dict, overrides) -> list[tuple[str, Any]]:
    """The experiment-wide overrides that mean something for this config."""
    return [(key, value) for key, value, reader in _shared_readers(shared, data, overrides)
            if reader is None]


def unread_overrides(path: str | Path, shared: typing.Sequence[tuple[str, Any]]
                     ) -> dict[str, str]:
    """The experiment-wide overrides the config at ``path`` does not read, as key -> who does
    not read it (``algorithm cmaes``): :func:`load_config` leaves them out for this config.

    Raises:
        ConfigError: if the file cannot be read.
    """
    path = Path(path)
    data, _ = _read_yaml(path, lambda key, message, line=None: ConfigError(path, key, message,
                                                                          line))
    data = data if isinstance(data, dict) else {}
    return {key: reader for key, _, reader in _shared_readers(shared, data, ())
            if reader is not None}


#: The registry of each section whose keys depend on its ``name``, and that name's default.
_REGISTRIES = {"algorithm": (ALGORITHMS, "ga"), "family": (FAMILIES, "multisegment")}


_BASES = {"algorithm": AlgorithmConfig, "family": FamilyConfig}


def _refuse_foreign_keys(data: dict, fail: typing.Callable[..., ConfigError]) -> None:
    """Refuse a key of another entry's own (``algorithm.F`` of de in a ga config): the chosen
    entry's section has no such key. An unregistered name is refused first."""
    for section, (registry, default) in _REGISTRIES.items():
        written = data.get(section)
        if not isinstance(written, dict):
            continue
        name = written.get("name", default)
        if not isinstance(name, str):
            continue                  # its type check names it
        if name not in registry:
            raise fail(f"{section}.name", _unknown(name, list(registry)))
        entry = registry[name]
        for key in written:
            users = [n for n, other in registry.items() if other is not entry
                     and any(f.name == key for f in own_keys(_BASES[section], other.Parameters))]
            if users and key not in entry.keys:
                user = ("job table1" if data.get("job") == "table1" else
                        f"{section} {name}")
                raise fail(f"{section}.{key}", f"does not apply to {user} (read by "
                                               f"{', '.join(users)}); remove it")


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
    limits = config.robot.joint_limits_deg
    for key in ("start_deg", "end_deg"):
        for index, angle in enumerate(getattr(task, key)):
            if not math.isfinite(angle):
                raise fail(f"task.{key}[{index}]", f"angles must be finite numbers, got {angle}")
            if abs(angle) > MAX_POSTURE_DEG:
                raise fail(f"task.{key}[{index}]", f"{angle:g} deg is beyond +-{MAX_POSTURE_DEG:g} "
                                                   f"deg: no manipulator's posture; give the "
                                                   f"angle in degrees")
            if limits is not None and not limits[index][0] <= angle <= limits[index][1]:
                low, high = limits[index]
                raise fail(f"task.{key}[{index}]", f"{angle:g} deg is outside "
                                                   f"robot.joint_limits_deg[{index}] = [{low:g}, "
                                                   f"{high:g}]: no trajectory of this task is "
                                                   f"feasible")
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
    blended = family.name in ("bilinear", "multisegment") and search   # table1 reads no family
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
            raise fail(*_blame(data, "family.blend_duration", "task.duration",
                               f"{family.blend_duration} s", f"T/2 = {half} s"))
        if search and family.blend_duration < shortest * (1 - 1e-9):
            key = "family.blend_duration"
            if not _written(data, key) and _written(data, "task.steps"):
                fewest = math.ceil(MIN_BLEND_STEPS * task.duration / family.blend_duration)
                raise fail("task.steps", f"{task.steps} steps of {dt:.6g} s leave "
                                         f"family.blend_duration (the default, "
                                         f"{family.blend_duration} s) under {MIN_BLEND_STEPS} "
                                         f"time steps: raise task.steps to at least {fewest}, "
                                         f"or give family.blend_duration")
            raise fail(key, too_short(family.blend_duration))
    if family.name == "spline" and family.max_phase_fraction is not None \
            and not family.max_phase_fraction < 0.5:
        raise fail("family.max_phase_fraction", f"must be below 1/2, got "
                                                f"{family.max_phase_fraction}")
    if family.name == "spline" and family.via_points is not None and family.via_points < 2:
        raise fail("family.via_points", f"the spline path needs at least 2 via points, got "
                                        f"{family.via_points}")
    if config.table1.blend_duration > half:
        if search and not _written(data, "table1.blend_duration"):
            # The techniques drawn beside a search's front (and its default hypervolume
            # reference) use the paper's blend; on a task this short, the longest there is.
            config = dataclasses.replace(config, table1=dataclasses.replace(
                config.table1, blend_duration=half))
        else:
            raise fail(*_blame(data, "table1.blend_duration", "task.duration",
                               f"{config.table1.blend_duration} s", f"T/2 = {half} s"))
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

    if search:
        _check_family(config, data, fail)

    algorithm = config.algorithm
    for key, names in OPERATORS.items():
        operator = getattr(algorithm, key)
        if operator.name not in names:
            raise fail(f"algorithm.{key}.name", _unknown(operator.name, names, key))
    ALGORITHMS[algorithm.name].validate(algorithm, fail)
    return config


def _written(data: dict, dotted: str) -> bool:
    """Whether the config (or an override) gives ``dotted`` a value: a key it names, not a
    default."""
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _blame(data: dict, key: str, other: str, value: str, limit: str) -> tuple[str, str]:
    """(key, message) of a value over its limit: ``key`` when the config writes it, else the
    written ``other`` whose value makes the default too large (a default is no one's fault)."""
    if _written(data, key) or not _written(data, other):
        return key, f"{value} is over {limit}"
    return other, (f"makes {limit}, shorter than {key} (its default, {value}): give {key} at "
                   f"most that, or make the task longer")


#: The largest ramp-shape gene (its slope at the ramp's ends, 1 for a linear ramp) a spline
#: family may be given.
MAX_SHAPE = 100.0


def _or(value: Any, default: Any) -> Any:
    """A family key's value, or the family's own default where the config leaves it null."""
    return default if value is None else value


def _check_family(config: RunConfig, data: dict,
                  fail: typing.Callable[..., ConfigError]) -> None:
    """The family's own keys against the task: a genome to search, gene bounds that are finite
    and ordered, phases the grid can sample (the checks of the families' constructors and
    ``bounds``, as one-line errors naming the key)."""
    family, task = config.family, config.task
    dt = task.duration / task.steps
    if family.name in ("multisegment", "bilinear") and family.via_points == 0 \
            and family.blend_bounds is None and family.segment_weight_bounds is None:
        raise fail("family.via_points", "0 via points and a fixed blend leave no gene to "
                                        "search: give family.via_points or "
                                        "family.blend_bounds")
    largest = max(abs(b - a) for a, b in zip(task.start_deg, task.end_deg))   # deg
    reach = {}   # key -> the largest angle (deg) its genes may give, for the posture limit
    if family.name in ("multisegment", "bilinear"):
        reach["family.via_bounds"] = max(abs(a + g * (b - a)) for a, b in
                                         zip(task.start_deg, task.end_deg)
                                         for g in family.via_bounds)
        weights = family.segment_weight_bounds
        if weights is not None and not math.isfinite((family.via_points + 1) * weights[1]):
            raise fail("family.segment_weight_bounds[1]", f"{weights[1]!r} x "
                                                           f"{family.via_points + 1} segments "
                                                           f"overflows double precision")
    elif family.name == "spline":
        reach["family.swing"] = (max(map(abs, task.start_deg + task.end_deg))
                                 + _or(family.swing, ViaSpline.swing) * largest)
    else:
        reach["family.accel_swing"] = _or(family.accel_swing, DenseSpline.accel_swing) * largest
    for key, angle in reach.items():
        if not angle <= MAX_POSTURE_DEG:
            raise fail(key, f"lets the joints reach {angle:.3g} deg, beyond +-{MAX_POSTURE_DEG:g} "
                            f"deg (about 280 turns): no manipulator's motion")
    if family.name == "spline":
        low, high = _or(family.shape_bounds, ViaSpline.shape_bounds)
        if max(abs(low), abs(high)) > MAX_SHAPE:
            raise fail("family.shape_bounds", f"[{low!r}, {high!r}] goes beyond +-{MAX_SHAPE:g}: a "
                                              f"ramp that steep overshoots the path by hundreds "
                                              f"of times its length")
        if high - low > 6:
            raise fail("family.shape_bounds", f"[{low!r}, {high!r}] spans {high - low!r}, over "
                                              f"6: a ramp's area 1/2 + (alpha - beta)/12 must "
                                              f"stay within [0, 1] for its cruise speed to be "
                                              f"finite")
        steps = _or(family.min_phase_steps, ViaSpline.min_phase_steps)
        fraction = _or(family.max_phase_fraction, ViaSpline.max_phase_fraction)
        if steps * dt >= fraction * task.duration:
            # the written key without which it would fit
            key = ("family.max_phase_fraction" if _written(data, "family.max_phase_fraction")
                   and steps * dt < ViaSpline.max_phase_fraction * task.duration else
                   "family.min_phase_steps" if _written(data, "family.min_phase_steps")
                   else "task.steps")
            raise fail(key, f"the shortest ramp ({steps} steps of {dt:.6g} s = {steps * dt:.6g} "
                            f"s) is not shorter than the longest ({fraction!r} T = "
                            f"{fraction * task.duration:.6g} s)")
    if family.name == "dense":
        density = _or(family.end_density, DenseSpline.end_density)
        if density < 1:
            raise fail("family.end_density", f"must be at least 1 (knots equally spaced), got "
                                              f"{density!r}")
        knots = _or(family.knots, DenseSpline.knots)
        steps = _or(family.min_phase_steps, DenseSpline.min_interval_steps)
        if knots <= max(1, task.steps // MIN_BLEND_STEPS):   # else search.runs.sizing refuses it
            def shortest(k: int, r: float) -> float:
                return float(np.diff(dense_knot_times(task.duration, k, r)).min())

            least, need = shortest(knots, density), steps * dt * (1 - 1e-9)
            if least < need:
                # the written key without which it would fit, else the first written one
                fits = {"family.end_density": shortest(knots, DenseSpline.end_density) >= need,
                        "family.knots": shortest(DenseSpline.knots, density) >= need,
                        "family.min_phase_steps":
                            least >= DenseSpline.min_interval_steps * dt * (1 - 1e-9)}
                written = [k for k in fits if _written(data, k)] or ["task.steps"]
                key = next((k for k in written if fits.get(k)), written[0])
                raise fail(key, f"the shortest knot interval, {least:.3g} s, is under "
                                f"{steps} time steps of {dt:.6g} s, which the grid cannot "
                                f"sample: lower family.end_density or family.knots, or raise "
                                f"task.steps")
    if family.name in ("spline", "dense") and (family.via_points or family.knots or 0) \
            > max(1, task.steps // MIN_BLEND_STEPS):
        return                       # too many pieces for the grid: search.runs.sizing refuses it
    try:
        problem_family = FAMILIES[family.name].build(family)
        task_model = config.task_model()
        if family.name in ("spline", "dense"):
            low, high = problem_family.bounds(task_model)
        else:
            low, high = problem_family.bounds(task_model.n_joints)
    except ValueError as error:      # what the checks above do not catch
        raise fail("family", str(error)) from None
    with np.errstate(all="ignore"):
        span = high - low
        bad = ~(np.isfinite(low) & np.isfinite(high) & np.isfinite(span)
                & (span > 1e-12 * np.maximum(abs(low), abs(high))))
    if bad.any():
        index = int(np.argmax(bad))
        name = problem_family.gene_names(task_model.n_joints)[index]
        key = {"spline": "family.swing" if name.startswith("via") else
               "family.shape_bounds" if "alpha" in name or "beta" in name else
               "family.max_phase_fraction",
               "dense": "family.accel_swing"}.get(
            family.name, "family.via_bounds" if name.startswith("via") else
            "family.blend_bounds" if name.startswith("blend") else
            "family.segment_weight_bounds")
        raise fail(key, f"gives gene {name} the bounds [{low[index]:.6g}, {high[index]:.6g}]: "
                        f"a search needs finite bounds, low below high by more than rounding")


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


def load_robot(path: str | Path) -> Arm:
    """A robot YAML (the ``robot`` keys), validated as a run config's robot is.

    Raises:
        ConfigError: naming the file, the key and the line.
    """
    data, fail = _read_mapping(Path(path), "a mapping with masses and lengths")
    robot = _build(RobotConfig, data, "", fail)
    _check_robot(robot, fail, prefix="")
    return robot_model(robot)


def load_saved_config(path: str | Path, text: str | None = None) -> RunConfig:
    """A run directory's ``config.yaml``, for drawing its results rather than running it.

    The file is a resolved config. Each key is still read with its type and per-key checks; if
    today's cross-key rules (added after the run was made) refuse it, it is accepted anyway.

    ``text``: the file's content when the caller has read it already.

    Raises:
        ConfigError: if the file is missing, not YAML, or a key fails its own checks.
    """
    path = Path(path)
    try:
        return load_config(path, text=text)[0]
    except ConfigError:
        def fail(key: str, message: str, line: int | None = None) -> ConfigError:
            return ConfigError(path, key, message, line)

        data, _ = _read_yaml(path, fail, text)
        if not isinstance(data, dict):
            raise fail("", "expected a mapping of keys at the top level") from None
        return _build(RunConfig, data, "", fail)
