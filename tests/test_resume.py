"""Checkpoints: a run killed with SIGKILL and resumed ends with the files of an uninterrupted run."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from search.results import read_csv

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ["--set", "task.steps=400", "--set", "family.blend_bounds=[0.5, 10.0]",
            "--set", "algorithm.generations=120",
            "--set", "algorithm.checkpoint_every=2", "--no-plots", "--quiet"]


def command(config, out, *extra):
    return [sys.executable, "-m", "search", "run", str(ROOT / "configs" / config), "--out",
            str(out), *SETTINGS, *extra]


def rows_without_time(path):
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in read_csv(path)]


def wait_for(path, process, timeout=120):
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < deadline, "no checkpoint written"
        time.sleep(0.02)


@pytest.mark.parametrize("config", ["paper_nsga2.yaml", "paper_ga_multisegment.yaml"])
def test_sigkill_then_resume_equals_uninterrupted(tmp_path, config):
    """Kill -9 after the first checkpoint, --resume, and compare with a run never stopped."""
    reference = tmp_path / "reference"
    subprocess.run(command(config, reference), check=True, capture_output=True, timeout=300)

    out = tmp_path / "killed"
    process = subprocess.Popen(command(config, out), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    wait_for(out / "checkpoint.pkl", process)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not json.loads((out / "manifest.json").read_text())["completed"]
    assert not (out / "best.json").exists(), "killed before the end, as intended"

    refused = subprocess.run(command(config, out), capture_output=True, text=True)
    assert refused.returncode == 2, "an existing run directory is not overwritten silently"
    subprocess.run(command(config, out, "--resume"), check=True, capture_output=True,
                   timeout=300)
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        assert (out / name).read_text() == (reference / name).read_text(), name
    assert rows_without_time(out / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")
    assert json.loads((out / "manifest.json").read_text())["completed"]


def test_ctrl_c_writes_a_checkpoint_and_says_how_to_resume(tmp_path):
    """SIGINT ends the run cleanly (exit 130, no traceback) with a resumable checkpoint."""
    out = tmp_path / "interrupted"
    process = subprocess.Popen(command("paper_nsga2.yaml", out), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    wait_for(out / "convergence.csv", process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 0:
        pytest.skip("the run finished before the interrupt arrived")
    assert process.returncode == 130
    assert "Traceback" not in stderr and "--resume" in stderr
    assert (out / "checkpoint.pkl").exists()
    resumed = subprocess.run(command("paper_nsga2.yaml", out, "--resume"), capture_output=True,
                             text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads((out / "manifest.json").read_text())["completed"]
