"""The robot model of a run: a planar serial arm of 1 to 6 links (see :mod:`search.arm`).

A :class:`Robot` is an :class:`search.arm.Arm`: per link its length and mass, optionally its
centre-of-mass offset and inertia (by default a homogeneous bar: centre at mid-length, inertia
``m l^2 / 12`` about it), a payload at the tip, gravity (0: the horizontal plane, the paper's
case) and joint and torque limits. Joint angles follow the paper: theta1 is measured from the x
axis, theta_i (i > 1) relative to the previous link.

Where the arm is the paper's model (3 homogeneous bars, no payload, no gravity:
``robot.is_paper_model``), the evaluators use the paper's closed form (:mod:`search.dynamics`,
:mod:`search.fused`); every other arm goes through recursive Newton-Euler (:mod:`search.rne`,
:mod:`search.rne_fused`).
"""
from __future__ import annotations

from dataclasses import dataclass

from .arm import Arm


@dataclass(frozen=True)
class Robot(Arm):
    """A planar serial arm of J = 1..6 links (the fields of :class:`search.arm.Arm`).

    Construct it with keywords: ``Robot(masses=(...), lengths=(...), name="...")`` and any of
    ``com_offsets``, ``inertias``, ``payload_mass``, ``payload_inertia``, ``gravity``,
    ``joint_limits`` (rad) and ``torque_limits`` (Nm).
    """

    name: str = "robot"

    @classmethod
    def paper(cls) -> "Robot":
        """The arm of Dumitriu et al. (2018), section 3: horizontal plane, homogeneous bars."""
        return cls(masses=(0.1, 0.1, 0.05), lengths=(0.08, 0.07, 0.03), name="paper")
