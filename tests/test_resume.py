"""Checkpoints: a run killed with SIGKILL, or stopped by a signal, and resumed ends with the files
of an uninterrupted run.

Only the run that is killed or stopped is a subprocess; the reference runs and the resumed ones
run in this process.
"""
import json
import signal
import subprocess
import sys
import time

import pytest

from search.cli import main

from conftest import ROOT, rows_without_time

SETTINGS = ["--set", "task.steps=400", "--set", "family.blend_bounds=[0.5, 10.0]",
            "--set", "algorithm.generations=120",
            "--set", "algorithm.checkpoint_every=2", "--no-plots", "--quiet"]


def arguments(config, out, *extra):
    """The arguments of ``search run`` of ``config`` (a shipped config) into ``out``."""
    return ["run", str(ROOT / "configs" / config), "--out", str(out), *SETTINGS, *extra]


def command(config, out, *extra):
    return [sys.executable, "-m", "search", *arguments(config, out, *extra)]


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
    assert main(arguments(config, reference)) == 0

    out = tmp_path / "killed"
    process = subprocess.Popen(command(config, out), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    wait_for(out / "checkpoint.json", process)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not json.loads((out / "manifest.json").read_text())["completed"]
    assert not (out / "best.json").exists(), "killed before the end, as intended"

    assert main(arguments(config, out)) == 2, "an existing run directory is not overwritten"
    assert main(arguments(config, out, "--resume")) == 0
    for name in ("pareto.csv", "best.json", "best_trajectory.csv"):
        assert (out / name).read_text() == (reference / name).read_text(), name
    assert rows_without_time(out / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")
    assert json.loads((out / "manifest.json").read_text())["completed"]


#: Generations of the run a signal stops once it has logged 2 (of about 10 ms each, after the
#: initial one): the signal lands hundreds of generations, seconds, before the end, and the whole
#: run takes seconds.
GENERATIONS = 300
LONG = ["--set", "algorithm.population=8", "--set", f"algorithm.generations={GENERATIONS}",
        "--set", "algorithm.checkpoint_every=1000"]


def rows_written(path):
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


@pytest.fixture(scope="module")
def never_stopped(tmp_path_factory):
    """The run the stop signals interrupt, run to its end."""
    out = tmp_path_factory.mktemp("never_stopped") / "run"
    assert main(arguments("paper_nsga2.yaml", out, *LONG)) == 0
    return out


@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_signal_checkpoints_says_how_to_resume_and_resumes_exactly(tmp_path, stop,
                                                                         never_stopped):
    """A stop signal ends the run between generations: exit 130, one line naming --resume, a
    checkpoint of the last whole generation; resumed, it equals a run never stopped."""
    out = tmp_path / "interrupted"
    process = subprocess.Popen(command("paper_nsga2.yaml", out, *LONG),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while rows_written(out / "convergence.csv") < 3:
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the run never started its generations"
        time.sleep(0.01)
    process.send_signal(getattr(signal, stop))
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "--resume" in lines[0] and stop in lines[0], stderr
    saved = json.loads((out / "checkpoint.json").read_text())
    assert saved["algorithm"]["generation"] == rows_written(out / "convergence.csv") - 1 < (
        GENERATIONS)
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"

    assert main(arguments("paper_nsga2.yaml", out, *LONG, "--resume")) == 0
    reference = never_stopped
    for name in ("pareto.csv", "best.json"):
        assert (out / name).read_text() == (reference / name).read_text(), name
    assert rows_without_time(out / "convergence.csv") == rows_without_time(
        reference / "convergence.csv")
