"""Batches on a Dask cluster (real worker processes, loopback only) write the files of a local
joblib batch, also when a worker dies mid-run, when a run fails, and when a batch is resumed."""
import json
import os
import re
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from search import cli
from search.runs.batch import run_batch
from search.config import load_experiment
from search.results.folder import FolderLock
from search.results.files import read_csv

try:
    import distributed
except ImportError:  # the tests that need no cluster still run
    distributed = None

needs_dask = pytest.mark.skipif(distributed is None, reason="dask.distributed is not "
                                "installed: pip install -e '.[distributed]'")

from conftest import ROOT, rows_without_time

SMOKE = ROOT / "experiments" / "smoke.yaml"
RUN_FILES = ("pareto.csv", "best.json", "best_trajectory.csv")
#: Files of a run that hold wall-clock times, dates or ids (and the lock, which names a pid).
TIMED_FILES = {"convergence.csv", "checkpoint.json", "manifest.json", ".lock"}
# GA runs of about 2 s each, checkpointed every 2 generations: a kill after a few
# generations lands mid-run, after a checkpoint.
LONG_EXPERIMENT = """
configs: [{config}]
seeds: [1, 2]
overrides:
  task.steps: [400]
  family.blend_bounds: [[0.5, 10.0]]
  algorithm.generations: [100]
  algorithm.checkpoint_every: [2]
  plots: [false]
"""


def compared_files(run: Path) -> set[str]:
    """A run's files but the timed ones and the temporary files a killed writer left."""
    return {path.name for path in run.iterdir()
            if path.name not in TIMED_FILES and not path.name.endswith(".tmp")}


def assert_same_batch(one: Path, two: Path) -> None:
    """Every file of every run byte for byte, but for the ones that hold wall-clock times
    (convergence.csv is compared without its wall_time column), and the batch's summaries."""
    runs = sorted(path.relative_to(one) for path in one.glob("*/seed-*"))
    assert runs and runs == sorted(path.relative_to(two) for path in two.glob("*/seed-*"))
    for run in runs:
        names = compared_files(one / run)
        assert names >= set(RUN_FILES) and names == compared_files(two / run), run
        for name in sorted(names):
            assert (one / run / name).read_bytes() == (two / run / name).read_bytes(), run / name
        assert rows_without_time(one / run / "convergence.csv") == rows_without_time(
            two / run / "convergence.csv"), run
        assert json.loads((two / run / "manifest.json").read_text())["completed"], run
    for name in ("summary.csv", "summary.md", "runs.csv"):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name


def writer_pid(folder: Path) -> int:
    """The pid a run folder's lock file names: the process that last wrote it."""
    return int(re.match(r"process (\d+)", (folder / ".lock").read_text()).group(1))


@pytest.fixture(scope="module")
def smoke_reference(tmp_path_factory):
    """The smoke experiment (3 configs x 2 seeds) run locally with joblib, one job."""
    out = tmp_path_factory.mktemp("reference") / "smoke"
    run_batch(load_experiment(SMOKE), out, jobs=1, progress=False)
    return out


def long_experiment(folder: Path):
    path = folder / "long.yaml"
    path.write_text(LONG_EXPERIMENT.format(config=ROOT / "configs" / "paper_ga_multisegment.yaml"))
    return load_experiment(path)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    """Two GA runs of 100 generations, run locally with joblib, one job."""
    folder = tmp_path_factory.mktemp("long")
    run_batch(long_experiment(folder), folder / "local", jobs=1, progress=False)
    return folder / "local"


