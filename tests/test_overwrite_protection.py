"""Ownership and one writer per folder (issue 9, C2 and C3).

C2: only a folder whose manifest.json says ``"tool": "search"`` with a ``run_id`` is ours;
``--force`` and ``--resume`` never touch anything else, nor the current folder, its ancestors
or the home folder.
C3: one writer per folder (an OS lock, freed by kill -9); no orphan writers after kill -9 of a
parallel batch.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from conftest import (TABLE1, write_experiment, make_tree, snapshot, assert_untouched, forms, cli,
                      assert_refusal, strict_json, manifest, is_ours, csv_rows, run_folders,
                      copy_of, search_command, start, end_session, wait_until, data_rows)


@pytest.fixture
def batch_copy(tmp_path, our_batch, cfg) -> SimpleNamespace:
    """A copy of ``our_batch`` in tmp_path with the experiment that made it."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1, 2])
    out = copy_of(our_batch, tmp_path / "batch")
    seed_one = sorted(out.glob("*/seed-1"))
    assert len(seed_one) == 1, seed_one
    return SimpleNamespace(experiment=experiment, out=out, seed_one=seed_one[0])


# ----------------------------------------------------------------------- C2: ownership

FOREIGN = {
    "user-file": {"thesis.tex": b"\\documentclass{article}\n"},
    "web-app-manifest": {"manifest.json": b'{"name": "my-web-app"}\n',
                         "index.html": b"<html></html>\n"},
    "empty-object-manifest": {"manifest.json": b"{}\n"},
    "tool-without-run-id": {"manifest.json": b'{"tool": "search"}\n',
                            "config.yaml": b"my: settings\n"},
    "other-tool": {"manifest.json": b'{"tool": "webpack", "run_id": "abc"}\n',
                   "data.csv": b"a,b\n1,2\n"},
    "list-manifest": {"manifest.json": b'["tool", "search", "run_id"]\n'},
    "yaml-manifest": {"manifest.json": b"tool: search\nrun_id: 1\n", "notes.txt": b"mine\n"},
    "user-config-and-checkpoint": {"config.yaml": b"my: settings\n",
                                   "checkpoint.json": b'{"mine": true}\n'},
}
FLAGS = {"plain": (), "force": ("--force",), "resume": ("--resume",)}


@pytest.mark.parametrize("flags", FLAGS.values(), ids=FLAGS.keys())
@pytest.mark.parametrize("contents", FOREIGN.values(), ids=FOREIGN.keys())
def test_c2_foreign_folder_is_refused_and_untouched(tmp_path, capsys, cfg, contents, flags):
    """C2: a non-empty --out that is not ours (no manifest, or one not written by search) is
    refused with or without --force, and with --resume; nothing in it changes."""
    out = tmp_path / "mine"
    make_tree(out, contents)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", out, "--quiet", *flags)
    assert_refusal(status, err, forms(out))
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.parametrize("flags", FLAGS.values(), ids=FLAGS.keys())
def test_c2_symlink_to_foreign_folder_is_refused(tmp_path, capsys, cfg, flags):
    """C2: --out LINK, a symlink to a folder of the user's: refused; link and target intact."""
    target = tmp_path / "target"
    make_tree(target, {"thesis.tex": b"chapter 1\n"})
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", link, "--quiet", *flags)
    assert_refusal(status, err, forms(link) + forms(target))
    assert_untouched(before, snapshot(tmp_path))


def test_c2_own_run_is_refused_without_a_flag(tmp_path, capsys, cfg, finished_run):
    """C2: --out naming a finished run of ours, with neither flag: refused, results kept."""
    run = copy_of(finished_run, tmp_path / "run")
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", run, "--quiet")
    assert_refusal(status, err, forms(run))
    assert_untouched(before, snapshot(tmp_path), ours=("run",))


@pytest.mark.parametrize("spelling", ["dot", "absolute", "via-parent", "symlink"])
def test_c2_force_never_replaces_the_current_folder(tmp_path, capsys, cfg, finished_run,
                                                    monkeypatch, spelling):
    """C2: `cd RUN && search run C --out . --force` is refused even though RUN is ours, however
    the current folder is spelled."""
    run = copy_of(finished_run, tmp_path / "run")
    (tmp_path / "alias").symlink_to(run, target_is_directory=True)
    out = {"dot": ".", "absolute": str(run), "via-parent": "../run",
           "symlink": str(tmp_path / "alias")}[spelling]
    monkeypatch.chdir(run)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", out, "--quiet", "--force")
    assert_refusal(status, err, forms(out) + forms(run))
    assert_untouched(before, snapshot(tmp_path), ours=("run",))


