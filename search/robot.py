"""The robot model: a planar serial arm of homogeneous bars.

Each link i is a uniform bar of mass ``masses[i]`` (kg) and length ``lengths[i]`` (m), with its
centre of mass at mid-length and its inertia about that centre ``m l^2 / 12``. Joint angles follow
the paper: theta1 is measured from the x axis, theta_i (i > 1) relative to the previous link.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Robot:
    """A planar serial arm of ``n_joints`` homogeneous bars.

    Attributes:
        masses: link masses in kg, shape (J,).
        lengths: link lengths in m, shape (J,).
        name: a label for reports.
    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    name: str = "robot"

    def __post_init__(self) -> None:
        if len(self.masses) != len(self.lengths):
            raise ValueError("masses and lengths must have the same number of links")
        if len(self.masses) < 1:
            raise ValueError("a robot needs at least one link")
        if min(self.masses) <= 0 or min(self.lengths) <= 0:
            raise ValueError("masses and lengths must be positive")
        object.__setattr__(self, "masses", tuple(float(m) for m in self.masses))
        object.__setattr__(self, "lengths", tuple(float(x) for x in self.lengths))

    @property
    def n_joints(self) -> int:
        """Number of links and joints, J."""
        return len(self.masses)

    @classmethod
    def paper(cls) -> "Robot":
        """The arm of Dumitriu et al. (2018), section 3."""
        return cls(masses=(0.1, 0.1, 0.05), lengths=(0.08, 0.07, 0.03), name="paper")

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Cartesian positions of the base, every joint and the tip.

        Args:
            q: joint angles in rad, shape (..., J).

        Returns:
            Points in m, shape (..., J + 1, 2): the base O, then A, B, ..., the tip.
        """
        q = np.asarray(q, dtype=float)
        absolute = np.cumsum(q, axis=-1)
        lengths = np.asarray(self.lengths)
        steps = np.stack([lengths * np.cos(absolute), lengths * np.sin(absolute)], axis=-1)
        origin = np.zeros(q.shape[:-1] + (1, 2))
        return np.concatenate([origin, np.cumsum(steps, axis=-2)], axis=-2)
