"""The via-point families (:class:`MultiSegment`: ``multisegment``, and ``bilinear``, one via
point): straight lines through K via points, blended, on the task's grid.

A genome (P, D) gives joint angles (P, N + 1, J) in rad on the task's time grid, with no Python
loop over trajectories or samples: the blended path of
:func:`search.trajectories.techniques.blended_path` (that module says how the blends are made)
through the knots the genes place.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from search.dynamics.task import Task
from search.trajectories.techniques import blended_path, via_point_knots


@dataclass(frozen=True)
class MultiSegment:
    """K via points at equally spaced (or, optionally, searched) times, joined by blended lines.

    Gene layout of a genome (length ``n_genes``):

    * ``K * J`` via genes, via-major (via 1: joints 1..J, via 2: ...). Gene g of joint i places
      the via point at theta_i(0) + g (theta_i(T) - theta_i(0)), as in the paper's eq. 9, so
      g = 0 is the start angle, g = 1 the end angle, and values outside [0, 1] swing past them;
    * then, if ``blend_bounds`` is set, one gene: the blend duration in s;
    * then, if ``segment_weight_bounds`` is set, K + 1 genes: the relative durations of the
      segments (normalised to fill the time between the blends).

    K = 0 is the paper's linear technique, K = 1 its bilinear one.

    Attributes:
        via_points: K, the number of interior via points.
        via_bounds: (low, high) of every via gene, dimensionless fractions of the displacement.
        blend_duration: the blend duration in s when it is not a gene (the straight-line
            genome's blend when it is).
        blend_bounds: (low, high) of the blend gene in s, or None to keep ``blend_duration``.

    A config may give the two as fractions of T (``family.blend_fraction``,
    ``family.blend_fractions``); the loader turns them into these seconds on its task
    (:func:`search.trajectories.checks.resolve_blend_fractions`).
        segment_weight_bounds: (low, high) of the segment-duration genes, or None for equal
            spacing.
    """

    via_points: int
    via_bounds: tuple[float, float] = (-1.0, 2.0)
    blend_duration: float = 0.64
    blend_bounds: tuple[float, float] | None = None
    segment_weight_bounds: tuple[float, float] | None = None
    name: str = field(default="multisegment", compare=False)

    def n_via_genes(self, n_joints: int) -> int:
        return self.via_points * n_joints

    def n_genes(self, n_joints: int) -> int:
        """Genome length D for an arm of ``n_joints`` joints."""
        return (self.n_via_genes(n_joints) + (self.blend_bounds is not None)
                + (self.via_points + 1) * (self.segment_weight_bounds is not None))

    def gene_names(self, n_joints: int) -> list[str]:
        names = [f"via{k + 1}_theta{i + 1}" for k in range(self.via_points)
                 for i in range(n_joints)]
        if self.blend_bounds is not None:
            names.append("blend_duration")
        if self.segment_weight_bounds is not None:
            names += [f"segment{k + 1}_weight" for k in range(self.via_points + 1)]
        return names

    def bounds(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper gene bounds, each of shape (D,)."""
        pairs = [self.via_bounds] * self.n_via_genes(n_joints)
        if self.blend_bounds is not None:
            pairs.append(self.blend_bounds)
        if self.segment_weight_bounds is not None:
            pairs += [self.segment_weight_bounds] * (self.via_points + 1)
        low, high = np.array(pairs, dtype=float).reshape(-1, 2).T
        return low, high

    def straight_line_genome(self, n_joints: int) -> np.ndarray:
        """The genome whose via points lie on the straight line: the linear technique, with
        blends of ``blend_duration`` (within ``blend_bounds`` when the blend is a gene)."""
        fractions = np.repeat(np.arange(1, self.via_points + 1) / (self.via_points + 1), n_joints)
        extra = []
        if self.blend_bounds is not None:
            extra.append(min(max(self.blend_duration, self.blend_bounds[0]), self.blend_bounds[1]))
        if self.segment_weight_bounds is not None:
            extra += [1.0] * (self.via_points + 1)
        return np.concatenate([fractions, extra])

    def knots(self, genomes: np.ndarray, task: Task
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knot times (P, K + 2), knot angles (P, K + 2, J) and blends (P,) of a batch of genomes.

        Args:
            genomes: shape (P, D), see the class docstring for the layout. Never written to.
            task: the task.
        """
        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        n_joints = task.n_joints
        n_via = self.n_via_genes(n_joints)
        fractions = genomes[:, :n_via].reshape(genomes.shape[0], self.via_points, n_joints)
        via = np.asarray(task.start) + fractions * task.displacement
        column = n_via
        if self.blend_bounds is not None:
            blend = genomes[:, column]
            column += 1
        else:
            blend = np.full(genomes.shape[0], self.blend_duration)
        weights = None
        if self.segment_weight_bounds is not None:
            weights = genomes[:, column:column + self.via_points + 1]
        return via_point_knots(task, via, blend, weights)

    def decode(self, genomes: np.ndarray, task: Task) -> dict[str, np.ndarray]:
        """The named parameters of a batch of genomes (P, D), in SI units.

        Returns:
            ``via_angles`` (P, K, J) rad, ``blend_duration`` (P,) s, ``knot_times`` (P, K + 2)
            s (start and end knots included), ``knot_angles`` (P, K + 2, J) rad, and
            ``blend_windows`` (P, K + 2, 2) s: the interval of each parabolic blend.
        """
        times, values, blend = self.knots(genomes, task)
        half = 0.5 * blend[:, None]
        return {"via_angles": values[:, 1:-1], "blend_duration": blend, "knot_times": times,
                "knot_angles": values,
                "blend_windows": np.stack([times - half, times + half], axis=-1)}

    def trajectories(self, genomes: np.ndarray, task: Task) -> np.ndarray:
        """Joint angles for a batch of genomes.

        Args:
            genomes: shape (P, D), see the class docstring for the layout. Never written to.
            task: the task.

        Returns:
            Joint angles in rad, shape (P, N + 1, J).
        """
        return blended_path(task.times, *self.knots(genomes, task))

