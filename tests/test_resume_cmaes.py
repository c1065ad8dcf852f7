"""A CMA-ES run continued from its checkpoint (which replays the strategy's generations since
its last restart) ends with the files of a run never stopped: the replay runs with one BLAS
thread, as the loop does (OpenBLAS's threads give other bits in the eigendecompositions; on
one core this test cannot fail)."""
from search.cli import main

from conftest import ROOT, rows_without_time

SETTINGS = ["--set", "task.steps=400", "--no-plots", "--quiet"]
UNPOLISHED = ["--set", "algorithm.polish=0"]     # a polished run is not extended (below)


def arguments(out, evaluations, *extra):
    return ["run", str(ROOT / "configs" / "paper_spline_cmaes.yaml"), "--out", str(out),
            "--set", f"algorithm.evaluations={evaluations}", *SETTINGS, *extra]


def test_extended_cmaes_run_equals_one_run_of_the_larger_budget(tmp_path):
    """1 600 evaluations, then extended to 3 200 from the finished run's checkpoint: the same
    front, best solution and log as 3 200 evaluations at once."""
    reference, extended = tmp_path / "reference", tmp_path / "extended"
    assert main(arguments(reference, 3200, *UNPOLISHED)) == 0
    assert main(arguments(extended, 1600, *UNPOLISHED)) == 0
    assert main(arguments(extended, 3200, *UNPOLISHED, "--resume")) == 0
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        assert (extended / name).read_text() == (reference / name).read_text(), name
    assert rows_without_time(extended / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")


def test_a_polished_run_is_not_extended_and_says_why(tmp_path, capsys):
    """The shipped config's polish began once CMA-ES's share of the first budget was spent: a
    larger budget is refused with one line naming the key, exit 2, and the run left as it was."""
    out = tmp_path / "polished"
    assert main(arguments(out, 400)) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert main(arguments(out, 800, "--resume")) == 2
    error = capsys.readouterr().err.strip()
    assert "algorithm.evaluations" in error and "polished run cannot be extended" in error
    assert len(error.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
