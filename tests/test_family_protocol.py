"""Every registered trajectory family keeps the family protocol (search.trajectories.protocol).

The tests iterate ``FAMILIES`` by name and build each family from its default ``family`` section,
as a config naming only ``family.name`` gets it: a new family is tested without a line here. What
is particular to one family (its gene layout, its time law, its bounds' scaling) is in
test_families.py and test_spline.py.
"""
import functools

import numpy as np
import pytest

from search.config import load_config
from search.dynamics.inverse import torques
from search.dynamics.task import Task
from search.problem.problem import Problem
from search.trajectories.protocol import (AnalyticFamily, Family, GridFamily, KnotFamily,
                                          family_bounds, initial_genome, is_analytic)
from search.trajectories.registry import FAMILIES

from conftest import ROOT

BASE = ROOT / "configs" / "paper_nsga2.yaml"
#: Other postures, another duration and grid than the paper's.
OTHER = Task(start=(0.3, -0.4, 1.1), end=(-0.2, 0.5, 0.9), duration=3.0, steps=600)


@functools.lru_cache(maxsize=None)
def built(name: str):
    """(family, arm, the paper's task on 400 steps) of a config naming only ``family.name``."""
    config, _ = load_config(BASE, [("family", {"name": name}), ("task.steps", 400)])
    return FAMILIES[name].build(config.family), config.robot_model(), config.task_model()


def relative(got: np.ndarray, expected: np.ndarray) -> float:
    """|got - expected| / |expected| over all their elements (a jump of the accelerations between
    two samples spoils a difference there, not the norm)."""
    return float(np.linalg.norm(got - expected) / np.linalg.norm(expected))


def tasks(name: str) -> list[Task]:
    return [built(name)[2], OTHER]


def genomes_of(family, task: Task, n: int, seed: int = 0, spread: float = 1.0) -> np.ndarray:
    """``n`` genomes drawn uniformly in the family's bounds on ``task`` shrunk by ``spread``
    about the box's centre, read-only."""
    low, high = family_bounds(family, task)
    u = np.random.default_rng(seed).uniform(-spread, spread, size=(n, low.size))
    genomes = (low + high) / 2 + u * (high - low) / 2
    genomes.flags.writeable = False
    return genomes


ANALYTIC = [name for name in FAMILIES if is_analytic(built(name)[0])]


@pytest.mark.parametrize("name", list(FAMILIES))
def test_each_family_keeps_the_protocol_of_one_kind(name):
    """A Family of exactly one kind: gene names, bounds and initial genome of its length D."""
    family, robot, task = built(name)
    assert isinstance(family, Family)
    assert isinstance(family, AnalyticFamily) != isinstance(family, GridFamily)
    assert Problem(robot=robot, task=task, family=family).analytic == is_analytic(family)
    n_genes = family.n_genes(task.n_joints)
    assert len(family.gene_names(task.n_joints)) == n_genes
    low, high = family_bounds(family, task)
    assert low.shape == high.shape == (n_genes,)
    assert np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()
    start = initial_genome(family, task)
    assert start.shape == (n_genes,) and ((low <= start) & (start <= high)).all()


def test_the_shipped_families_are_of_their_kind():
    """The splines have exact states; the via-point families are knots the compiled kernel
    walks (the dense family's ``knots``, an int, does not make it one)."""
    kinds = {name: (is_analytic(built(name)[0]), isinstance(built(name)[0], KnotFamily))
             for name in ("bilinear", "multisegment", "spline", "dense")}
    assert kinds == {"bilinear": (False, True), "multisegment": (False, True),
                     "spline": (True, False), "dense": (True, False)}


def test_a_family_without_states_is_not_analytic():
    family = built("multisegment")[0]
    assert not is_analytic(family) and not isinstance(object(), Family)


