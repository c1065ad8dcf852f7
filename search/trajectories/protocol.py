"""The family protocol: what a trajectory family (what a ``FamilyEntry.build`` returns) gives.

Every family maps genomes, arrays (P, D) of P genomes of D genes in the order of
``gene_names``, to joint angles (P, N + 1, J) in rad on a task's grid t_k = k dt, k = 0..N.
There are two kinds, told apart by :func:`is_analytic`:

* :class:`GridFamily` (the via-point families, ``bilinear`` and ``multisegment``): angles on the
  task's grid only, evaluated there by the paper's forward differences; its bounds and its
  straight-line genome depend on the number of joints J alone.
* :class:`AnalyticFamily` (``spline``, ``dense``): exact angles, velocities and accelerations at
  any time and a quadrature of its own on which its work is integrated; its bounds and its
  initial genome scale with the task.

The protocols are ``runtime_checkable``: ``isinstance(family, AnalyticFamily)`` checks that the
methods are there (not their signatures).
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from search.dynamics.arm import Arm
from search.dynamics.evaluation import Evaluation
from search.dynamics.task import Task


@runtime_checkable
class Family(Protocol):
    """What every family gives."""

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""

    def gene_names(self, n_joints: int) -> list[str]:
        """The D genes' names, in genome order."""

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """Named parameters of genomes (P, D) in SI units (rad, s): each value has P along its
        first axis, or is shared by all genomes (``knot_times`` of the dense family, (M,))."""

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles of genomes (P, D) on ``task``'s grid, (P, N + 1, J) in rad, from the
        task's start posture at t = 0 to its end posture at t = T. Never writes ``genomes``."""


@runtime_checkable
class GridFamily(Family, Protocol):
    """A family evaluated on the task's grid: its genes' bounds do not depend on the task."""

    def bounds(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) gene bounds, (D,) each."""

    def straight_line_genome(self, n_joints: int) -> np.ndarray:
        """The genome (D,) of the straight line from start to end posture."""


@runtime_checkable
class KnotFamily(GridFamily, Protocol):
    """A grid family made of blended lines through knots, which the compiled kernel
    (``search.dynamics.closed_form_kernels.evaluate_knots``) generates and evaluates in one pass."""

    def knots(self, genomes: np.ndarray, task: Task
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knot times (P, K + 2) in s, knot angles (P, K + 2, J) in rad and blend durations
        (P,) in s of genomes (P, D)."""


@runtime_checkable
class AnalyticFamily(Family, Protocol):
    """A family with exact states and a quadrature of its own; bounds scale with the task."""

    def bounds(self, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) gene bounds, (D,) each, from the task's postures and duration."""

    def initial_genome(self, task: Task, path: np.ndarray | None = None) -> np.ndarray:
        """A genome (D,) of a smooth motion along the straight line, or along ``path``
        (postures (M, J) in rad at equal steps of its parameter)."""

    def states(self, genomes: np.ndarray, times: np.ndarray, task: Task
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact (q, qd, qdd) of genomes (P, D) at ``times`` in s, (S,) shared or (P, S): each
        (P, S, J), in rad, rad/s, rad/s^2."""

    def quadrature(self, genomes: np.ndarray, task: Task) -> tuple[np.ndarray, np.ndarray]:
        """Nodes in s and weights in s of each genome's work integral: (P, S) each, or (S,)
        shared by all genomes."""

    def evaluate(self, genomes: np.ndarray, task: Task, robot: Arm) -> Evaluation:
        """Work (P, J) in J and peak torques (P, J) in Nm on the family's own quadrature."""


@runtime_checkable
class LocallyDirected(Protocol):
    """What a family may give besides (the dense one does): gene directions that each change
    the motion over a short stretch of time only, for searches that linearise (``slp``)."""

    def local_directions(self, task: Task) -> np.ndarray | None:
        """Gene changes (D, K), one column a direction (each changing the motion over a short
        stretch of time only), or None where the family has none in its current settings."""


def local_directions(family: Family, task: Task) -> np.ndarray | None:
    """A family's :meth:`LocallyDirected.local_directions` on a task, None without them."""
    return family.local_directions(task) if isinstance(family, LocallyDirected) else None


def is_analytic(family: Any) -> bool:
    """Whether ``family`` is an :class:`AnalyticFamily` (exact states, its own quadrature)."""
    return isinstance(family, AnalyticFamily)


def family_bounds(family: Family, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) gene bounds of a family on a task, shape (D,) each."""
    return family.bounds(task) if is_analytic(family) else family.bounds(task.n_joints)


def initial_genome(family: Family, task: Task) -> np.ndarray:
    """A genome (D,) to start a local search from: the straight line."""
    if is_analytic(family):
        return family.initial_genome(task)
    return family.straight_line_genome(task.n_joints)