@pytest.mark.parametrize("spelling", ["dotdot", "absolute"])
def test_c2_force_never_replaces_an_ancestor_of_the_current_folder(
        tmp_path, capsys, cfg, plotted_run, monkeypatch, spelling):
    """C2: from RUN/plots, `search run C --out .. --force` is refused: RUN holds the current
    folder, ours or not."""
    run = copy_of(plotted_run, tmp_path / "run")
    monkeypatch.chdir(run / "plots")
    out = {"dotdot": "..", "absolute": str(run)}[spelling]
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", out, "--quiet", "--force")
    assert_refusal(status, err, forms(out) + forms(run))
    assert_untouched(before, snapshot(tmp_path), ours=("run",))


def test_c2_batch_force_never_replaces_an_ancestor(batch_copy, capsys, monkeypatch, tmp_path):
    """C2: from BATCH/group/seed-1, `search batch E --out ../.. --force` is refused."""
    monkeypatch.chdir(batch_copy.seed_one)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", batch_copy.experiment, "--out", "../..", "--quiet",
                         "--no-plots", "--force")
    assert_refusal(status, err, ("..",) + forms(batch_copy.out))
    assert_untouched(before, snapshot(tmp_path), ours=("batch",))


@pytest.mark.parametrize("command", ["run", "batch"])
def test_c2_force_never_replaces_the_home_folder(tmp_path, capsys, cfg, monkeypatch, command):
    """C2: even when the home folder is a run (or batch) folder of ours, --force on it is
    refused."""
    home = tmp_path / "home"
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(tmp_path)
    if command == "run":
        args = ["run", cfg.tiny, "--out", home, "--quiet"]
    else:
        experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1])
        args = ["batch", experiment, "--out", home, "--quiet", "--no-plots"]
    status, _, err = cli(capsys, *args)
    assert status == 0, err
    assert is_ours(home)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, *args, "--force")
    assert_refusal(status, err, forms(home) + ("~",))
    assert_untouched(before, snapshot(tmp_path), ours=("home",))


def test_c2_out_is_resolved_before_it_is_judged(tmp_path, capsys, cfg, finished_run):
    """C2: --out RUN/x/.. (x missing) is RUN, a finished run: refused without a flag; no x made,
    the results unchanged."""
    run = copy_of(finished_run, tmp_path / "run")
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", f"{run}/x/..", "--quiet")
    assert_refusal(status, err, forms(run))
    assert not (run / "x").exists()
    assert_untouched(before, snapshot(tmp_path), ours=("run",))


def test_c2_force_replaces_a_run_of_ours(tmp_path, capsys, cfg, finished_run):
    """C2: --force on a clean run folder of ours replaces it with the new run."""
    run = copy_of(finished_run, tmp_path / "run")
    old = manifest(run)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", run, "--quiet", "--force",
                         "--seed", "2")
    assert status == 0, err
    new = manifest(run)
    assert is_ours(run) and new["run_id"] != old["run_id"]
    assert strict_json((run / "best.json").read_text())["seed"] == 2


def _plots_link(run: Path, outside: Path) -> None:
    """plots/ replaced by a symlink to a folder of the user's (a project name, not its folder)."""
    make_tree(outside.parent / "figures", {"mine.png": b"\x89PNG user's\n"})
    (run / "plots").symlink_to(outside.parent / "figures", target_is_directory=True)


USER_ADDITIONS = {
    "notes.txt": lambda run, outside: (run / "notes.txt").write_text("my notes\n"),
    "data": lambda run, outside: make_tree(run, {"data/keep.csv": b"x\n1\n"}),
    ".hidden": lambda run, outside: (run / ".hidden").write_text("secret\n"),
    "link": lambda run, outside: (run / "link").symlink_to(outside),
    "plots": _plots_link,
}


