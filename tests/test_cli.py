"""The command line: Table 1 from one command, evaluating a user's CSV, clean errors."""
import json

import pytest

from search.trajectories import techniques
from search.dynamics.task import Task
from search.results.trajectory_csv import write_trajectory_csv

from conftest import ROOT, run_cli


def test_table1_command_writes_csv_and_markdown(tmp_path):
    """`search run configs/paper_table1.yaml --out DIR` writes table1.csv and table1.md."""
    out = tmp_path / "t1"
    result = run_cli("run", ROOT / "configs/paper_table1.yaml", "--out", out, "--no-plots")
    assert result.returncode == 0, result.stderr
    lines = (out / "table1.csv").read_text().splitlines()
    assert lines[0] == "technique,W1,W2,W3,W,max_G1,max_G2,max_G3"
    assert [line.split(",")[0] for line in lines[1:]] == ["a+a-", "cos_var", "linear", "bilinear"]
    markdown = (out / "table1.md").read_text()
    assert "misprint" in markdown and "7.41e-4" in markdown
    assert json.loads((out / "manifest.json").read_text())["completed"] is True


def test_existing_results_are_refused(tmp_path):
    """An explicit --out that holds results is refused without --force, with exit status 2."""
    out = tmp_path / "t1"
    assert run_cli("run", ROOT / "configs/paper_table1.yaml", "--out", out,
                   "--no-plots").returncode == 0
    again = run_cli("run", ROOT / "configs/paper_table1.yaml", "--out", out, "--no-plots")
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert "--force" in again.stderr


def test_evaluate_matches_table1(tmp_path):
    """`search evaluate` of the cos_var trajectory prints the paper's cos_var row."""
    task = Task.paper()
    path = tmp_path / "cos.csv"
    write_trajectory_csv(path, task.times, techniques.cos_var(task)[0])
    result = run_cli("evaluate", path, "--robot", ROOT / "configs/robots/paper.yaml")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["W"] == pytest.approx(7.41e-5, rel=0.01)
    assert report["max_G1"] == pytest.approx(5.98e-5, rel=0.01)


@pytest.mark.parametrize("content, message", [
    ("t,theta1,theta2\n0,0,0\n1,0,0\n2,0,0\n", "theta3"),
    ("t,theta1,theta2,theta3\n0,0,0,0\n1,0,0,0\n", "at least 3"),
    ("t,theta1,theta2,theta3\n0,0,0,0\n1,0,0,0\n3,0,0,0\n", "uniform"),
    ("t,theta1,theta2,theta3\n0,0,0,0\n1,nan,0,0\n2,0,0,0\n", "NaN"),
    ("t,theta1,theta2,theta3\n0,0,0,0\n1,x,0,0\n2,0,0,0\n", "non-numeric"),
])
def test_evaluate_rejects_bad_csv(tmp_path, content, message):
    """A bad trajectory file gets a one-line error naming the file, exit 2, no traceback."""
    path = tmp_path / "bad.csv"
    path.write_text(content)
    result = run_cli("evaluate", path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert message in result.stderr and "bad.csv" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_config_reference_page_is_up_to_date():
    """configs/README.md is exactly what `search keys` prints, so docs and loader cannot drift."""
    from search.config import describe_keys
    assert (ROOT / "configs" / "README.md").read_text() == describe_keys()
