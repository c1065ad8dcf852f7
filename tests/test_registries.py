"""Open registries: a family and an objective registered from this module (after import) run,
resume, plot and report end to end; each is unregistered after its test."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from search import run
from search.cli import main
from search.config import ConfigError, load_config, describe_keys
from search.dynamics import measures
from search.dynamics.keys import key, positive
from search.trajectories import registry

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_nsga2.yaml"


@dataclasses.dataclass(frozen=True)
class ArcKeys:
    """The toy family's one key of its own."""

    arc_swing: float = key("arc: how far the one gene bends the straight line, in units of "
                           "each joint's displacement", positive, default=0.5)


@dataclasses.dataclass(frozen=True)
class Arc:
    """A one-gene family: the straight line plus g sin(pi t / T) times each joint's
    displacement, on a smooth time law s(t) = 3 (t/T)^2 - 2 (t/T)^3 (at rest at both ends)."""

    swing: float = 0.5
    name: str = "arc"

    def n_genes(self, n_joints):
        return 1

    def gene_names(self, n_joints):
        return ["bend"]

    def bounds(self, n_joints):
        return np.array([-self.swing]), np.array([self.swing])

    def straight_line_genome(self, n_joints):
        return np.zeros(1)

    def decode(self, genomes, task):
        return {"bend": np.asarray(genomes)[:, 0]}

    def trajectories(self, genomes, task):
        t = task.times / task.duration
        s = 3 * t ** 2 - 2 * t ** 3
        start, end = np.asarray(task.start), np.asarray(task.end)
        line = start + s[:, None] * (end - start)                      # (N + 1, J)
        bend = np.asarray(genomes)[:, :1, None] * np.sin(np.pi * s)[None, :, None] \
            * (end - start)
        return line[None] + bend


def _squared_peak(m):
    return m.total("peak_torque") ** 2


@pytest.fixture
def toys():
    """The arc family and a squared-peak objective, registered for one test only."""
    family = registry.register(registry.FamilyEntry(
        "arc", lambda section: Arc(swing=section.arc_swing), frozenset({"arc_swing"}),
        description="a one-gene bend of the straight line", Parameters=ArcKeys,
        text=lambda section, family, g: f"arc, bent up to {g(family.swing)} of the line"))
    objective = measures.register(measures.Objective(
        "squared_peak", "squared_peak", "P2", "N^2 m^2", _squared_peak,
        description="the peak torque squared", noun="squared peak", title="squared peak P2"))
    yield family, objective
    registry.unregister("arc")
    measures.unregister("squared_peak")


SMALL = {"family": {"name": "arc", "arc_swing": 0.8}, "objectives": ["absolute_work",
                                                                     "squared_peak"],
         "algorithm.hypervolume_reference": [1e-3, 1e-6], "task.steps": 200,
         "algorithm.population": 8, "algorithm.generations": 4,
         "algorithm.checkpoint_every": 2, "plots": False}


def test_a_family_and_an_objective_registered_at_run_time_run_end_to_end(tmp_path, toys):
    config, resolved = load_config(CONFIG, list(SMALL.items()))
    assert config.family.arc_swing == 0.8 and list(resolved["family"])[-1] == "arc_swing"
    assert "family.arc_swing" in describe_keys() and "squared_peak" in describe_keys()
    out = tmp_path / "arc"
    run(CONFIG, out, progress=False, overrides={**SMALL, "algorithm.generations": 2})
    run(CONFIG, out, progress=False, resume=True, overrides=SMALL)
    whole = tmp_path / "whole"
    run(CONFIG, whole, progress=False, overrides=SMALL)
    for name in ("pareto.csv", "best.json"):
        assert (out / name).read_text() == (whole / name).read_text(), name
    header = (out / "pareto.csv").read_text().splitlines()[0]
    assert header == "work,squared_peak,bend"
    rows = np.loadtxt(out / "pareto.csv", delimiter=",", skiprows=1, ndmin=2)
    assert (np.abs(rows[:, 2]) <= 0.8).all() and (rows[:, 1] > 0).all()
    assert main(["plot", str(out), "--no-animation", "--quiet"]) == 0
    report = (out / "report.md").read_text()
    assert "arc, bent up to 0.8 of the line" in report
    assert "| solution | W (J) | P2 (N^2 m^2) | W / bound |" in report
    assert (out / "report.html").stat().st_size > 1000
    assert (out / "plots" / "pareto.png").exists()


def test_registering_leaves_nothing_behind():
    """The fixture unregistered them: the loader refuses the names again."""
    assert "arc" not in registry.FAMILIES and "squared_peak" not in measures.OBJECTIVES
    with pytest.raises(ConfigError) as error:
        load_config(CONFIG, [("family.name", "arc")])
    assert error.value.key == "family.name"
    assert "arc_swing" not in describe_keys()
