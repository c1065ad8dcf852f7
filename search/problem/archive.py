"""What a run has found so far: the front of every feasible genome, the best one, the log row.

The runner owns one :class:`Archive` per run and adds every evaluated generation to it; the
algorithms never see it. Its state is plain data (arrays and floats) for checkpoints.
"""
from __future__ import annotations

import numpy as np

from search.problem.pareto import front_hypervolume_2d, merge_front_2d, non_dominated_2d
from search.problem.problem import Objectives

#: Columns of convergence.csv, in order. ``best_work`` is the lowest total work so far and
#: ``lowest_peak_torque`` the lowest peak torque so far (of another genome, as a rule); ``median_work`` and ``infeasible`` describe the genomes evaluated in that generation;
#: ``front_size`` and ``hypervolume`` the non-dominated set of every feasible genome so far;
#: ``wall_time`` (s since the run began) is the only one that differs between two runs of the
#: same config and seed.
LOG_COLUMNS = ("generation", "evaluations", "best_work", "median_work", "lowest_peak_torque",
               "front_size", "hypervolume", "infeasible", "wall_time")


def reference_note(front: np.ndarray, reference: tuple[float, float],
                   units: tuple[str, str] = ("J", "Nm"), given: bool = True) -> str | None:
    """Why every hypervolume of a run is 0, or None: the front (F, 2) reaches the reference
    point when one of its points is below it in both objectives (strictly).

    ``given``: the reference came from the config (else it is the default); ``units`` of the
    two objectives, for the message. An empty front (no feasible genome) gives None: the run
    says that itself.
    """
    front = np.asarray(front, dtype=float).reshape(-1, 2)
    if not front.size or bool(((front[:, 0] < reference[0]) & (front[:, 1] < reference[1])).any()):
        return None
    low, high = front.min(axis=0), front.max(axis=0)
    which = "algorithm.hypervolume_reference" if given else \
        "the default algorithm.hypervolume_reference"
    return (f"the front does not reach {which} ({reference[0]:.4g} {units[0]}, {reference[1]:.4g} "
            f"{units[1]}): it spans {low[0]:.4g} to {high[0]:.4g} {units[0]} and {low[1]:.4g} to "
            f"{high[1]:.4g} {units[1]}, so every hypervolume of the run is 0; give "
            f"algorithm.hypervolume_reference beyond the front to measure it")


