"""Batches (issue 9, C4 and C8).

C4: a run failing in a batch is recorded, the rest finish, exit 1, ``--resume`` retries it.
C8: a Table 1 config in a batch never runs a GA; batch folder names never collide and stay
within 255 bytes.
"""
from __future__ import annotations

import os

import pytest
import yaml

from conftest import (TABLE1, write_experiment, snapshot, assert_untouched, cli, assert_refusal,
                      strict_json, manifest, is_ours, csv_rows, run_folders)


# ------------------------------------------------------------------ C4: contained failures

# Uniform draws in [-1e308, 1e308] overflow numpy (high - low is inf): the override passes
# validation, and the run fails on its own at its first draw.
#: The override of the run that fails: valid config, so the failure is injected at run time.
FAILING_VIA_BOUNDS = [0.0, 2.0]


def test_c4_a_failing_run_is_recorded_and_the_batch_goes_on(tmp_path, capsys, cfg, monkeypatch):
    """C4: in a batch, a run that fails at run time is recorded (manifest "status": "failed"
    with a "message", a summary.csv row with status failed); the other run finishes, summary
    and figures are written, exit 1, stderr names the failed run; --resume retries it.

    Every config that loads is now one that runs, so the failure is injected: the evaluator
    of the run with ``FAILING_VIA_BOUNDS`` raises (``--jobs 1`` runs in this process)."""
    from search.runs import runner
    real_build = runner.build_problem

    def failing_build(config, *args, **kwargs):
        problem = real_build(config, *args, **kwargs)
        if list(config.family.via_bounds) == FAILING_VIA_BOUNDS:
            def evaluate(*_, **__):
                raise RuntimeError("injected failure of the evaluator")
            object.__setattr__(problem, "evaluate", evaluate)
        return problem

    monkeypatch.setattr(runner, "build_problem", failing_build)

    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/random.yaml"], [1],
                                  {"family.via_bounds": [[0.0, 1.0], FAILING_VIA_BOUNDS]})
    out = tmp_path / "batch"
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet")
    assert status == 1, err
    runs = run_folders(out)
    assert len(runs) == 2, runs
    failed = [r for r in runs if manifest(r).get("status") == "failed"]
    assert len(failed) == 1, [manifest(r).get("status") for r in runs]
    failed_run, = failed
    assert "injected failure" in manifest(failed_run).get("message", "")
    good_run, = [r for r in runs if r != failed_run]
    assert manifest(good_run).get("status") != "failed"
    assert strict_json((good_run / "best.json").read_text())["total_work"] > 0
    assert failed_run.parent.name in err or str(failed_run) in err, err
    # "A row with status failed": a status column saying so, or (rows being per group of
    # seeds) a count of failed runs; the row is the failing override's.
    rows = csv_rows(out / "summary.csv")
    assert len(rows) == 2, rows
    shows_failure = [row.get("status") == "failed" or int(row.get("failed") or 0) > 0
                      for row in rows]
    assert sorted(shows_failure) == [False, True], rows
    assert "2.0" in " ".join(rows[shows_failure.index(True)].values())
    assert (out / "summary.md").exists()
    assert any((out / "plots").glob("*.png")), "batch figures"

    good_before = snapshot(good_run)
    stamp = (failed_run / "manifest.json").stat().st_mtime_ns
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots",
                         "--resume")
    assert status == 1, err
    assert (failed_run / "manifest.json").stat().st_mtime_ns != stamp, "the failed run retried"
    assert manifest(failed_run).get("status") == "failed"
    assert snapshot(good_run) == good_before, "the finished run is kept as it is"


# --------------------------------------------------------------------- C8: batches

def test_c8_table1_config_in_a_batch_never_runs_a_ga(tmp_path, capsys):
    """C8: a `job: table1` config in a batch either runs Table 1 (table1.csv, no GA outputs)
    or is refused with exit 2 and nothing created."""
    experiment = write_experiment(tmp_path / "exp.yaml", [str(TABLE1)], [1])
    out = tmp_path / "batch"
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots")
    if status == 2:
        assert_refusal(status, err)
        assert not out.exists()
        return
    assert status == 0, err
    runs = run_folders(out)
    assert runs, "no run folder"
    for run in runs:
        assert (run / "table1.csv").exists(), run
        assert not (run / "convergence.csv").exists() and not (run / "pareto.csv").exists()


BATCH_NAMES = {
    "slash-vs-underscore": ["a/b", "a_b"],
    "long-values-differing-at-the-end": ["x" * 300 + "1", "x" * 300 + "2"],
    "multibyte": ["é" * 200, "e"],
    "escape-attempt": ["../../escape", "x"],
}


@pytest.mark.parametrize("values", BATCH_NAMES.values(), ids=BATCH_NAMES.keys())
def test_c8_batch_run_names_are_distinct_and_short(tmp_path, capsys, cfg, values):
    """C8: override values a file name cannot hold, or too long for one, give one run folder
    each, inside the batch folder, every name within 255 bytes."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1],
                                  {"robot.name": values})
    out = tmp_path / "batch"
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots")
    assert status == 0, err
    runs = run_folders(out)
    names = sorted(yaml.safe_load((run / "config.yaml").read_text())["robot"]["name"]
                   for run in runs)
    assert names == sorted(values), "one run folder per value"
    for path in out.rglob("*"):
        for part in path.relative_to(tmp_path).parts:
            assert len(os.fsencode(part)) <= 255, part
    assert_untouched(before, snapshot(tmp_path), ours=("batch",))


@pytest.mark.parametrize("name", ["summary.csv", "summary.md", "plots", "manifest.json"])
def test_c8_group_named_like_a_batch_file(tmp_path, capsys, cfg, name):
    """C8: a config whose name is one of the batch folder's own files or folders: its runs and
    the batch's summary and figures all survive side by side (or exit 2, one line)."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1],
                                  {"name": [name]})
    out = tmp_path / "batch"
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet")
    if status == 2:
        assert_refusal(status, err)
        return
    assert status == 0, err
    assert (out / "summary.csv").is_file() and (out / "summary.md").is_file()
    assert is_ours(out)
    runs = run_folders(out)
    assert len(runs) == 1 and (runs[0] / "best.json").is_file(), runs
    assert any((out / "plots").glob("*.png")), "batch figures"


def test_c8_nul_in_an_override_value(tmp_path, capsys, cfg):
    """C8: values differing by a NUL character: distinct run folders, or exit 2 (one line)."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1],
                                  {"robot.name": ["a\0b", "a_b"]})
    out = tmp_path / "batch"
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots")
    if status == 2:
        assert_refusal(status, err)
        return
    assert status == 0, err
    names = sorted(yaml.safe_load((run / "config.yaml").read_text())["robot"]["name"]
                   for run in run_folders(out))
    assert names == sorted(["a\0b", "a_b"])
