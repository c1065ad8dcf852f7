"""Every key a config may hold: the frozen dataclasses, each field's doc, default and check.

Each field's ``doc`` gives its meaning, unit and default, and its ``check`` the per-value rule
(the registries of algorithms, families, operators and objectives decide which names exist).
``search keys`` prints them all (search.config.docs), so the page and the loader cannot drift.
Angles are given in degrees in YAML (``*_deg`` keys) and held in radians by the models.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import os
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

from search.dynamics import paper
from search.algorithms import ALGORITHMS
from search.algorithms.deap_setup import OPERATORS as _OPERATOR_REGISTRY
from search.dynamics.arm import MAX_JOINTS
from search.trajectories.registry import FAMILIES
from search.dynamics.measures import DEFAULT_OBJECTIVES, OBJECTIVES
from search.dynamics.arm import Arm
from search.dynamics.task import MAX_POSTURE_DEG, MIN_BLEND_STEPS, Task  # noqa: F401 (the config's limits)
from search.config.errors import _describe, _unknown

if typing.TYPE_CHECKING:
    from search.dynamics.spatial import SpatialArm
from search.dynamics.keys import at_least, interval, key, non_negative, positive, probability


_doc, _positive, _non_negative, _at_least = key, positive, non_negative, at_least
_probability, _interval = probability, interval


def _one_of(*names: str) -> typing.Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        return None if value in names else _unknown(value, names)
    return check


def _registered(registry: dict) -> typing.Callable[[Any], str | None]:
    """A check that the value names an entry of ``registry`` as it is when the check runs (an
    entry registered after import counts)."""
    def check(value: Any) -> str | None:
        return None if value in registry else _unknown(value, list(registry))
    return check


def own_keys(base: type, parameters: type | None) -> list[dataclasses.Field]:
    """The fields of an entry's parameter dataclass that the section ``base`` lacks: the keys of
    that entry's own."""
    if parameters is None:
        return []
    shared = {f.name for f in dataclasses.fields(base)}
    return [f for f in dataclasses.fields(parameters) if f.name not in shared]


@functools.lru_cache(maxsize=None)
def section_class(base: type, name: str, parameters: type | None) -> type:
    """The section dataclass of the entry ``name`` of a registry: ``base`` itself, or, when the
    entry's ``parameters`` hold keys of their own (:func:`own_keys`), a subclass with those
    fields after ``base``'s. A config's saved copy then lists the shared keys, as every
    config does, and that entry's own keys after them."""
    fields = own_keys(base, parameters)
    if not fields:
        return base
    hints = typing.get_type_hints(parameters)
    spec = []
    for f in fields:
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise TypeError(f"{parameters.__name__}.{f.name}, a key of {name}'s own, needs a "
                            f"default")
        spec.append((f.name, hints[f.name], dataclasses.field(
            default=f.default, default_factory=f.default_factory, metadata=f.metadata)))
    return dataclasses.make_dataclass(f"{base.__name__}_{name}", spec, bases=(base,),
                                      frozen=True, namespace={"__module__": __name__,
                                                              "__doc__": base.__doc__})


def _name(data: dict, default: str) -> str | None:
    name = data.get("name", default)
    return name if isinstance(name, str) else None


def _objectives_problem(value: tuple[str, str]) -> str | None:
    for index, name in enumerate(value):
        if name not in OBJECTIVES:
            return f"[{index}]: " + _unknown(name, list(OBJECTIVES), "objective")
    if not OBJECTIVES[value[0]].energy:
        energy = [name for name, objective in OBJECTIVES.items() if objective.energy]
        return (f"the first objective is the energy measure minimised: one of "
                f"{', '.join(energy)}, got {value[0]!r} (put it second)")
    if value[0] == value[1]:
        return f"names {value[0]!r} twice; a front needs two different objectives"
    return None


def _file_name(value: str) -> str | None:
    """Names become directory names (results/NAME, batch groups)."""
    if not value.strip() or value in (".", "..") or any(c in value for c in "/\\\0"):
        return f"must be a non-empty name usable as a directory, got {_describe(value)}"
    return None


def _half_fraction(value: float) -> str | None:
    """A fraction of the task's duration a blend may last: in (0, 1/2]."""
    return None if 0 < value <= 0.5 else f"must be a fraction of T in (0, 1/2], got {value}"


def _half_fractions(value: tuple[float, float]) -> str | None:
    """Bounds of a blend as fractions of the task's duration: ordered, each in (0, 1/2]."""
    for index, fraction in enumerate(value):
        problem = _half_fraction(fraction)
        if problem:
            return f"[{index}]: {problem}"
    return _interval(value)


#: Operator names, per operator key of ``algorithm``: exactly the registered ones.
OPERATORS = {key: tuple(names) for key, names in _OPERATOR_REGISTRY.items()}

