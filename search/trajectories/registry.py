"""Trajectory families: the paper's four fixed techniques and the genome-driven families.

Every generator is batch first: it returns joint angles of shape (P, N + 1, J) in rad on the
task's time grid, with no Python loop over trajectories or samples.

Blended via-point paths
-----------------------
The linear, bilinear and multi-segment trajectories share one construction. Take the piecewise
linear path through knots (tau_0, theta_0), ..., (tau_M, theta_M), held constant before tau_0 and
after tau_M, with tau_0 = b/2 and tau_M = T - b/2, and average it over a sliding window of width b
(the blend duration). Each corner becomes a parabolic blend of duration b centred on its knot, so:

* the motion starts at rest at t = 0 and arrives at rest at t = T, at the exact end postures;
* the accelerations are bounded (piecewise constant), the velocities continuous;
* with no interior knot it is the classic linear segment with parabolic blends, and with
  b = T/2 it is exactly the paper's a+a- technique (eq. 7 with p = 1/2);
* an interior corner is cut (the path passes near, not through, an interior knot), as in
  Craig's via-point scheme.

The window average of the path is computed in closed form from its antiderivative.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


from search.trajectories.dense import DenseSpline
from search.trajectories.spline import ViaSpline
from search.trajectories.via_points import MultiSegment


@dataclass(frozen=True)
class FamilyEntry:
    """A trajectory family as the config names it.

    Attributes:
        keys: the ``family`` keys of a config it reads (besides ``name``); the loader refuses
            any other one given a value of its own.
        build: the family from the config's ``family`` section (a ``FamilyConfig``).
        via_points: its number of via points when the config leaves ``via_points`` null.
    """

    name: str
    keys: frozenset[str]
    build: Callable[[Any], Any]
    via_points: int | None = None
    Parameters: type | None = None
    description: str = ""


def _given(**values: Any) -> dict[str, Any]:
    """The keyword arguments the config sets (null keeps the family's own default)."""
    return {k: v for k, v in values.items() if v is not None}


def _via_point_family(config: Any) -> MultiSegment:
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
                                min_interval_steps=config.min_phase_steps))


#: The families a config may name (``family.name``): exactly these.
FAMILIES: dict[str, FamilyEntry] = {
    "bilinear": FamilyEntry("bilinear", frozenset({"via_points", "via_bounds", "blend_duration",
                                       "blend_bounds", "segment_weight_bounds"}),
                            _via_point_family, via_points=1,
                            description="straight lines through 1 via point at T/2, blended"),
    "multisegment": FamilyEntry("multisegment", frozenset({"via_points", "via_bounds", "blend_duration",
                                           "blend_bounds", "segment_weight_bounds"}),
                                _via_point_family, via_points=3,
                                description="straight lines through K via points, blended"),
    "spline": FamilyEntry("spline", frozenset({"via_points", "swing", "min_phase_steps",
                                     "max_phase_fraction", "shape_bounds"}),
                          _spline_family, via_points=ViaSpline.via_points,
                          description="a cubic-spline path through K via points, each joint on "
                                      "its own ramp-cruise-ramp time law"),
    "dense": FamilyEntry("dense", frozenset({"knots", "end_density", "accel_swing", "min_phase_steps"}),
                         _dense_family,
                         description="cubic splines of the joint accelerations at knots, "
                                     "denser at the ends"),
}

