"""The archive merges each generation into its front (issue 20): the same front, in the same
order, the same genomes and the same log rows, bit for bit, as filtering the whole pool again
did; and the merge equals the non-dominated filter of the union."""
import numpy as np
import pytest

from search.dynamics.evaluation import Evaluation
from search.problem.archive import Archive
from search.problem.pareto import (front_hypervolume_2d, hypervolume_2d, merge_front_2d,
                                   non_dominated_2d)
from search.problem.problem import Objectives


def pool_hypervolume_2d(objectives, reference):
    """The oracle's hypervolume: search.problem.pareto.hypervolume_2d as it was."""
    f = np.asarray(objectives, dtype=float).reshape(-1, 2)
    r0, r1 = reference
    f = f[(f[:, 0] < r0) & (f[:, 1] < r1) & np.isfinite(f).all(axis=1)]
    if f.shape[0] == 0:
        return 0.0
    f = f[non_dominated_2d(f)]
    f = f[np.argsort(f[:, 0])]
    widths = np.diff(np.append(f[:, 0], r0))
    return float(np.sum(widths * (r1 - f[:, 1])))


class PoolArchive:
    """The oracle: the archive as it was before issue 20, filtering the whole front and the new
    generation again at every add and computing the hypervolume of every log row."""

    def __init__(self, n_genes, reference):
        self.reference = tuple(reference)
        self.genomes = np.empty((0, n_genes))
        self.objectives = np.empty((0, 2))
        self.best_genome = None
        self.best_work = np.inf
        self.evaluations = 0
        self.last_median_work = float("nan")
        self.last_infeasible = 0

    def add(self, genomes, objectives):
        self.evaluations += genomes.shape[0]
        feasible = objectives.feasible
        works = objectives.total(objectives.names[0])[feasible]
        self.last_median_work = float(np.median(works)) if works.size else float("nan")
        self.last_infeasible = int((~feasible).sum())
        if not feasible.any():
            return
        work = objectives.first
        index = int(np.argmin(np.where(feasible, work, np.inf)))
        if work[index] < self.best_work:
            self.best_work = float(work[index])
            self.best_genome = np.array(genomes[index], dtype=float)
        pool_genomes = np.concatenate([self.genomes, genomes[feasible]])
        pool = np.concatenate([self.objectives, objectives.matrix()[feasible]])
        front = np.flatnonzero(non_dominated_2d(pool))
        first = {}
        for index in front:
            first.setdefault(pool_genomes[index].tobytes(), index)
        keep = np.fromiter(first.values(), dtype=np.intp, count=len(first))
        self.genomes, self.objectives = pool_genomes[keep], pool[keep]

    def log_row(self, generation, wall_time):
        return {
            "generation": generation, "evaluations": self.evaluations,
            "best_work": self.best_work, "median_work": self.last_median_work,
            "lowest_peak_torque": float(self.objectives[:, 1].min())
            if self.objectives.size else float("nan"),
            "front_size": int(self.objectives.shape[0]),
            "hypervolume": pool_hypervolume_2d(self.objectives, self.reference),
            "infeasible": self.last_infeasible, "wall_time": wall_time}

    def front(self):
        order = np.argsort(self.objectives[:, 0], kind="stable")
        return self.genomes[order], self.objectives[order]

    def state(self):
        return {"genomes": self.genomes, "objectives": self.objectives,
                "best_genome": self.best_genome, "best_work": self.best_work,
                "evaluations": self.evaluations, "last_median_work": self.last_median_work,
                "last_infeasible": self.last_infeasible}


def objectives_of(work, peak, violation):
    """Objectives of a generation of one-joint evaluations."""
    return Objectives(Evaluation(np.asarray(work, float)[:, None],
                                 np.asarray(peak, float)[:, None]), np.asarray(violation, float))