#: The range of time steps dt = T / N in s: outside it dt^2 (in the accelerations) leaves the
#: range where double precision keeps its digits, and no manipulator moves on such scales.
DT_RANGE = (1e-9, 1e6)



@dataclass(frozen=True)
class RobotConfig:
    """The arm: a planar serial chain of 1 to 6 revolute links (see search.dynamics.arm)."""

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
    velocity_limits: tuple[float, ...] | None = _doc(
        "per-joint limits on abs(dtheta_i/dt) in rad/s, a constraint checked at every sample of "
        "the task's grid; null: none", _positive, default=None)

    @classmethod
    def layout(cls, data: dict) -> type:
        """The section class of a ``robot`` mapping: :class:`UrdfRobotConfig` when it names a
        ``urdf`` file, else the planar arm's."""
        return UrdfRobotConfig if isinstance(data, dict) and "urdf" in data else cls


def _gravity_vector(value: tuple[float, float, float]) -> str | None:
    return None if all(math.isfinite(g) for g in value) else "must be finite"


@dataclass(frozen=True)
class UrdfRobotConfig:
    """Or the arm from a URDF file (robot.urdf, no planar key beside it), 1 to 7 joints in 3-D.

    The serial chain of revolute joints from base_link to tip_link, with the file's masses,
    inertias and limits (see search.dynamics.urdf)."""

    urdf: str = _doc("the URDF file, relative to the file that names it (the config or the "
                     "robot YAML); a run's saved config holds its absolute path. Needs "
                     "pinocchio: pip install -e '.[urdf]'")
    base_link: str | None = _doc("the link fixed to the world, whose frame is the base's "
                                 "(gravity is given in it); null: the file's root link",
                                 default=None)
    tip_link: str | None = _doc("the last link of the chain, whose frame's origin is the tip "
                                "(where the payload sits); null: the one leaf below a moving "
                                "joint (a tree that branches needs it)", default=None)
    gravity: tuple[float, float, float] = _doc(
        "the gravitational acceleration [gx, gy, gz] in m/s^2 in the base link's frame; "
        "[0, 0, 0]: none", _gravity_vector, default=(0.0, 0.0, -9.81))
    payload_mass: float = _doc("a point mass in kg rigidly held at the tip frame's origin",
                               _non_negative, default=0.0)
    payload_inertia: float = _doc("the payload's inertia in kg m^2, isotropic about the tip",
                                  _non_negative, default=0.0)
    joint_limits: bool = _doc("the file's position limits as constraints (and the task's "
                              "postures checked against them); false: none", default=True)
    velocity_limits: bool = _doc("the file's velocity limits as constraints, abs(dq_i/dt) <= "
                                 "v_max_i at every sample; false: none", default=True)
    torque_limits: bool = _doc("the file's effort limits as constraints, abs(Gamma_i) <= "
                               "tau_max_i (with algorithm.torque_limit too, the tighter "
                               "applies); false: none", default=True)
    name: str | None = _doc("a label for reports; null: the file's robot name", default=None)


