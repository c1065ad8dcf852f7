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
from search.dynamics.measures import DEFAULT_OBJECTIVES, OBJECTIVES
from search.trajectories.checks import FamilyCheck, too_many_pieces
from search.trajectories.protocol import family_bounds
from search.config.convert import _build, _dotted_problem, set_key
from search.config.errors import ConfigError, _describe, _unknown
from search.config.schema import (DT_RANGE, MAX_POSTURE_DEG, OPERATORS, PLANAR_ONLY_KEYS, AlgorithmConfig, FamilyConfig, RobotConfig, RunConfig, UrdfRobotConfig, _name, own_keys, robot_model)
from search.config.source import _key_lines, _line_of, _read_yaml


def _under(key: str, ancestor: str) -> bool:
    return key == ancestor or key.startswith((ancestor + ".", ancestor + "["))


def _resolve_urdf(robot: dict, folder: Path) -> None:
    """A robot's ``urdf`` path made absolute, relative to ``folder`` (the folder of the file that
    names it), so that the run's saved config still finds it; a value that is not a string is
    left for its type check."""
    urdf = robot.get("urdf")
    if isinstance(urdf, str) and urdf.strip():
        robot["urdf"] = str(Path(urdf).expanduser() if Path(urdf).expanduser().is_absolute()
                            else (folder / urdf).resolve())


def _refuse_planar_keys(robot: Any, fail: typing.Callable[..., ConfigError],
                        prefix: str = "robot.") -> None:
    """A planar arm's key beside ``urdf`` is a config meaning two robots: refused, naming it."""
    if not isinstance(robot, dict) or "urdf" not in robot:
        return
    for key in PLANAR_ONLY_KEYS:
        if key in robot:
            raise fail(f"{prefix}{key}", f"is a planar arm's key, but {prefix}urdf names a URDF "
                                         f"file, which gives the links: remove {key} (or "
                                         f"{prefix}urdf for a planar arm)")


class _Origins:
    """Where a config's values came from, so that an error names the file, the key and the line:
    the config file's lines, the overrides applied to it, the robot file inlined into it."""

    def __init__(self, path: Path):
        self.path = path
        self.lines: dict[str, int] = {}
        self.overridden: list[tuple[str, str]] = []   # (dotted key, where its value came from)
        self.robot_file: tuple[Path, dict[str, int]] | None = None  # robot came from a file

    def fail(self, key: str, message: str, line: int | None = None) -> ConfigError:
        """The error of ``key``: on the override that set it, else on the robot file's line
        (a ``robot.*`` key from one), else on the config's line."""
        for dotted, label in reversed(self.overridden):
            if key and (_under(key, dotted) or _under(dotted, key)):
                if dotted == "robot" and self.robot_file and key.startswith("robot."):
                    break  # the override named a robot file: the value is from that file
                error = ConfigError(self.path, key, f"{message} (from {label})")
                error.override = dotted
                return error
        if self.robot_file and key.startswith("robot."):
            robot_path, robot_lines = self.robot_file
            return ConfigError(robot_path, key, message,
                               line if line is not None else _line_of(robot_lines, key[6:]))
        return ConfigError(self.path, key, message,
                           line if line is not None else _line_of(self.lines, key))

    def inline_robot(self, data: dict) -> None:
        """Replace a ``robot`` naming a file (relative to the config's folder) by its keys."""
        robot = data.get("robot")
        if not isinstance(robot, str):
            return
        robot_path = Path(robot) if Path(robot).is_absolute() else self.path.parent / robot

        def fail_robot(key: str, message: str, line: int | None = None) -> ConfigError:
            if line is None:  # the file itself is the problem: point at the key naming it
                return self.fail("robot", f"robot file {robot_path}: {message}")
            return ConfigError(robot_path, f"robot.{key}" if key else "robot", message, line)

        robot_data, robot_node = _read_yaml(robot_path, fail_robot)
        if not isinstance(robot_data, dict):
            raise ConfigError(robot_path, "robot", "expected a mapping with masses and lengths, "
                              f"got {_describe(robot_data)}")
        data["robot"] = robot_data
        self.robot_file = (robot_path, _key_lines(robot_node))
        _resolve_urdf(robot_data, robot_path.parent)

    def replace_alternative(self, data: dict, key: str) -> None:
        """After an override of ``key``, drop the file's value of the key the family pairs
        with it (``FamilyEntry.alternatives``: the blend in s or as a fraction of T), so the
        override replaces the file's setting; one an earlier override gave stays (and both are
        refused)."""
        section, _, name = key.partition(".")
        written = data.get(section)
        if section != "family" or not isinstance(written, dict):
            return
        entry = FAMILIES.get(_name(written, FamilyConfig.name) or "")
        other = entry.alternative(name) if entry is not None else None
        if other in written and not any(dotted == f"family.{other}"
                                        for dotted, _ in self.overridden):
            del written[other]

    def apply(self, data: dict, overrides: typing.Sequence[tuple[str, Any]],
              seed: int | None) -> None:
        """Set each override's key in ``data`` (a ``robot.*`` one in the robot file's values),
        then the seed, remembering where each came from."""
        for key, value in overrides:
            problem = _dotted_problem(key)
            if problem:
                raise ConfigError(self.path, "override", problem)
            if key.startswith("robot."):
                self.inline_robot(data)  # so that robot.* overrides edit the robot file's values
            elif key == "robot":
                self.robot_file = None
            set_key(data, key, copy.deepcopy(value))   # later overrides edit data, not the caller's
            self.replace_alternative(data, key)
            self.overridden.append((key, f"override {key}"))
        if seed is not None:
            data["seed"] = seed
            self.overridden.append(("seed", "--seed"))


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
    origins = _Origins(path)
    fail = origins.fail
    data, node = _read_yaml(path, fail, text)
    origins.lines.update(_key_lines(node))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise fail("", f"expected a mapping of keys at the top level, got {_describe(data)}")
    if shared:
        overrides = list(_applicable(shared, data, overrides)) + list(overrides)
    origins.apply(data, overrides, seed)
    origins.inline_robot(data)
    if isinstance(data.get("robot"), dict):     # an override's urdf too (a file's is done)
        _resolve_urdf(data["robot"], (origins.robot_file[0] if origins.robot_file else
                                      path).parent)
    _refuse_planar_keys(data.get("robot"), fail)
    data.setdefault("name", path.stem)
    _refuse_foreign_keys(data, fail)
    config = _build(RunConfig, data, "", fail)
    config = _check_consistency(config, data, fail)
    _check_applicable(config, data, fail)
    return config, dataclasses.asdict(config)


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


