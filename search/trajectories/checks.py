"""The shipped families' checks of their ``family`` keys against the task, as one-line errors
naming the key (the checks of the families' constructors and ``bounds``, made before any is
built). Each registry entry (``registry.FamilyEntry.validate``) calls its own.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from search.dynamics.task import MAX_POSTURE_DEG, MIN_BLEND_STEPS
from search.trajectories.dense import DenseSpline, dense_knot_times
from search.trajectories.spline import ViaSpline

#: The largest ramp-shape gene (its slope at the ramp's ends, 1 for a linear ramp) a spline
#: family may be given.
MAX_SHAPE = 100.0


def too_many_pieces(family: Any, steps: int) -> tuple[str, int, int, str] | None:
    """(key, value, most, why) for the first family key with more pieces than a grid of
    ``steps`` time steps resolves, or None. Via points (bilinear, multisegment, spline) each
    need a blend or ramp of ``MIN_BLEND_STEPS`` steps; the dense family's knots are evaluated
    on their own quadrature, so its intervals need only its ``min_phase_steps`` (default 2)
    steps each, and its knots at most steps / min_phase_steps - 1 (their mean interval that
    long: the shortest, nearer the ends, is checked by :func:`check_dense`). Also what keeps a
    huge count from being built at all."""
    knot_steps = _or(getattr(family, "min_phase_steps", None), DenseSpline.min_interval_steps)
    for key, most, why in (
            ("via_points", max(1, steps // MIN_BLEND_STEPS),
             f"leave pieces under {MIN_BLEND_STEPS} steps"),
            ("knots", max(1, steps // max(1, knot_steps) - 1),
             f"leave knot intervals under {knot_steps} steps")):
        value = getattr(family, key, None)
        if value is not None and value > most:
            return key, value, most, why
    return None


@dataclass(frozen=True)
class FamilyCheck:
    """What a family's validation gets from the config loader.

    Attributes:
        section: the ``family`` section, each key through its own check.
        task: the ``task`` section (angles in degrees, duration in s, steps), checked.
        search: whether the job searches (Table 1 reads no family; some checks are a search's).
        written: whether the config (or an override) writes a dotted key.
        fail: ``fail(dotted key, message)``, the error to raise.
    """

    section: Any
    task: Any
    search: bool
    written: Callable[[str], bool]
    fail: Callable[[str, str], Exception]

    @property
    def dt(self) -> float:
        return self.task.duration / self.task.steps

    def largest_displacement(self) -> float:
        """The largest joint displacement of the task, deg."""
        return max(abs(b - a) for a, b in zip(self.task.start_deg, self.task.end_deg))

    def blame(self, key: str, other: str, value: str, limit: str) -> Exception:
        """The error of a value over its limit: on ``key`` when the config writes it, else on
        the written ``other`` whose value makes the default too large."""
        if self.written(key) or not self.written(other):
            return self.fail(key, f"{value} is over {limit}")
        return self.fail(other, f"makes {limit}, shorter than {key} (its default, {value}): "
                                f"give {key} at most that, or make the task longer")

    def reach(self, key: str, angle: float) -> None:
        """Refuse genes of ``key`` that let a joint reach ``angle`` deg beyond any posture."""
        if not angle <= MAX_POSTURE_DEG:
            raise self.fail(key, f"lets the joints reach {angle:.3g} deg, beyond "
                                 f"+-{MAX_POSTURE_DEG:g} deg (about 280 turns): no "
                                 f"manipulator's motion")


def _or(value: Any, default: Any) -> Any:
    """A family key's value, or the family's own default where the config leaves it null."""
    return default if value is None else value


def resolve_blend_fractions(check: FamilyCheck) -> Any:
    """The section with its blend given as fractions of T (``blend_fraction``,
    ``blend_fractions``) turned into s on the task (``blend_duration``, ``blend_bounds``; the
    fraction keys then null). A blend the grid cannot resolve, under ``MIN_BLEND_STEPS`` time
    steps, becomes that many steps: the user wrote no seconds to refuse. Refuses a config that
    gives one setting both ways, and a grid too coarse for any blend within the fractions."""
    family, task, fail = check.section, check.task, check.fail
    if family.blend_fraction is None and family.blend_fractions is None:
        return family
    for fraction, seconds, what in (("blend_fraction", "blend_duration", "the fixed blend"),
                                    ("blend_fractions", "blend_bounds", "the blend's bounds")):
        if (getattr(family, fraction) is not None and getattr(family, seconds) is not None
                and check.written(f"family.{seconds}")):
            raise fail(f"family.{fraction}", f"and family.{seconds} both give {what} (as "
                                             f"fractions of T, and in s): give one of them")
    duration, floor = task.duration, MIN_BLEND_STEPS * check.dt
    changes: dict[str, Any] = {"blend_fraction": None, "blend_fractions": None}

    def too_coarse(key: str, limit: str, fewest: int) -> Exception:
        return fail("task.steps" if check.written("task.steps") else key,
                    f"{task.steps} steps of {check.dt:.6g} s: the shortest blend they resolve, "
                    f"{MIN_BLEND_STEPS} steps ({floor:.6g} s), is {limit}: raise task.steps to "
                    f"at least {fewest}")

    if family.blend_fraction is not None:
        if floor > duration / 2:
            raise too_coarse("family.blend_fraction", f"longer than T/2 = {duration / 2:.6g} s",
                             2 * MIN_BLEND_STEPS)
        changes["blend_duration"] = max(family.blend_fraction * duration, floor)
    if family.blend_fractions is not None:
        low, high = (fraction * duration for fraction in family.blend_fractions)
        if floor >= high:
            raise too_coarse("family.blend_fractions[1]", f"not shorter than "
                             f"family.blend_fractions[1] x T = {high:.6g} s",
                             math.floor(MIN_BLEND_STEPS * duration / high) + 1)
        changes["blend_bounds"] = (max(low, floor), high)
    return dataclasses.replace(family, **changes)


def check_via_points(check: FamilyCheck, bilinear: bool = False) -> Any:
    """Blend windows against T and the grid (a blend given as fractions of T first turned into
    s: :func:`resolve_blend_fractions`), segment weights, bilinear's single via point; returns
    the section (in s; bilinear's with its via_points set to 1)."""
    if check.search:
        check = dataclasses.replace(check, section=resolve_blend_fractions(check))
    family, task, fail = check.section, check.task, check.fail
    half = task.duration / 2
    shortest = MIN_BLEND_STEPS * check.dt

    def too_short(value: float) -> str:
        return (f"{value} s is under {MIN_BLEND_STEPS} time steps ({MIN_BLEND_STEPS} x "
                f"{task.duration} s / {task.steps} steps = {shortest:.6g} s): forward "
                f"differences under-report the work of blends only a few samples long; raise it "
                f"or make task.steps larger")

    bounds = family.blend_bounds
    if check.search and bounds is not None:
        if bounds[0] <= 0:
            raise fail("family.blend_bounds[0]", f"must be positive, got {bounds[0]}")
        if bounds[1] > half:
            raise fail("family.blend_bounds[1]", f"{bounds[1]} s is over T/2 = {half} s")
        if bounds[0] < shortest * (1 - 1e-9):
            raise fail("family.blend_bounds[0]", too_short(bounds[0]))
    elif check.search:
        if family.blend_duration > half:
            raise check.blame("family.blend_duration", "task.duration",
                              f"{family.blend_duration} s", f"T/2 = {half} s")
        if family.blend_duration < shortest * (1 - 1e-9):
            key = "family.blend_duration"
            if not check.written(key) and check.written("task.steps"):
                fewest = math.ceil(MIN_BLEND_STEPS * task.duration / family.blend_duration)
                raise fail("task.steps", f"{task.steps} steps of {check.dt:.6g} s leave "
                                         f"family.blend_duration (the default, "
                                         f"{family.blend_duration} s) under {MIN_BLEND_STEPS} "
                                         f"time steps: raise task.steps to at least {fewest}, "
                                         f"or give family.blend_duration")
            raise fail(key, too_short(family.blend_duration))
    weights = family.segment_weight_bounds
    if weights is not None and weights[0] <= 0:
        raise fail("family.segment_weight_bounds[0]", f"must be positive, got {weights[0]}")
    if bilinear:
        if check.written("family.via_points") and family.via_points != 1:
            raise fail("family.via_points", f"is {family.via_points}, but bilinear has exactly "
                                             "1 via point (K = 1): drop the key, or use "
                                             "family.name: multisegment")
        family = dataclasses.replace(family, via_points=1)
    if not check.search:
        return family
    if family.via_points == 0 and family.blend_bounds is None and weights is None:
        raise fail("family.via_points", "0 via points and a fixed blend leave no gene to "
                                        "search: give family.via_points or "
                                        "family.blend_bounds")
    if weights is not None and not math.isfinite((family.via_points + 1) * weights[1]):
        raise fail("family.segment_weight_bounds[1]", f"{weights[1]!r} x "
                                                       f"{family.via_points + 1} segments "
                                                       f"overflows double precision")
    check.reach("family.via_bounds", max(abs(a + g * (b - a)) for a, b in
                                         zip(task.start_deg, task.end_deg)
                                         for g in family.via_bounds))
    return family


def check_spline(check: FamilyCheck) -> Any:
    """The spline's phases against T and the grid, its swing and ramp shapes."""
    family, task, fail = check.section, check.task, check.fail
    if family.max_phase_fraction is not None and not family.max_phase_fraction < 0.5:
        raise fail("family.max_phase_fraction", f"must be below 1/2, got "
                                                f"{family.max_phase_fraction}")
    if family.via_points is not None and family.via_points < 2:
        raise fail("family.via_points", f"the spline path needs at least 2 via points, got "
                                        f"{family.via_points}")
    if not check.search:
        return family
    check.reach("family.swing", max(map(abs, task.start_deg + task.end_deg))
                + _or(family.swing, ViaSpline.swing) * check.largest_displacement())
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
    dt = check.dt
    if steps * dt >= fraction * task.duration:
        # the written key without which it would fit
        key = ("family.max_phase_fraction" if check.written("family.max_phase_fraction")
               and steps * dt < ViaSpline.max_phase_fraction * task.duration else
               "family.min_phase_steps" if check.written("family.min_phase_steps")
               else "task.steps")
        raise fail(key, f"the shortest ramp ({steps} steps of {dt:.6g} s = {steps * dt:.6g} "
                        f"s) is not shorter than the longest ({fraction!r} T = "
                        f"{fraction * task.duration:.6g} s)")
    return family


def budget_share(budget: int, joints: int) -> int:
    """A joint's share of a knot budget over all ``joints``: budget / joints, rounded up."""
    return -(-budget // joints)


def _budgeted_knots(budget: int, joints: int, least: int, fits: Callable[[int], bool]) -> int:
    """The knots a joint gets of a budget over all ``joints``: its :func:`budget_share`, at
    least ``least``, and the most that ``fits`` the grid between the two (fewer knots fit
    longer intervals; a bisection, so a huge budget costs a few tests, not a loop over it)."""
    wanted = max(least, budget_share(budget, joints))
    if wanted == least or fits(wanted):
        return wanted
    low, high = least, wanted         # fits(low) is the unbudgeted case's (checked below)
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (middle, high) if fits(middle) else (low, middle)
    return low


def check_dense(check: FamilyCheck) -> Any:
    """The dense family's swing and knot intervals against the grid."""
    family, task, fail = check.section, check.task, check.fail
    if not check.search:
        return family
    check.reach("family.accel_swing", _or(family.accel_swing, DenseSpline.accel_swing)
                * check.largest_displacement())
    density = _or(family.end_density, DenseSpline.end_density)
    if density < 1:
        raise fail("family.end_density", f"must be at least 1 (knots equally spaced), got "
                                          f"{density!r}")
    knots = _or(family.knots, DenseSpline.knots)
    steps = _or(family.min_phase_steps, DenseSpline.min_interval_steps)
    if too_many_pieces(family, task.steps):   # search.runs.sizing refuses it
        return family

    def shortest(k: int, r: float) -> float:
        return float(np.diff(dense_knot_times(task.duration, k, r)).min())

    need = steps * check.dt * (1 - 1e-9)
    if family.knot_budget is not None:
        knots = _budgeted_knots(family.knot_budget, len(task.start_deg), knots,
                                lambda k: not too_many_pieces(dataclasses.replace(
                                    family, knots=k), task.steps)
                                and shortest(k, density) >= need)
        family = dataclasses.replace(family, knots=knots)
    least = shortest(knots, density)
    if least < need:
        # the written key without which it would fit, else the first written one
        fits = {"family.end_density": shortest(knots, DenseSpline.end_density) >= need,
                "family.knots": shortest(DenseSpline.knots, density) >= need,
                "family.min_phase_steps":
                    least >= DenseSpline.min_interval_steps * check.dt * (1 - 1e-9)}
        written = [k for k in fits if check.written(k)] or ["task.steps"]
        key = next((k for k in written if fits.get(k)), written[0])
        raise fail(key, f"the shortest knot interval, {least:.3g} s, is under "
                        f"{steps} time steps of {check.dt:.6g} s, which the grid cannot "
                        f"sample: lower family.end_density or family.knots, or raise "
                        f"task.steps")
    return family