def bits(value):
    """A value's exact content: arrays and floats by their bytes (NaN, -0.0 included)."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, float):
        return np.float64(value).tobytes()
    if isinstance(value, dict):
        return {key: bits(v) for key, v in value.items()}
    if isinstance(value, tuple):
        return tuple(bits(v) for v in value)
    return value


def random_generation(rng, genes, known, long_front):
    """A generation with many ties and repeats: genomes drawn again from ``known`` (one in
    three evaluated again to other objectives), on a coarse lattice with 0.0 and -0.0, some
    infeasible, some infinite; new genomes join ``known`` (a dict genome bytes -> objectives).
    ``long_front``: the points lie near a trade-off curve (on a finer lattice), so the front
    grows to hundreds of points, and now and then one point cuts a swathe out of it."""
    size = int(rng.integers(1, 24))
    genomes = rng.integers(-2, 3, size=(size, genes)) * 0.5
    genomes[rng.random(genomes.shape) < 0.1] = -0.0          # another genome than 0.0
    if long_front:
        work = rng.integers(0, 4096, size) / 4096          # on the line work + peak = 1,
        peak = 1 - work + rng.integers(0, 4, size) * (rng.random(size) < 0.3) / 4096  # or above
        if rng.random() < 0.03:                             # dominates a twentieth
            work[0] = rng.random() * 0.9
            peak[0] = 1 - work[0] - 0.05
    else:
        lattice = int(rng.integers(3, 12))
        work = rng.integers(0, lattice, size) * 0.25
        peak = rng.integers(0, lattice, size) * 0.125
    for i in range(size):
        if known and rng.random() < 0.4:
            genomes[i] = np.frombuffer(list(known)[int(rng.integers(len(known)))])
        key = genomes[i].tobytes()
        if key in known and rng.random() < 0.67:
            work[i], peak[i] = known[key]                   # the same genome, the same values
        known.setdefault(key, (work[i], peak[i]))
    rare = 0.0 if long_front else 0.1      # a zero would cut the long front to a point or two
    work[rng.random(size) < rare] = -0.0
    peak[rng.random(size) < rare] = -0.0
    work[rng.random(size) < 0.03] = np.inf
    peak[rng.random(size) < 0.03] = np.inf
    violation = np.where(rng.random(size) < 0.15, rng.random(size) + 0.1, 0.0)
    return genomes, objectives_of(work, peak, violation)


@pytest.mark.parametrize("seed", range(8))
def test_merged_archive_equals_filtering_the_pool_again(seed):
    """Over 300 generations of ties, repeated genomes and re-evaluations, on short and on long
    fronts: the same state (front in the same order, genomes, best), log rows and front() bit
    for bit; an archive restored from the state midway goes on the same."""
    rng = np.random.default_rng(seed)
    long_front = seed % 2 == 1
    genes, reference = 3, (2.0, 1.0)
    new, old = Archive(genes, reference), PoolArchive(genes, reference)
    known = {}
    changed = 0
    for generation in range(300):
        genomes, objectives = random_generation(rng, genes, known, long_front)
        size = old.objectives.shape[0]
        new.add(genomes, objectives)
        old.add(genomes, objectives)
        changed += old.objectives.shape[0] != size
        assert bits(new.state()) == bits(old.state()), generation
        assert bits(new.log_row(generation, 0.5)) == bits(old.log_row(generation, 0.5))
        assert bits(new.front()) == bits(old.front())
        if generation % 50 == 25:
            new = Archive(genes, reference)
            new.restore(old.state())
        if generation == 100:
            held = new.state()                  # a checkpoint's: it must not change later
            held_bits = bits(held)
    assert bits(held) == held_bits
    with pytest.raises(ValueError):
        new.genomes[0, 0] = 1.0                 # views of the archive's store: read-only
    assert old.objectives.shape[0] > (150 if long_front else 5) and changed > 20, \
        "the front grew and changed"


def test_hypervolumes_are_the_sum_they_were():
    """hypervolume_2d of any points, and front_hypervolume_2d of a front sorted by work
    (stably, as the archive keeps it), are bit for bit the earlier hypervolume_2d's of them."""
    rng = np.random.default_rng(5)
    values = np.array([-np.inf, -0.0, 0.0, 0.25, 0.5, 1.0, 1.5, 2.0, np.inf])
    for trial in range(1000):
        size = int(rng.integers(0, 40))
        points = values[rng.integers(0, values.size, size=(size, 2))] if trial % 2 else \
            rng.random((size, 2)) * 2.5
        reference = (2.0, 1.5) if trial % 3 else (np.inf, 1.5)
        assert bits(hypervolume_2d(points, reference)) == bits(
            pool_hypervolume_2d(points, reference))
        front = points[non_dominated_2d(points)]
        front = front[np.argsort(front[:, 0], kind="stable")]
        assert bits(front_hypervolume_2d(front, reference)) == bits(
            pool_hypervolume_2d(front, reference))


def test_a_genome_evaluated_again_is_one_point_the_first():
    """The genome already on the front stays (not its equal re-evaluation); a re-evaluation that
    dominates it replaces it; in one generation the first of equal genomes is kept."""
    archive = Archive(1, (10.0, 10.0))
    archive.add(np.array([[1.0], [2.0]]), objectives_of([1, 2], [2, 1], [0, 0]))
    archive.add(np.array([[1.0], [3.0], [3.0]]), objectives_of([1, 1.5, 1.5], [2, 1.5, 1.5],
                                                               [0, 0, 0]))
    assert archive.genomes.tolist() == [[1.0], [2.0], [3.0]]
    archive.add(np.array([[2.0]]), objectives_of([0.5], [0.5], [0]))
    assert archive.genomes.tolist() == [[2.0]]
    assert archive.objectives.tolist() == [[0.5, 0.5]]
    assert archive.log_row(3, 0.0)["hypervolume"] == 9.5 * 9.5


def test_merge_equals_the_filter_of_the_union():
    """merge_front_2d on fronts of lattice points (duplicates, 0.0 and -0.0, infinities) and
    candidates: the mask of the union's non-dominated filter, split in two."""
    rng = np.random.default_rng(11)
    values = np.array([-np.inf, -0.0, 0.0, 0.5, 1.0, 1.5, 2.0, np.inf])
    for _ in range(2000):
        pool = values[rng.integers(0, values.size, size=(int(rng.integers(0, 30)), 2))]
        front = pool[non_dominated_2d(pool)]
        front = front[np.argsort(front[:, 0], kind="stable")]
        candidates = values[rng.integers(0, values.size, size=(int(rng.integers(0, 10)), 2))]
        dominated, enters = merge_front_2d(front, candidates)
        union = non_dominated_2d(np.concatenate([front, candidates]).reshape(-1, 2))
        assert (~dominated).tolist() == union[:front.shape[0]].tolist()
        assert enters.tolist() == union[front.shape[0]:].tolist()


def test_restore_refuses_what_add_never_keeps():
    """A front with a dominated point, or a genome twice, does not fit: ValueError."""
    archive = Archive(1, (1.0, 1.0))
    state = Archive(1, (1.0, 1.0)).state()
    with pytest.raises(ValueError, match="dominated"):
        archive.restore({**state, "genomes": np.array([[0.0], [1.0]]),
                         "objectives": np.array([[0.1, 0.1], [0.2, 0.2]])})
    with pytest.raises(ValueError, match="twice"):
        archive.restore({**state, "genomes": np.array([[0.0], [0.0]]),
                         "objectives": np.array([[0.1, 0.2], [0.2, 0.1]])})
