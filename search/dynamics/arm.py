"""A general planar serial arm: 1 to 6 revolute joints, any mass distribution, payload, gravity.

Conventions (the paper's, extended):

* The arm moves in the x-y plane; joint 1 is at the origin. Angles are relative joint angles:
  theta_1 is the angle of link 1 measured from +x (counter-clockwise positive), theta_i (i > 1)
  the angle of link i relative to link i - 1. The absolute angle of link i is
  phi_i = theta_1 + ... + theta_i.
* Link i is a rigid body of mass m_i (kg) with its centre of mass on the line from joint i to
  joint i + 1, at distance c_i (m) from joint i, and inertia I_i (kg m^2) about an axis through
  that centre, normal to the plane. Defaults: a homogeneous bar, c_i = l_i / 2,
  I_i = m_i l_i^2 / 12 (the paper's model).
* An optional payload at the tip (the far end of the last link): a point mass m_p (kg) with an
  inertia I_p (kg m^2) about the tip, rigidly attached to the last link.
* Gravity g (m/s^2) acts along -y: g = 0 is an arm in the horizontal plane (the paper's case),
  g = 9.81 an arm in a vertical plane with +y up.
* Optional limits: joint angles theta_i in [low_i, high_i] (rad), speeds |thetadot_i| <= v_max_i
  (rad/s) and |Gamma_i| <= tau_max_i (Nm).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

#: Largest number of links an :class:`Arm` may have.
MAX_JOINTS = 6


def _floats(name: str, values, n_joints: int) -> tuple[float, ...]:
    """``values`` as a tuple of J finite floats, or a ValueError that names the field."""
    try:
        result = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of {n_joints} numbers, "
                         f"got {values!r}") from None
    if len(result) != n_joints:
        raise ValueError(f"{name} has {len(result)} values for {n_joints} links")
    if not all(math.isfinite(v) for v in result):
        raise ValueError(f"{name} must be finite, got {result}")
    return result


def _positive_limits(name: str, values, n_joints: int, unit: str) -> tuple[float, ...] | None:
    """None, or ``values`` as J floats > 0 (inf allowed), or a ValueError naming the field."""
    if values is None:
        return None
    try:
        limits = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n_joints} numbers ({unit}), got {values!r}") from None
    if len(limits) != n_joints:
        raise ValueError(f"{name} has {len(limits)} values for {n_joints} links")
    if not all(v > 0 for v in limits):  # also refuses NaN
        raise ValueError(f"{name} must be > 0 ({unit}), got {limits}")
    return limits


@dataclass(frozen=True)
class Arm:
    """A planar serial arm of J = 1..6 revolute joints (see the module docstring).

    Attributes:
        lengths: link lengths l_i in m, J values, each > 0.
        masses: link masses m_i in kg, J values, each > 0.
        com_offsets: c_i in m, distance of link i's centre of mass from joint i along the link
            (negative: behind the joint, as with a counterweight); None means l_i / 2.
        inertias: I_i in kg m^2 about link i's centre of mass, each >= 0; None means the
            homogeneous bar's m_i l_i^2 / 12.
        payload_mass: m_p in kg at the tip, >= 0.
        payload_inertia: I_p in kg m^2 about the tip, >= 0.
        gravity: g in m/s^2 along -y, >= 0; 0 is the horizontal plane.
        joint_limits: None, or J pairs (low_i, high_i) in rad with low_i < high_i (+-inf allowed).
        torque_limits: None, or J values tau_max_i in Nm, each > 0 (inf allowed).
        name: a label for reports.
        velocity_limits: None, or J values v_max_i in rad/s on |thetadot_i|, each > 0 (inf
            allowed).

    After construction every field holds plain floats, defaults resolved: two arms with the same
    physics compare equal whether the defaults were given or spelled out.
    """

    lengths: tuple[float, ...]
    masses: tuple[float, ...]
    com_offsets: tuple[float, ...] | None = None
    inertias: tuple[float, ...] | None = None
    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    gravity: float = 0.0
    joint_limits: tuple[tuple[float, float], ...] | None = None
    torque_limits: tuple[float, ...] | None = None
    name: str = "arm"
    velocity_limits: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        try:
            n_joints = len(self.lengths)
        except TypeError:
            raise ValueError(f"lengths must be a sequence of numbers, "
                             f"got {self.lengths!r}") from None
        if not 1 <= n_joints <= MAX_JOINTS:
            raise ValueError(f"an arm has 1 to {MAX_JOINTS} links, got {n_joints} lengths")
        lengths = _floats("lengths", self.lengths, n_joints)
        masses = _floats("masses", self.masses, n_joints)
        if min(lengths) <= 0:
            raise ValueError(f"lengths must be positive (m), got {lengths}")
        if min(masses) <= 0:
            raise ValueError(f"masses must be positive (kg), got {masses}")
        if self.com_offsets is None:
            com_offsets = tuple(0.5 * length for length in lengths)
        else:
            com_offsets = _floats("com_offsets", self.com_offsets, n_joints)
        if self.inertias is None:
            inertias = tuple(m * length**2 / 12 for m, length in zip(masses, lengths))
        else:
            inertias = _floats("inertias", self.inertias, n_joints)
            if min(inertias) < 0:
                raise ValueError(f"inertias must be >= 0 (kg m^2), got {inertias}")
        scalars = {}
        for field in ("payload_mass", "payload_inertia", "gravity"):
            value = getattr(self, field)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{field} must be a number, got {value!r}") from None
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{field} must be finite and >= 0, got {value}")
            scalars[field] = value
        joint_limits = None
        if self.joint_limits is not None:
            try:
                joint_limits = tuple((float(low), float(high)) for low, high in self.joint_limits)
            except (TypeError, ValueError):
                raise ValueError(f"joint_limits must be {n_joints} pairs (low, high) in rad, "
                                 f"got {self.joint_limits!r}") from None
            if len(joint_limits) != n_joints:
                raise ValueError(f"joint_limits has {len(joint_limits)} pairs for "
                                 f"{n_joints} links")
            for i, (low, high) in enumerate(joint_limits):
                if not low < high:  # also refuses NaN
                    raise ValueError(f"joint_limits of joint {i + 1} must have low < high, "
                                     f"got ({low}, {high})")
        torque_limits = _positive_limits("torque_limits", self.torque_limits, n_joints, "Nm")
        velocity_limits = _positive_limits("velocity_limits", self.velocity_limits, n_joints,
                                           "rad/s")
        for field, value in (("lengths", lengths), ("masses", masses),
                             ("com_offsets", com_offsets), ("inertias", inertias),
                             ("joint_limits", joint_limits), ("torque_limits", torque_limits),
                             ("velocity_limits", velocity_limits),
                             *scalars.items()):
            object.__setattr__(self, field, value)
        object.__setattr__(self, "name", str(self.name))

    @property
    def n_joints(self) -> int:
        """Number of links and joints, J."""
        return len(self.lengths)

    @property
    def has_gravity(self) -> bool:
        """Whether gravity acts (g > 0): what code that serves planar and spatial arms asks."""
        return self.gravity != 0

    @property
    def gravity_magnitude(self) -> float:
        """|g| in m/s^2."""
        return self.gravity

    @classmethod
    def paper(cls) -> "Arm":
        """The arm of Dumitriu et al. (2018), section 3: horizontal plane, homogeneous bars."""
        return cls(masses=(0.1, 0.1, 0.05), lengths=(0.08, 0.07, 0.03), name="paper")

    @functools.cached_property
    def is_paper_model(self) -> bool:
        """True where the paper's closed form (:mod:`search.dynamics.inverse`, eq. 2-4) holds.

        That is: 3 links, homogeneous bars (c_i = l_i / 2 and I_i = m_i l_i^2 / 12, as computed
        by the defaults), no payload and no gravity. Limits do not matter. (Computed once per
        arm: the closed-form paths ask on every call.)
        """
        bars = Arm(lengths=self.lengths, masses=self.masses)
        return (self.n_joints == 3 and self.com_offsets == bars.com_offsets
                and self.inertias == bars.inertias and self.payload_mass == 0
                and self.payload_inertia == 0 and self.gravity == 0)

    def link_parameters(self) -> np.ndarray:
        """The per-link parameters as one float64 array, shape (4, J).

        Rows: lengths (m), masses (kg), centre-of-mass offsets (m), inertias about the centre
        of mass (kg m^2).
        """
        return np.array([self.lengths, self.masses, self.com_offsets, self.inertias],
                        dtype=np.float64)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Cartesian positions of the base, every joint and the tip.

        Args:
            q: joint angles in rad, shape (..., J).

        Returns:
            Points in m, shape (..., J + 1, 2): the base (the origin), joints 2..J, the tip.
        """
        q = self._per_joint(q)
        absolute = np.cumsum(q, axis=-1)
        lengths = np.asarray(self.lengths)
        steps = np.stack([lengths * np.cos(absolute), lengths * np.sin(absolute)], axis=-1)
        origin = np.zeros(q.shape[:-1] + (1, 2))
        return np.concatenate([origin, np.cumsum(steps, axis=-2)], axis=-2)

    def _per_joint(self, values: np.ndarray) -> np.ndarray:
        """``values`` as floats whose last axis has J entries, or a ValueError."""
        values = np.asarray(values, dtype=float)
        if values.ndim < 1 or values.shape[-1] != self.n_joints:
            raise ValueError(f"expected a last axis of {self.n_joints} joints, got shape "
                             f"{values.shape}")
        return values
