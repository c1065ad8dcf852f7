"""The manipulation task: from one posture to another in a fixed time, at rest at both ends."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The shortest blend, in time steps, whose work forward differences resolve (and the shortest
#: piece of any family a grid is asked to resolve).
MIN_BLEND_STEPS = 10

#: The largest posture angle in degrees (about 280 turns): beyond it no joint of a
#: manipulator goes, and the angle's rounding (1e-13 rad there) nears the motion of a step.
MAX_POSTURE_DEG = 1e5


@dataclass(frozen=True)
class Task:
    """A point-to-point task on a uniform time grid.

    Attributes:
        start: initial joint angles in rad, shape (J,).
        end: final joint angles in rad, shape (J,).
        duration: manoeuvre time T_F in s.
        steps: number of time steps N; the grid is t_k = k T_F / N, k = 0..N (N + 1 samples).
    """

    start: tuple[float, ...]
    end: tuple[float, ...]
    duration: float
    steps: int

    def __post_init__(self) -> None:
        if len(self.start) != len(self.end):
            raise ValueError("start and end postures must have the same number of joints")
        if self.duration <= 0:
            raise ValueError("duration must be positive")
        if self.steps < 3:
            raise ValueError("steps must be at least 3")
        object.__setattr__(self, "start", tuple(float(x) for x in self.start))
        object.__setattr__(self, "end", tuple(float(x) for x in self.end))

    @classmethod
    def paper(cls, steps: int = 2000) -> "Task":
        """The paper's task: (-60, 100, -20) deg to (75, 60, 20) deg in 20 s."""
        return cls(start=tuple(np.radians([-60.0, 100.0, -20.0])),
                   end=tuple(np.radians([75.0, 60.0, 20.0])), duration=20.0, steps=steps)

    @property
    def n_joints(self) -> int:
        return len(self.start)

    @property
    def dt(self) -> float:
        """Time step in s."""
        return self.duration / self.steps

    @property
    def times(self) -> np.ndarray:
        """Sample times in s, shape (N + 1,)."""
        return np.linspace(0.0, self.duration, self.steps + 1)

    @property
    def displacement(self) -> np.ndarray:
        """End minus start posture in rad, shape (J,)."""
        return np.asarray(self.end) - np.asarray(self.start)

    def refined(self, factor: int) -> "Task":
        """The same task on a grid ``factor`` times finer."""
        return Task(self.start, self.end, self.duration, self.steps * factor)