def _check_urdf_robot(robot: UrdfRobotConfig, fail: typing.Callable[..., ConfigError],
                      prefix: str = "robot.") -> None:
    """The URDF file loads into a chain (or the loader's one line, on ``robot.urdf``)."""
    from search.dynamics.urdf import UrdfError
    try:
        robot_model(robot)
    except UrdfError as error:
        raise fail(f"{prefix}urdf", str(error)) from None
    except ImportError as error:
        raise fail(f"{prefix}urdf", str(error)) from None


def _check_robot(robot: RobotConfig, fail: typing.Callable[..., ConfigError],
                 prefix: str = "robot.") -> None:
    """1 to 6 links, one value per link in every per-link key, joint limits low < high; link
    inertias m l^2 (and the arm's reach) finite, positive doubles. A URDF robot: its file."""
    if isinstance(robot, UrdfRobotConfig):
        _check_urdf_robot(robot, fail, prefix)
        return
    n_joints = len(robot.masses)
    if not 1 <= n_joints <= MAX_JOINTS:
        raise fail(f"{prefix}masses", f"has {n_joints} values: an arm has 1 to {MAX_JOINTS} "
                                      f"links")
    if len(robot.lengths) != n_joints:
        raise fail(f"{prefix}lengths", f"has {len(robot.lengths)} values for {n_joints} masses")
    for key in ("com_offsets", "inertias", "joint_limits_deg", "torque_limits",
                "velocity_limits"):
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
    """Checks across keys; returns the config completed where a key follows from others
    (another arm's bilinear midpoint, a family's default via points, a short task's blend)."""
    _check_robot(config.robot, fail)
    config = _check_postures(config, data, fail)
    _check_objectives(config, fail)
    _check_task(config, fail)
    config = _check_family_section(config, data, fail)
    half = config.task.duration / 2
    if config.table1.blend_duration > half:
        if config.job == "search" and not _written(data, "table1.blend_duration"):
            # The techniques drawn beside a search's front (and its default hypervolume
            # reference) use the paper's blend; on a task this short, the longest there is.
            config = dataclasses.replace(config, table1=dataclasses.replace(
                config.table1, blend_duration=half))
        else:
            raise _blame(data, "table1.blend_duration", "task.duration",
                         f"{config.table1.blend_duration} s", f"T/2 = {half} s", fail)
    if config.job == "search":
        _check_gene_bounds(config, fail)
    algorithm = config.algorithm
    for key, names in OPERATORS.items():
        operator = getattr(algorithm, key)
        if operator.name not in names:
            raise fail(f"algorithm.{key}.name", _unknown(operator.name, names, key))
    entry = ALGORITHMS[algorithm.name]
    entry.validate(algorithm, fail)
    if config.job == "search":
        _check_modelled_limits(config, entry, fail)
    searched = entry.searched_objectives(algorithm)
    if searched is not None and tuple(config.objectives) != tuple(searched):
        who = algorithm.name + ("" if entry.objectives is not None else " with these settings")
        raise fail("objectives", f"{who} searches the objectives "
                                 f"{list(searched)} only (its linear programs linearise their "
                                 f"integrands), not {list(config.objectives)}")
    return config