@pytest.fixture(scope="module")
def cluster():
    """A running cluster of two single-thread worker processes, reached by its address."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0") as cluster, \
            distributed.Client(cluster) as client:
        yield cluster.scheduler_address, client


@needs_dask
def test_local_cluster_writes_the_files_of_a_local_batch(smoke_reference, tmp_path):
    """`--backend dask` without an address starts a LocalCluster: same files as joblib."""
    out = tmp_path / "dask"
    summaries = run_batch(load_experiment(SMOKE), out, jobs=2, progress=False, backend="dask")
    assert [s["status"] for s in summaries] == ["completed"] * 6
    assert_same_batch(smoke_reference, out)
    assert os.getpid() not in {writer_pid(run) for run in out.glob("*/seed-*")}, \
        "the runs were written by worker processes"


@needs_dask
def test_a_worker_killed_mid_run_changes_nothing(long_reference, cluster, tmp_path):
    """SIGKILL the worker writing a run, a few generations in: Dask runs the task again on a
    live worker, which continues the run from its last checkpoint, and the batch ends with the
    files of a local batch."""
    address, client = cluster
    experiment = long_experiment(tmp_path)
    out = tmp_path / "dask"
    outcome = {}

    def batch():
        try:
            outcome["summaries"] = run_batch(experiment, out, progress=False, backend="dask",
                                             scheduler=address)
        except BaseException as error:  # noqa: BLE001 - reported by the test's thread
            outcome["error"] = error

    thread = threading.Thread(target=batch)
    thread.start()
    deadline = time.monotonic() + 60
    victim = None
    while victim is None:
        assert thread.is_alive() and time.monotonic() < deadline, "no run got under way"
        for run in sorted(out.glob("*/seed-*")):
            log = run / "convergence.csv"
            if log.exists() and len(log.read_text().splitlines()) > 4 and FolderLock.holder(run):
                victim = run
                break
        time.sleep(0.01)
    pid = writer_pid(victim)
    assert pid in client.run(os.getpid).values(), "a worker process of the cluster"
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.2)
    manifest = json.loads((victim / "manifest.json").read_text())
    assert manifest["status"] == "running" and not (victim / "best.json").exists(), \
        "killed mid-run, as intended"
    assert (victim / "checkpoint.json").exists()
    thread.join(timeout=120)
    assert "error" not in outcome and not thread.is_alive()
    assert [s["status"] for s in outcome["summaries"]] == ["completed"] * 2
    assert writer_pid(victim) != pid, "the killed run was finished by another worker process"
    assert_same_batch(long_reference, out)


def unfinish_before_first_checkpoint(run: Path) -> None:
    """Put a finished run folder back in the state of a start killed during its first
    generation: manifest ``running``, the log's header and no checkpoint, no results."""
    manifest = json.loads((run / "manifest.json").read_text())
    manifest.update(status="running", completed=False)
    (run / "manifest.json").write_text(json.dumps(manifest))
    log = run / "convergence.csv"
    log.write_text(log.read_text().splitlines(keepends=True)[0])
    for name in RUN_FILES + ("checkpoint.json",):
        (run / name).unlink()


@needs_dask
def test_a_failed_run_is_recorded_and_resume_completes_the_batch(smoke_reference, cluster,
                                                                  tmp_path, capsys):
    """A partly finished batch: one run never started, one killed before its first
    checkpoint, and one whose folder another process holds. --resume on the cluster finishes
    the first two (the second afresh) and records the third as failed, for a reason of its
    own; a second --resume, the folder free, completes the batch."""
    address, _ = cluster
    out = tmp_path / "partial"
    shutil.copytree(smoke_reference, out)
    shutil.rmtree(out / "paper_nsga2" / "seed-2")
    unfinish_before_first_checkpoint(out / "paper_ga_multisegment" / "seed-2")
    busy = out / "paper_ga_multisegment" / "seed-1"
    untouched = out / "paper_random_bilinear" / "seed-1" / "best.json"
    stamp = untouched.stat().st_mtime_ns
    command = ["batch", str(SMOKE), "--out", str(out), "--resume", "--backend", "dask",
               "--scheduler", address, "--quiet", "--no-plots"]
    lock = FolderLock(busy)
    lock.acquire()
    try:
        assert cli.main(command) == 1
    finally:
        lock.release()
    assert "did not complete: paper_ga_multisegment/seed-1 (" in capsys.readouterr().err
    runs = {row["folder"]: row for row in read_csv(out / "runs.csv")}
    assert runs["paper_ga_multisegment/seed-1"]["status"] == "failed"
    assert f"in use by process {os.getpid()}" in runs["paper_ga_multisegment/seed-1"]["message"]
    assert {folder for folder, row in runs.items() if row["status"] == "completed"} == \
        set(runs) - {"paper_ga_multisegment/seed-1"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert manifest["failed"] == ["paper_ga_multisegment/seed-1"]

    assert cli.main(command) == 0
    assert_same_batch(smoke_reference, out)
    assert untouched.stat().st_mtime_ns == stamp, "finished runs are kept as they are"
    assert json.loads((out / "manifest.json").read_text())["status"] == "completed"


def test_dask_missing_is_one_line_saying_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    out = tmp_path / "batch"
    assert cli.main(["batch", str(SMOKE), "--out", str(out), "--backend", "dask",
                     "--quiet", "--no-plots"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "pip install -e '.[distributed]'" in error
    assert not out.exists(), "nothing is made before the backend is up"


def test_a_scheduler_needs_the_dask_backend(tmp_path, capsys):
    out = tmp_path / "batch"
    assert cli.main(["batch", str(SMOKE), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1",
                     "--quiet", "--no-plots"]) == 2
    assert "--scheduler: needs --backend dask" in capsys.readouterr().err
    assert not out.exists()
