"""A CMA-ES run continued from its checkpoint (which replays the strategy's generations since
its last restart) ends with the files of a run never stopped: the replay runs with one BLAS
thread, as the loop does (OpenBLAS's threads give other bits in the eigendecompositions; on
one core this test cannot fail)."""
from search.cli import main

from conftest import ROOT, rows_without_time

SETTINGS = ["--set", "task.steps=400", "--no-plots", "--quiet"]


def arguments(out, evaluations, *extra):
    return ["run", str(ROOT / "configs" / "paper_spline_cmaes.yaml"), "--out", str(out),
            "--set", f"algorithm.evaluations={evaluations}", *SETTINGS, *extra]


def test_extended_cmaes_run_equals_one_run_of_the_larger_budget(tmp_path):
    """1 600 evaluations, then extended to 3 200 from the finished run's checkpoint: the same
    front, best solution and log as 3 200 evaluations at once."""
    reference, extended = tmp_path / "reference", tmp_path / "extended"
    assert main(arguments(reference, 3200)) == 0
    assert main(arguments(extended, 1600)) == 0
    assert main(arguments(extended, 3200, "--resume")) == 0
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        assert (extended / name).read_text() == (reference / name).read_text(), name
    assert rows_without_time(extended / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")
