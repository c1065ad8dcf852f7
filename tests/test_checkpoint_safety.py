"""C5 (issue 9): checkpoints are plain JSON, never unpickled; a bad checkpoint.json is a
one-line error."""
from __future__ import annotations

import json
import pickle
import shutil
import signal
from pathlib import Path

import pytest

from conftest import (write_configs, write_experiment, forms, cli, assert_refusal, copy_of,
                      run_limited, start, end_session, wait_until)


class PlantsMarker:
    """Unpickling this creates the file ``marker``: what a hostile checkpoint.pkl could do."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def hostile_pickle(marker: Path) -> bytes:
    """A pickle shaped like the old checkpoints whose loading creates ``marker``; checked to
    work, so that a test relying on it can fail."""
    probe = marker.with_name(marker.name + ".probe")
    pickle.loads(pickle.dumps({"algorithm": PlantsMarker(probe), "rows": []}))
    assert probe.exists(), "the hostile pickle does not work"
    probe.unlink()
    return pickle.dumps({"algorithm": PlantsMarker(marker), "rows": []})


@pytest.fixture(scope="module")
def unfinished_batch(tmp_path_factory) -> Path:
    """A batch of ``long`` (seed 1, one job) killed with SIGKILL after the run's first
    checkpoint.json."""
    base = tmp_path_factory.mktemp("unfinished_batch")
    write_configs(base / "cfg")
    experiment = write_experiment(base / "exp.yaml", ["cfg/long.yaml"], [1])
    out = base / "batch"
    process = start("batch", experiment, "--out", out, "--jobs", "1", "--quiet", "--no-plots",
                    cwd=base)
    try:
        wait_until(lambda: any(out.glob("*/seed-1/checkpoint.json")), process,
                   "the run's checkpoint.json")
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=60)
    finally:
        end_session(process)
    return out


# ------------------------------------------------------------------- C5: safe checkpoints

@pytest.mark.parametrize("which", ["unfinished", "finished", "batch"])
def test_c5_checkpoints_are_plain_json(request, which):
    """C5: no run folder holds a pickle; every checkpoint.json is JSON, an unfinished run's a
    JSON object."""
    folder = request.getfixturevalue({"unfinished": "unfinished_run", "finished": "finished_run",
                                      "batch": "our_batch"}[which])
    assert not [p for p in folder.rglob("*") if p.suffix in (".pkl", ".pickle")]
    for path in folder.rglob("checkpoint.json"):
        json.loads(path.read_text())
    if which == "unfinished":
        assert isinstance(json.loads((folder / "checkpoint.json").read_text()), dict)


@pytest.mark.parametrize("beside", [True, False], ids=["beside-json", "instead-of-json"])
def test_c5_run_resume_never_unpickles(tmp_path, capsys, cfg, unfinished_run, beside):
    """C5: a hostile checkpoint.pkl in an unfinished run (beside checkpoint.json or alone):
    `run --resume` never loads it."""
    run = copy_of(unfinished_run, tmp_path / "run")
    marker = tmp_path / "marker"
    (run / "checkpoint.pkl").write_bytes(hostile_pickle(marker))
    if not beside:
        (run / "checkpoint.json").unlink()
    cli(capsys, "run", cfg.long, "--out", run, "--quiet", "--resume")
    assert not marker.exists(), "the pickle was loaded"


@pytest.mark.parametrize("beside", [True, False], ids=["beside-json", "instead-of-json"])
def test_c5_batch_resume_never_unpickles(tmp_path, capsys, cfg, unfinished_batch, beside):
    """C5: the same hostile checkpoint.pkl in an unfinished batch run: `batch --resume` never
    loads it."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/long.yaml"], [1])
    out = copy_of(unfinished_batch, tmp_path / "batch")
    run, = out.glob("*/seed-1")
    marker = tmp_path / "marker"
    (run / "checkpoint.pkl").write_bytes(hostile_pickle(marker))
    if not beside:
        (run / "checkpoint.json").unlink()
    cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots", "--resume")
    assert not marker.exists(), "the pickle was loaded"