#: The keys of a planar ``robot`` that a URDF robot takes from its file instead.
PLANAR_ONLY_KEYS = ("masses", "lengths", "com_offsets", "inertias", "joint_limits_deg")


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
    """The trajectory family searched over (see search.trajectories for the gene layouts).
    Keys a family does not read are refused when given a value of their own."""

    name: str = _doc("the family, one of those registered (listed below)",
                     _registered(FAMILIES), default="multisegment")
    via_points: int | None = _doc("K, interior via points (multisegment, spline); null: 3 for "
                                  "multisegment, 6 for spline; bilinear is K = 1, and only 1 "
                                  "may be written with it", _at_least(0), default=None)
    via_bounds: tuple[float, float] = _doc(
        "bounds of every via gene, as fractions of each joint's start-to-end displacement "
        "(bilinear, multisegment)", _interval, default=(-1.0, 2.0))
    blend_duration: float = _doc("blend duration in s when it is not searched (bilinear, "
                                 "multisegment); at most T/2 and, for a search, at least 10 time "
                                 "steps (10 T / N); not with blend_fraction",
                                 _positive, default=paper.BLEND_DURATION)
    blend_bounds: tuple[float, float] | None = _doc(
        "bounds in s of the blend-duration gene, within [10 T / N, T/2]; null keeps "
        "blend_duration fixed (multisegment); not with blend_fractions", _interval,
        default=None)
    blend_fraction: float | None = _doc(
        "the blend duration when it is not searched, as a fraction of T in (0, 1/2], instead "
        "of blend_duration; where the grid resolves no blend that short, 10 time steps "
        "(10 T / N); null: blend_duration", _half_fraction, default=None)
    blend_fractions: tuple[float, float] | None = _doc(
        "bounds of the blend-duration gene as fractions of T, within (0, 1/2], instead of "
        "blend_bounds (an override of one replaces the other; a run's saved config holds the "
        "seconds); a lower bound under 10 time steps becomes 10 time steps (10 T / N); null: "
        "blend_bounds", _half_fractions, default=None)
    segment_weight_bounds: tuple[float, float] | None = _doc(
        "bounds of the relative segment-duration genes; null spaces via points equally "
        "(multisegment)", _interval, default=None)
    swing: float | None = _doc("spline: how far via angles may leave the straight line, in "
                               "units of the largest joint displacement; null: 1", _positive,
                               default=None)
    min_phase_steps: int | None = _doc("spline, dense: the shortest ramp (spline) or knot "
                                       "interval (dense), in time steps of the task's grid; "
                                       "null: 10 (spline), 2 (dense)", _at_least(1),
                                       default=None)
    max_phase_fraction: float | None = _doc("spline: the longest ramp up or down, as a fraction "
                                            "of T, below 1/2; null: 0.45", _positive,
                                            default=None)
    shape_bounds: tuple[float, float] | None = _doc(
        "spline: bounds of the ramp-shape genes (1, 1 is a linear ramp), at most 6 apart and "
        "within [-100, 100]; null: [-3, 3]", _interval, default=None)
    knots: int | None = _doc("dense: interior knots per joint (with knot_budget, at least "
                             "this many); null: 24", _at_least(1), default=None)
    knot_budget: int | None = _doc(
        "dense: interior knots over all joints: each joint gets knot_budget / J knots (J the "
        "arm's joints, rounded up), at least knots and at most what the task's grid resolves "
        "(so 96: 48 a joint on a 2-link arm, knots alone on 3 and more); null: knots alone",
        _at_least(1), default=None)
    end_density: float | None = _doc("dense: how much closer knots lie at the ends of the "
                                     "motion than in the middle, at least 1; null: 8",
                                     _positive, default=None)
    accel_swing: float | None = _doc("dense: half-width of the knot-acceleration bounds, in "
                                     "velocity changes of the mean speed of the joint that "
                                     "moves most; null: 8", _positive, default=None)
    jumps: bool | None = _doc("dense: let the accelerations, and so the torques, jump at the "
                              "knots (two genes per knot interval and joint, a C1 motion), as "
                              "a motion that holds a peak-torque limit switches its torques; "
                              "null: false (one gene per knot, a C2 motion)", default=None)

    @classmethod
    def layout(cls, data: dict) -> type:
        """The section class for the family ``data`` names: with its own keys, if any."""
        entry = FAMILIES.get(_name(data, cls.name))
        return cls if entry is None else section_class(cls, entry.name, entry.Parameters)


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

    name: str = _doc("the algorithm, one of those registered (listed below)",
                     _registered(ALGORITHMS), default="ga")
    population: int = _doc("individuals per generation; cmaes: the first restart's "
                           "population (lambda, doubled at each restart)",
                           _at_least(2), default=100)
    generations: int = _doc("generations after the initial one", _at_least(0), default=50)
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
        "per-joint limits on |Gamma_i| in Nm, a constraint: the violation (the excess in Nm) "
        "is kept beside the objectives and compared by Deb's rules (feasible first, then the "
        "smaller violation); null for none", _positive,
        default=None)
    hypervolume_reference: tuple[float, float] | None = _doc(
        "hypervolume reference point (W in J, peak torque in Nm); null: 2 x the largest work "
        "and the largest peak torque of the paper's four techniques and of the sharpest "
        "straight-line motion (blends of 10 time steps) on this task and arm, the peak at most "
        "1.1 x the largest torque limit when every joint has one; a run whose front does not "
        "reach it says so (best.json's hypervolume_note)", _positive, default=None)
    checkpoint_every: int = _doc("generations between checkpoints", _at_least(1), default=5)
    sigma0: float = _doc("cmaes: initial step size, as a fraction of every gene's range",
                         _positive, default=0.2)
    restarts: int = _doc("cmaes: IPOP restarts at most, per stage (each doubles the population)",
                         _at_least(0), default=9)
    peak_limits: tuple[float, ...] | None = _doc(
        "cmaes: peak-torque limits in Nm for a constraint sweep (one stage per limit, loosest "
        "first, each minimising W with max |Gamma| <= the limit); null: minimise W alone",
        _positive, default=None)

    @classmethod
    def layout(cls, data: dict) -> type:
        """The section class for the algorithm ``data`` names: with its own keys, if any."""
        entry = ALGORITHMS.get(_name(data, cls.name))
        return cls if entry is None else section_class(cls, entry.name, entry.Parameters)