class Archive:
    """The non-dominated (work, peak torque) set of every feasible genome evaluated, and the best.

    ``genomes`` (F, D) and ``objectives`` (F, 2) hold the front in the order its points came in
    (a checkpoint's order), in arrays with room to grow that change in place; an index by
    increasing work beside them lets each generation be merged in
    (:func:`search.problem.pareto.merge_front_2d`) instead of filtering the whole front again,
    and the hypervolume is computed again only when the front changed.

    Args:
        n_genes: genome length D.
        reference: hypervolume reference point (W in J, peak torque in Nm).
    """

    def __init__(self, n_genes: int, reference: tuple[float, float]):
        self.reference = tuple(reference)
        self.best_genome: np.ndarray | None = None
        self.best_work = np.inf
        self.evaluations = 0
        self.last_median_work = float("nan")   # of the latest generation's feasible genomes
        self.last_infeasible = 0
        self._set_front(np.empty((0, n_genes)), np.empty((0, 2)), set())

    @property
    def genomes(self) -> np.ndarray:
        """The front's genomes (F, D), in the order they came in: a read-only view, valid until
        the next :meth:`add`."""
        return self._read_only(self._genome_store[:self._size])

    @property
    def objectives(self) -> np.ndarray:
        """The front's (work, peak torque) (F, 2), in the order they came in: a read-only
        view, valid until the next :meth:`add`."""
        return self._read_only(self._objective_store[:self._size])

    @staticmethod
    def _read_only(view: np.ndarray) -> np.ndarray:
        view.flags.writeable = False
        return view

    def _set_front(self, genomes: np.ndarray, objectives: np.ndarray,
                   genome_keys: set[bytes]) -> None:
        """Hold a copy of the front ``genomes`` (F, D) and ``objectives`` (F, 2) and
        ``genome_keys``, the bytes of its genomes."""
        self._size = genomes.shape[0]
        room = max(2 * self._size, 64)
        self._genome_store = np.empty((room, genomes.shape[1]))
        self._objective_store = np.empty((room, 2))
        self._genome_store[:self._size] = genomes
        self._objective_store[:self._size] = objectives
        self._genome_keys = genome_keys
        self._front_changed()

    def _front_changed(self) -> None:
        """Index the front by work again (a stable sort: equal works in the order they came
        in, as front() gives them) and forget its hypervolume."""
        self._by_work = np.argsort(self._objective_store[:self._size, 0], kind="stable")
        self._objectives_by_work = self._objective_store[self._by_work]
        self._summary: tuple[float, float] | None = None   # (hypervolume, lowest peak torque)

    def add(self, genomes: np.ndarray, objectives: Objectives) -> None:
        """Take in one evaluated generation: genomes (P, D) and their objectives."""
        self.evaluations += genomes.shape[0]
        feasible = objectives.feasible
        works = objectives.total(objectives.names[0])[feasible]   # the first objective
        self.last_median_work = float(np.median(works)) if works.size else float("nan")
        self.last_infeasible = int((~feasible).sum())
        if not feasible.any():
            return
        work = objectives.first
        index = int(np.argmin(np.where(feasible, work, np.inf)))
        if work[index] < self.best_work:
            self.best_work = float(work[index])
            self.best_genome = np.array(genomes[index], dtype=float)
        points = objectives.matrix()[feasible]
        dominated, enters = merge_front_2d(self._objectives_by_work, points)
        if not enters.any():
            return                                   # nothing enters, so nothing leaves
        candidates = np.asarray(genomes[feasible], dtype=float)
        removed = np.sort(self._by_work[dominated])
        for genome in self._genome_store[removed]:
            self._genome_keys.remove(genome.tobytes())
        # A genome evaluated again (an elite, an unchanged child) is one point, not two: the
        # one already on the front, else the generation's first.
        new = []
        for index in np.flatnonzero(enters):
            key = candidates[index].tobytes()
            if key not in self._genome_keys:
                self._genome_keys.add(key)
                new.append(index)
        if not removed.size and not new:
            return
        self._remove(removed)
        self._append(candidates[new], points[new])
        self._front_changed()

    def _remove(self, removed: np.ndarray) -> None:
        """Drop the front points at storage indices ``removed`` (increasing), in place: the
        points after each move up. (A new array at every change had a long run page-fault
        through megabytes of genomes a generation.)"""
        ends = np.append(removed[1:], self._size).tolist()
        for store in (self._genome_store, self._objective_store):
            width = store.shape[1]
            flat = store.reshape(-1)    # 1-D: numpy moves overlapping ranges with no copy
            for gone, (start, end) in enumerate(zip((removed + 1).tolist(), ends), start=1):
                flat[(start - gone) * width:(end - gone) * width] = \
                    flat[start * width:end * width]
        self._size -= removed.size

    def _append(self, genomes: np.ndarray, objectives: np.ndarray) -> None:
        """Add points after the last, in more room when they need it (twice as much)."""
        size, count = self._size, genomes.shape[0]
        if size + count > self._genome_store.shape[0]:
            room = max(2 * self._genome_store.shape[0], size + count)
            for name in ("_genome_store", "_objective_store"):
                old = getattr(self, name)
                grown = np.empty((room, old.shape[1]))
                grown[:size] = old[:size]
                setattr(self, name, grown)
        self._genome_store[size:size + count] = genomes
        self._objective_store[size:size + count] = objectives
        self._size = size + count

    def log_row(self, generation: int, wall_time: float) -> dict:
        """The convergence.csv row after the latest generation."""
        if self._summary is None:
            self._summary = (front_hypervolume_2d(self._objectives_by_work, self.reference),
                             float(self.objectives[:, 1].min()) if self._size
                             else float("nan"))
        hypervolume, lowest_peak_torque = self._summary
        return {
            "generation": generation,
            "evaluations": self.evaluations,
            "best_work": self.best_work,
            "median_work": self.last_median_work,
            "lowest_peak_torque": lowest_peak_torque,
            "front_size": self._size,
            "hypervolume": hypervolume,
            "infeasible": self.last_infeasible,
            "wall_time": wall_time,
        }

    def front(self) -> tuple[np.ndarray, np.ndarray]:
        """Non-dominated (work, peak torque) of every feasible genome evaluated so far.

        Returns:
            (genomes (F, D), objectives (F, 2)), sorted by increasing work (equal works in
            the order they came in).
        """
        return self._genome_store[self._by_work], self._objectives_by_work.copy()

    def state(self) -> dict:
        """Plain data: arrays (copies) and numbers."""
        return {"genomes": self.genomes.copy(), "objectives": self.objectives.copy(),
                "best_genome": self.best_genome, "best_work": self.best_work,
                "evaluations": self.evaluations, "last_median_work": self.last_median_work,
                "last_infeasible": self.last_infeasible}

    def restore(self, state: dict) -> None:
        """Continue from :meth:`state`; raises ValueError when it does not fit this archive."""
        genomes = np.asarray(state["genomes"], dtype=float)
        objectives = np.asarray(state["objectives"], dtype=float)
        n_genes = self._genome_store.shape[1]
        if genomes.ndim != 2 or genomes.shape[1] != n_genes \
                or objectives.shape != (genomes.shape[0], 2):
            raise ValueError("archive arrays of the wrong shape")
        if not non_dominated_2d(objectives).all():   # what add() keeps, NaN excluded
            raise ValueError("archive front with dominated points")
        genome_keys = {genome.tobytes() for genome in genomes}
        if len(genome_keys) != genomes.shape[0]:
            raise ValueError("archive front with a genome twice")
        best = state["best_genome"]
        if best is not None:
            best = np.asarray(best, dtype=float)
            if best.shape != (n_genes,):
                raise ValueError("best genome of the wrong length")
        self._set_front(genomes, objectives, genome_keys)
        self.best_genome = best
        self.best_work = float(state["best_work"])
        self.evaluations = int(state["evaluations"])
        self.last_median_work = float(state["last_median_work"])
        self.last_infeasible = int(state["last_infeasible"])