BAD_CHECKPOINTS = {
    "corrupt": lambda good, marker: b"{this is not json",
    "empty": lambda good, marker: b"",
    "truncated": lambda good, marker: good[:len(good) // 2],
    "list": lambda good, marker: b"[]",
    "null": lambda good, marker: b"null",
    "string": lambda good, marker: b'"checkpoint"',
    "empty-object": lambda good, marker: b"{}",
    "wrong-types": lambda good, marker: b'{"algorithm": 5, "rows": "x", "generation": "ten"}',
    "binary": lambda good, marker: b"\x00\xff\xfe\x80" * 64,
    "pickle-named-json": lambda good, marker: hostile_pickle(marker),
    "deeply-nested": lambda good, marker: b"[" * 100_000 + b"]" * 100_000,
    "values-nulled": lambda good, marker: json.dumps(
        {key: None for key in json.loads(good)}).encode(),
    "values-as-text": lambda good, marker: json.dumps(
        {key: "x" for key in json.loads(good)}).encode(),
}


@pytest.mark.parametrize("make", BAD_CHECKPOINTS.values(), ids=BAD_CHECKPOINTS.keys())
def test_c5_bad_checkpoint_json_is_one_line(tmp_path, capsys, cfg, unfinished_run, make):
    """C5: a corrupt, empty, truncated or wrong-shaped checkpoint.json on --resume: exit 2,
    one line naming the file; nothing unpickled."""
    run = copy_of(unfinished_run, tmp_path / "run")
    marker = tmp_path / "marker"
    path = run / "checkpoint.json"
    path.write_bytes(make(path.read_bytes(), marker))
    status, _, err = cli(capsys, "run", cfg.long, "--out", run, "--quiet", "--resume")
    assert_refusal(status, err, "checkpoint.json")
    assert not marker.exists()


def test_c5_checkpoint_of_another_run_is_one_line(tmp_path, capsys, cfg, unfinished_run,
                                                   finished_run):
    """C5: a well-formed checkpoint.json of another run (2 via points and 8 individuals, where
    this run has 3 and 100) is wrong-shaped for this one: --resume exits 2 naming it."""
    run = copy_of(unfinished_run, tmp_path / "run")
    other = finished_run / "checkpoint.json"
    assert other.exists(), "a finished run keeps its checkpoint.json (to be extended)"
    shutil.copyfile(other, run / "checkpoint.json")
    status, _, err = cli(capsys, "run", cfg.long, "--out", run, "--quiet", "--resume")
    assert_refusal(status, err, "checkpoint.json")


ENDLESS_RUN_FILES = {
    "manifest.json": ("run", "manifest.json"),
    "config.yaml": ("run", "config.yaml"),
    "checkpoint.json": ("run", "checkpoint.json"),
    "plot-pareto.csv": ("plot", "pareto.csv"),
}


@pytest.mark.parametrize("command, name", ENDLESS_RUN_FILES.values(),
                         ids=ENDLESS_RUN_FILES.keys())
def test_c5_c7_run_file_that_never_ends(tmp_path, unfinished_run, plotted_run, command, name):
    """C5, C7: a run's manifest.json, config.yaml, checkpoint.json (on --resume) or pareto.csv
    (on plot) that is a symlink to /dev/zero: exit 2, one line naming it (or the run folder,
    for the manifest), without reading it to the end of memory."""
    configs = write_configs(tmp_path / "cfg")
    run = copy_of(unfinished_run if command == "run" else plotted_run, tmp_path / "run")
    (run / name).unlink()
    (run / name).symlink_to("/dev/zero")
    args = (["run", configs.long, "--out", run, "--quiet", "--resume"] if command == "run"
            else ["plot", run, "--no-animation"])
    result = run_limited(*args, cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr,
                   forms(run) if name == "manifest.json" else name)


def test_c5_checkpoint_json_that_is_a_folder_is_one_line(tmp_path, capsys, cfg, unfinished_run):
    """C5: checkpoint.json replaced by a folder: --resume exits 2 naming it."""
    run = copy_of(unfinished_run, tmp_path / "run")
    (run / "checkpoint.json").unlink()
    (run / "checkpoint.json").mkdir()
    status, _, err = cli(capsys, "run", cfg.long, "--out", run, "--quiet", "--resume")
    assert_refusal(status, err, "checkpoint.json")