@pytest.mark.parametrize("name", USER_ADDITIONS)
def test_c2_force_refuses_a_run_holding_user_files(tmp_path, capsys, cfg, finished_run, name):
    """C2: --force on a run of ours that also holds something the user put there: refused,
    naming it; nothing deleted (nor what a symlink in it points to)."""
    run = copy_of(finished_run, tmp_path / "run")
    outside = tmp_path / "outside.txt"
    outside.write_text("keep\n")
    USER_ADDITIONS[name](run, outside)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", run, "--quiet", "--force")
    assert_refusal(status, err, name)
    assert_untouched(before, snapshot(tmp_path))


def test_c2_force_refuses_a_user_file_inside_plots(tmp_path, capsys, cfg, plotted_run):
    """C2: a figure of the user's put into a run's own plots/ folder is still a file the project
    did not make: --force is refused, naming it, and nothing is deleted."""
    run = copy_of(plotted_run, tmp_path / "run")
    (run / "plots" / "my_figure.png").write_bytes(b"\x89PNG the user's own\n")
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", run, "--quiet", "--force")
    assert_refusal(status, err, "my_figure.png")
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.parametrize("state", ["missing", "empty"])
def test_c2_resume_into_a_missing_or_empty_folder_starts_afresh(tmp_path, capsys, cfg, state):
    """C2: --resume into a folder that does not exist, or is empty, runs from the start."""
    out = tmp_path / "new"
    if state == "empty":
        out.mkdir()
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", out, "--quiet", "--resume")
    assert status == 0, err
    assert is_ours(out)
    assert data_rows(out / "convergence.csv") == 3  # the initial generation and 2 more
    assert strict_json((out / "best.json").read_text())["seed"] == 1


@pytest.mark.parametrize("kind", ["run", "table1", "batch"])
def test_c2_folders_we_make_carry_our_manifest(tmp_path, capsys, cfg, finished_run, our_batch,
                                               kind):
    """C2: run, Table 1 and batch folders (and a batch's runs) have manifest.json with
    "tool": "search" and a run_id."""
    if kind == "run":
        folders = [finished_run]
    elif kind == "table1":
        out = tmp_path / "t1"
        status, _, err = cli(capsys, "run", TABLE1, "--out", out, "--quiet", "--no-plots")
        assert status == 0, err
        folders = [out]
    else:
        folders = [our_batch] + run_folders(our_batch)
        assert len(folders) == 3
    for folder in folders:
        assert is_ours(folder), folder
    ids = [manifest(folder)["run_id"] for folder in folders]
    assert len(set(ids)) == len(ids), "run_ids are distinct"