def _check_modelled_limits(config: RunConfig, entry, fail: typing.Callable[..., ConfigError]
                           ) -> None:
    """An algorithm that steps on a model of its constraints (``needs_nodes``: slp's linear
    programs) honours only the kinds of limit it models (``Algorithm.modelled_limits``): a
    robot with another kind is refused rather than searched as if it had none."""
    if not entry.needs_nodes:
        return
    arm = config.robot_model()
    urdf = isinstance(config.robot, UrdfRobotConfig)
    limits = arm.velocity_limits
    if "velocity" not in entry.modelled_limits and limits is not None and any(
            math.isfinite(v) for v in limits):
        raise fail("robot.velocity_limits",
                   f"{entry.name} does not model velocity limits yet: "
                   + ("set robot.velocity_limits: false to search without the file's, or "
                      if urdf else "remove them, or ")
                   + "choose another algorithm (every other one honours them)")


def _check_postures(config: RunConfig, data: dict,
                    fail: typing.Callable[..., ConfigError]) -> RunConfig:
    """One angle per joint in the task, the Table 1 midpoint (another arm's: the middle of the
    straight line) and the torque limit."""
    n_joints = config.n_joints
    robot_key = "robot.urdf" if isinstance(config.robot, UrdfRobotConfig) else "robot.masses"
    for key in ("start_deg", "end_deg"):
        got = len(getattr(config.task, key))
        if got != n_joints and not _written(data, f"task.{key}"):
            raise fail(robot_key, f"a {n_joints}-link arm, but task.{key} is the paper's "
                                       f"default, {got} angles: give task.start_deg and "
                                       f"task.end_deg {n_joints} angles each")
        if got != n_joints:
            raise fail(f"task.{key}", f"needs {n_joints} angles, one per joint, got {got}")
    got = len(config.table1.bilinear_midpoint_deg)
    if got != n_joints and not _written(data, "table1.bilinear_midpoint_deg"):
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
    return config


def _check_objectives(config: RunConfig, fail: typing.Callable[..., ConfigError]) -> None:
    objectives = tuple(config.objectives)
    if objectives != DEFAULT_OBJECTIVES and config.job == "table1":
        raise fail("objectives", "does not apply to job table1 (the paper's W and peaks); "
                                 "remove it")
    if config.job == "table1" and config.n_joints != 3:   # the columns of paper.TABLE1
        raise fail("job", f"table1 is the paper's Table 1, W1..W3 and max Γ1..Γ3 of a 3-link arm "
                          f"beside its published values; this robot has {config.n_joints} "
                          f"joints: use job: search (its reports show the four techniques)")
    if config.algorithm.peak_limits is not None and objectives[1] != "peak_torque":
        raise fail("algorithm.peak_limits", f"limit the peak torque, but the second objective is "
                                            f"{objectives[1]}: use objectives [..., peak_torque]")
    units = tuple(OBJECTIVES[name].unit for name in objectives)
    if units != ("J", "Nm") and config.algorithm.hypervolume_reference is None \
            and config.job == "search":
        raise fail("objectives", f"are in {units[0]} and {units[1]}: give "
                                 f"algorithm.hypervolume_reference in those units (the default "
                                 f"is measured in J and Nm, on the paper's techniques)")