@dataclass(frozen=True)
class Table1Config:
    """Choices of the Table 1 reproduction."""

    blend_duration: float = _doc("blend duration in s of the linear and bilinear rows, at "
                                 "most T/2 (a search's techniques, left at the default on a "
                                 "task shorter than twice it: T/2)", _positive,
                                 default=paper.BLEND_DURATION)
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
        "the two objectives of a search (listed below): first an energy measure, the one "
        "minimised, then the other axis of a front (any other objective); the single-objective "
        "algorithms minimise the first", _objectives_problem,
        default=DEFAULT_OBJECTIVES)
    robot: RobotConfig = _doc("the arm, inline or as a path to a robot YAML: a planar arm "
                              "(robot.masses, robot.lengths, ...) or one from a URDF file "
                              "(robot.urdf, ...)",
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
    def robot_model(self) -> "Arm | SpatialArm":
        return robot_model(self.robot)

    @property
    def n_joints(self) -> int:
        """The robot's number of joints J (a URDF robot's: its chain's)."""
        return robot_joints(self.robot)

    def task_model(self) -> Task:
        return Task(start=tuple(np.radians(self.task.start_deg)),
                    end=tuple(np.radians(self.task.end_deg)),
                    duration=self.task.duration, steps=self.task.steps)

    def family_model(self) -> Any:
        """The trajectory family the config names (``FAMILIES[family.name].build``), built on
        the first call and kept: the loader's checks, the size check, the problem and the
        figures of one run share it."""
        family = self.__dict__.get("_family_model")
        if family is None:
            family = FAMILIES[self.family.name].build(self.family)
            object.__setattr__(self, "_family_model", family)   # a cache, not a field
        return family


def robot_joints(robot: "RobotConfig | UrdfRobotConfig") -> int:
    """The number of joints of a robot config (a URDF robot's file is read, once)."""
    if isinstance(robot, UrdfRobotConfig):
        return robot_model(robot).n_joints
    return len(robot.masses)


def robot_model(robot: "RobotConfig | UrdfRobotConfig") -> "Arm | SpatialArm":
    """The arm a validated robot config describes, in SI units (limits in rad): an
    :class:`Arm`, or for a URDF robot a :class:`search.dynamics.spatial.SpatialArm` (its file
    read once per config and kept).

    Raises:
        search.dynamics.urdf.UrdfError: a URDF file that is not a usable chain.
        ImportError: a URDF robot without pinocchio installed.
    """
    if isinstance(robot, UrdfRobotConfig):
        return _urdf_model(robot, *_file_stamp(robot.urdf))
    limits = None
    if robot.joint_limits_deg is not None:
        limits = tuple((math.radians(low), math.radians(high))
                       for low, high in robot.joint_limits_deg)
    return Arm(masses=robot.masses, lengths=robot.lengths, name=robot.name,
                 com_offsets=robot.com_offsets, inertias=robot.inertias,
                 payload_mass=robot.payload_mass, payload_inertia=robot.payload_inertia,
                 gravity=robot.gravity, joint_limits=limits, torque_limits=robot.torque_limits,
                 velocity_limits=robot.velocity_limits)


def _file_stamp(path: str) -> tuple[int, int]:
    """(size, mtime in ns) of a file, (-1, -1) if it cannot be read: a URDF edited during a
    session is read again."""
    try:
        stat = os.stat(path)
    except OSError:
        return -1, -1
    return stat.st_size, stat.st_mtime_ns


@functools.lru_cache(maxsize=32)
def _urdf_model(robot: UrdfRobotConfig, size: int, mtime: int) -> "SpatialArm":
    """The SpatialArm of a URDF robot config, its limits switched on or off as it says."""
    from search.dynamics.urdf import load_urdf
    arm = load_urdf(robot.urdf, base_link=robot.base_link, tip_link=robot.tip_link,
                    gravity=robot.gravity, payload_mass=robot.payload_mass,
                    payload_inertia=robot.payload_inertia, name=robot.name)
    off = {key: None for key in ("joint_limits", "velocity_limits", "torque_limits")
           if not getattr(robot, key)}
    return dataclasses.replace(arm, **off) if off else arm


@dataclass(frozen=True)
class ExperimentConfig:
    """A batch: configs x seeds x a grid of overrides, run together by ``search batch``."""

    configs: tuple[str, ...] = _doc("run configs, as paths relative to the experiment file")
    seeds: tuple[int, ...] = _doc("seeds, distinct and >= 0; every config runs once per seed",
                                  default=(0,))
    overrides: dict[str, tuple[Any, ...]] = _doc(
        "dotted config key -> list of values; the batch runs every combination. A key that "
        "some configs' algorithm, family or job does not read is left out of their runs, with "
        "a warning (and in summary.md and the batch's manifest.json); one that no config reads "
        "is refused", default=None)
    name: str = _doc("experiment name (a directory name); default: the file's stem",
                     _file_name, default="")