@pytest.mark.parametrize("flags", FLAGS.values(), ids=FLAGS.keys())
def test_c2_batch_into_a_foreign_folder_is_refused(tmp_path, capsys, cfg, flags):
    """C2: `search batch E --out B` with B the user's folder: refused, whatever the flag."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1])
    out = tmp_path / "b"
    make_tree(out, {"notes.txt": b"mine\n", "manifest.json": b'{"name": "my-web-app"}\n'})
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", experiment, "--out", out, "--quiet", "--no-plots",
                         *flags)
    assert_refusal(status, err, forms(out))
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.parametrize("flags", [("--force",), ("--resume",)], ids=["force", "resume"])
def test_c2_batch_refuses_a_foreign_run_folder_inside(batch_copy, capsys, tmp_path, flags):
    """C2: our batch whose group/seed-1 is a folder of the user's (a foreign manifest and a
    file): --force and --resume are refused; nothing changes."""
    shutil.rmtree(batch_copy.seed_one)
    make_tree(batch_copy.seed_one, {"manifest.json": b'{"name": "my-web-app"}\n',
                                    "data.txt": b"precious\n"})
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", batch_copy.experiment, "--out", batch_copy.out,
                         "--quiet", "--no-plots", *flags)
    assert_refusal(status, err, forms(batch_copy.seed_one) + ("seed-1",))
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.parametrize("where", ["top/notes.txt", "top/README.md", "run/notes.txt"])
def test_c2_batch_force_refuses_user_files_inside(batch_copy, capsys, tmp_path, where):
    """C2: --force on our batch holding a user's file (at its top, or in a run folder):
    refused, naming the file; nothing deleted."""
    folder, name = where.split("/")
    target = (batch_copy.out if folder == "top" else batch_copy.seed_one) / name
    target.write_text("the user's own\n")
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", batch_copy.experiment, "--out", batch_copy.out,
                         "--quiet", "--no-plots", "--force")
    assert_refusal(status, err, name)
    assert_untouched(before, snapshot(tmp_path))


def test_c2_batch_force_replaces_a_batch_of_ours(batch_copy, capsys):
    """C2: --force on a clean batch of ours runs it again from scratch."""
    old = {manifest(f)["run_id"] for f in run_folders(batch_copy.out)}
    status, _, err = cli(capsys, "batch", batch_copy.experiment, "--out", batch_copy.out,
                         "--quiet", "--no-plots", "--force")
    assert status == 0, err
    new = {manifest(f)["run_id"] for f in run_folders(batch_copy.out)}
    assert len(new) == 2 and not new & old
    assert len(csv_rows(batch_copy.out / "summary.csv")) == 1


REPRODUCE_FOREIGN = {
    "readme": {"README.md": b"# my project\n"},
    "seed-folder": {"algorithms/paper_ga_multisegment/seed-1/notes.txt": b"mine\n"},
    "table1-folder": {"table1/mine.txt": b"mine\n"},
}


@pytest.mark.parametrize("contents", REPRODUCE_FOREIGN.values(), ids=REPRODUCE_FOREIGN.keys())
def test_c2_reproduce_force_refuses_foreign_contents(tmp_path, capsys, cfg, monkeypatch,
                                                     contents):
    """C2: `search reproduce --out R --force` where R's README.md, table1/ or a group/seed-N
    folder is the user's: refused, untouched. (The curated experiment is swapped for a tiny
    one, so that a wrong answer costs seconds, not minutes.)"""
    import search.runs.reproduce
    tiny = write_experiment(tmp_path / "cfg" / "exp.yaml", ["tiny.yaml"], [1])
    monkeypatch.setattr(search.runs.reproduce, "EXPERIMENT", tiny, raising=False)
    out = tmp_path / "paper"
    make_tree(out, contents)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "reproduce", "--out", out, "--force", "--quiet", "--jobs", "1")
    assert_refusal(status, err, forms(out))
    assert_untouched(before, snapshot(tmp_path))


# ------------------------------------------------------------------ C3: one writer per folder

def test_c3_a_held_folder_is_refused_and_freed_by_kill_9(tmp_path, capsys, cfg):
    """C3: while a run holds DIR, a second run into DIR (plain, --resume, --force) is refused
    naming the holder's pid; after kill -9 of the holder, --resume completes, and afterwards
    the folder is free for another process."""
    out = tmp_path / "run"
    holder = start("run", cfg.long, "--out", out, "--quiet", cwd=tmp_path)
    try:
        wait_until(lambda: (out / "manifest.json").exists(), holder, "the holder's manifest")
        holder.send_signal(signal.SIGSTOP)  # it keeps the folder, writes nothing, cannot finish
        for flags in FLAGS.values():
            status, _, err = cli(capsys, "run", cfg.long, "--out", out, "--quiet", *flags)
            assert_refusal(status, err, str(holder.pid))
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=60)
    finally:
        end_session(holder)
    status, _, err = cli(capsys, "run", cfg.long, "--out", out, "--quiet", "--resume")
    assert status == 0, err
    assert is_ours(out) and (out / "best.json").exists()
    again = subprocess.run(search_command("run", cfg.long, "--out", out, "--quiet", "--resume"),
                           cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr


def test_c3_kill_9_of_a_parallel_batch_leaves_no_writer(tmp_path, cfg):
    """C3: after kill -9 of `search batch --jobs 2`, nothing writes into the batch folder: two
    snapshots (with mtimes and sizes) 3 s and 8 s after the kill are equal."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/batchlong.yaml"], [1, 2])
    out = tmp_path / "batch"
    batch = start("batch", experiment, "--out", out, "--jobs", "2", "--quiet", "--no-plots",
                  cwd=tmp_path)
    try:
        wait_until(lambda: sum(data_rows(p) >= 2 for p in out.glob("*/seed-*/convergence.csv"))
                   == 2, batch, "both runs under way")
        os.kill(batch.pid, signal.SIGKILL)
        batch.wait(timeout=60)
        time.sleep(3)
        first = snapshot(out, stats=True)
        time.sleep(5)
        second = snapshot(out, stats=True)
    finally:
        end_session(batch)
    changed = sorted(p for p in set(first) | set(second) if first.get(p) != second.get(p))
    assert not changed, f"still written after the kill: {changed[:10]}"