def _check_task(config: RunConfig, fail: typing.Callable[..., ConfigError]) -> None:
    """Finite postures within the joint limits, a motion, a time step doubles keep."""
    task = config.task
    limits, source, hint = _posture_limits_deg(config)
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
                                                   f"{source(index)} = [{low:g}, "
                                                   f"{high:g}] deg: no trajectory of this task is "
                                                   f"feasible{hint}")
    if tuple(task.start_deg) == tuple(task.end_deg):
        raise fail("task.end_deg", "equals task.start_deg: the arm would not move")
    dt = task.duration / task.steps
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise fail("task.duration", f"{task.duration} s over {task.steps} steps gives a time "
                   f"step of {dt:.3g} s, outside [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] s")


def _posture_limits_deg(config: RunConfig):
    """The joint limits the task's postures must respect, in degrees, (J, 2) or None; a
    function naming joint i's limits for a message (the key, or the URDF file's joint); a hint
    to end that message with."""
    robot = config.robot
    if not isinstance(robot, UrdfRobotConfig):
        return (robot.joint_limits_deg, lambda index: f"robot.joint_limits_deg[{index}]", "")
    arm = config.robot_model()
    if arm.joint_limits is None:
        return None, None, ""
    names = arm.joint_names or tuple(f"joint {i + 1}" for i in range(arm.n_joints))
    limits = tuple((math.degrees(low), math.degrees(high)) for low, high in arm.joint_limits)
    return (limits, lambda index: f"the limits of joint {index + 1} ({names[index]}) in "
                                  f"robot.urdf", " (robot.joint_limits: false ignores them)")


def _check_family_section(config: RunConfig, data: dict,
                          fail: typing.Callable[..., ConfigError]) -> RunConfig:
    """The family's default via points, then its own checks against the task."""
    family, search = config.family, config.job == "search"
    entry = FAMILIES[family.name]
    if family.via_points is None and entry.via_points is not None and search:
        family = dataclasses.replace(family, via_points=entry.via_points)
    if entry.validate is not None:
        family = entry.validate(FamilyCheck(family, config.task, search,
                                            lambda key: _written(data, key), fail)) or family
    return dataclasses.replace(config, family=family) if family is not config.family else config


def _written(data: dict, dotted: str) -> bool:
    """Whether the config (or an override) gives ``dotted`` a value: a key it names, not a
    default."""
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _blame(data: dict, key: str, other: str, value: str, limit: str,
           fail: typing.Callable[..., ConfigError]) -> ConfigError:
    """The error of a value over its limit: on ``key`` when the config writes it, else on the
    written ``other`` whose value makes the default too large (a default is no one's fault)."""
    return FamilyCheck(None, None, True, lambda k: _written(data, k), fail).blame(
        key, other, value, limit)


def _check_gene_bounds(config: RunConfig, fail: typing.Callable[..., ConfigError]) -> None:
    """A search's genes have finite, ordered bounds (what the family's constructor and
    ``bounds`` refuse, as a one-line error naming the key)."""
    family, task = config.family, config.task
    if too_many_pieces(family, task.steps):
        return                       # too many pieces for the grid: search.runs.sizing refuses it
    entry = FAMILIES[family.name]
    task_model = config.task_model()
    try:
        problem_family = config.family_model()
        low, high = family_bounds(problem_family, task_model)
    except ValueError as error:      # what the checks above do not catch
        raise fail("family", str(error)) from None
    with np.errstate(all="ignore"):
        span = high - low
        bad = ~(np.isfinite(low) & np.isfinite(high) & np.isfinite(span)
                & (span > 1e-12 * np.maximum(abs(low), abs(high))))
    if bad.any():
        index = int(np.argmax(bad))
        name = problem_family.gene_names(task_model.n_joints)[index]
        key = entry.gene_key(name) if entry.gene_key is not None else "family"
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


def load_robot(path: str | Path):
    """A robot YAML (the ``robot`` keys), validated as a run config's robot is: an
    :class:`Arm`, or a ``SpatialArm`` for one naming a ``urdf`` file (relative to the YAML's
    folder).

    Raises:
        ConfigError: naming the file, the key and the line.
    """
    data, fail = _read_mapping(Path(path), "a mapping with masses and lengths, or urdf")
    _resolve_urdf(data, Path(path).parent)
    _refuse_planar_keys(data, fail, prefix="")
    robot = _build(RobotConfig.layout(data), data, "", fail)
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