@pytest.mark.parametrize("which", [0, 1], ids=["paper", "other"])
@pytest.mark.parametrize("name", list(FAMILIES))
def test_trajectories_span_the_task(name, which):
    """(P, N + 1, J) angles from the task's start posture to its end posture."""
    family = built(name)[0]
    task = tasks(name)[which]
    q = family.trajectories(genomes_of(family, task, 5, seed=1), task)
    assert q.shape == (5, task.steps + 1, task.n_joints)
    np.testing.assert_allclose(q[:, 0], np.broadcast_to(task.start, (5, 3)), atol=1e-12, rtol=0)
    np.testing.assert_allclose(q[:, -1], np.broadcast_to(task.end, (5, 3)), atol=1e-12, rtol=0)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_decode_gives_one_value_per_genome(name):
    """Each parameter has one row per genome, the genome's own; or it is shared by all."""
    family, _, task = built(name)
    genomes = genomes_of(family, task, 4, seed=2)
    together = family.decode(genomes, task)
    assert together
    for p in range(4):
        alone = family.decode(genomes[p:p + 1], task)
        assert alone.keys() == together.keys()
        for key, value in together.items():
            if np.shape(alone[key]) == np.shape(value):        # shared by every genome
                np.testing.assert_array_equal(alone[key], value, err_msg=key)
            else:
                assert np.shape(value)[0] == 4, key
                np.testing.assert_allclose(alone[key][0], value[p], rtol=1e-13, atol=1e-15,
                                           err_msg=key)


@pytest.mark.parametrize("name", list(FAMILIES))
def test_histories_are_the_sampled_motion(name):
    """Problem.histories (the history CSVs', figures' and explorer's) on the task's whole grid:
    the family's angles, speeds their differences, torques those of the states."""
    family, robot, task = built(name)
    problem = Problem(robot=robot, task=task, family=family)
    genomes = genomes_of(family, task, 3, seed=3)
    history = problem.histories(genomes)
    np.testing.assert_array_equal(history["t"], task.times)
    for key in ("q", "qd", "qdd", "torque", "power"):
        assert history[key].shape == (3, task.steps + 1, 3), key
    np.testing.assert_allclose(history["q"], problem.trajectories(genomes), rtol=0, atol=1e-15)
    speed = np.gradient(history["q"], task.dt, axis=1)
    assert relative(history["qd"][:, 1:-2], speed[:, 1:-2]) < 0.1
    np.testing.assert_allclose(history["torque"], torques(history["q"], history["qd"],
                                                          history["qdd"], robot),
                               rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(history["power"], history["torque"] * history["qd"])


@pytest.mark.parametrize("which", [0, 1], ids=["paper", "other"])
@pytest.mark.parametrize("name", ANALYTIC)
def test_exact_states_agree_with_the_sampled_angles(name, which):
    """At rest at both ends; on the grid, the angles are ``trajectories`` and their central
    differences the speeds, whose differences are the accelerations."""
    family = built(name)[0]
    task = tasks(name)[which]
    genomes = genomes_of(family, task, 4, seed=4)
    q, qd, qdd = family.states(genomes, task.times, task)
    np.testing.assert_array_equal(q, family.trajectories(genomes, task))
    np.testing.assert_allclose(qd[:, [0, -1]], 0.0, atol=1e-12)
    inner = slice(1, -1)
    assert relative(np.gradient(q, task.dt, axis=1)[:, inner], qd[:, inner]) < 1e-2
    assert relative(np.gradient(qd, task.dt, axis=1)[:, inner], qdd[:, inner]) < 0.1


@pytest.mark.parametrize("name", ANALYTIC)
def test_exact_derivatives_match_differences_at_any_time(name):
    """Central differences of q give qd, and of qd give qdd, at random times (h = 1 us)."""
    family, _, task = built(name)
    genomes = genomes_of(family, task, 6, seed=2, spread=0.5)
    times = np.sort(np.random.default_rng(3).uniform(0.01, task.duration - 0.01, 200))
    h = 1e-6
    q, qd, qdd = family.states(genomes, times, task)
    q_plus, qd_plus, _ = family.states(genomes, times + h, task)
    q_minus, qd_minus, _ = family.states(genomes, times - h, task)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * h), qd,
                               atol=1e-7 * np.abs(qd).max() + 1e-9)
    np.testing.assert_allclose((qd_plus - qd_minus) / (2 * h), qdd, atol=1e-6 * np.abs(qdd).max())
