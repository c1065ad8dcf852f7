"""Issue 18, third pass: outputs never replace a user's file, bad arguments are one line, every
results file read back has a limit, report.md shows hostile names as text, and
`search reproduce --resume` (items 1, 7, 9, 11 and 12).

The CLI runs in-process (``search.cli.main``) where it can; inputs that could exhaust memory run
as a subprocess with a bounded address space and a hang guard (a guard, not a speed test).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from search import cli
from search.results import files as results
from search.runs.batch import write_summary
from search.figures.report import write_report

from conftest import ROOT, assert_refusal, cli as cli_run, run_limited, snapshot as tree

#: The read limits of search.results.files.READ_LIMITS these tests hold the code to: bytes and rows.
BYTE_LIMITS = {"pareto.csv": 128 << 20, "convergence.csv": 64 << 20, "best.json": 16 << 20,
               "manifest.json": 4 << 20, "config.yaml": 1 << 20, "checkpoint.json": 256 << 20,
               "summary.md": 16 << 20, "best_trajectory.csv": 256 << 20}
ROW_LIMITS = {"pareto.csv": 20_000, "convergence.csv": 200_000, "history_*.csv": 2_000_001,
              "best_trajectory.csv": 2_000_001}
TINY = ["--set", "task.steps=400", "--set", "family.blend_bounds=[0.5, 10.0]",
        "--set", "algorithm.population=8", "--set", "algorithm.generations=2"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A finished tiny NSGA-II run, without figures."""
    out = tmp_path_factory.mktemp("third_pass") / "run"
    assert cli.main(["run", str(ROOT / "configs/paper_nsga2.yaml"), "--out", str(out),
                     "--quiet", "--no-plots", *TINY]) == 0
    return out


@pytest.fixture()
def trajectory(tmp_path) -> Path:
    """A smooth 3-joint trajectory CSV of 201 samples over 2 s."""
    t = np.linspace(0.0, 2.0, 201).tolist()
    path = tmp_path / "traj.csv"
    rows = "".join(f"{a!r},{float(np.sin(a))!r},{float(np.cos(a))!r},{a / 2!r}\n" for a in t)
    path.write_text("t,theta1,theta2,theta3\n" + rows)
    return path


# ------------------------------------------------------------------ item 1: evaluate outputs

def test_evaluate_plot_without_suffix_checks_the_file_it_writes(tmp_path, trajectory, capsys):
    """`--plot mine` writes mine.png: an existing mine.png (or a symlink named so, to a user's
    file) is refused and kept; a free name is written as NAME.png, and nothing else."""
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"my picture")
    status, _, err = cli_run(capsys, "evaluate", trajectory, "--plot", tmp_path / "mine")
    assert_refusal(status, err, "mine.png", "exists")
    assert mine.read_bytes() == b"my picture"
    (tmp_path / "link.png").symlink_to(mine)
    status, _, err = cli_run(capsys, "evaluate", trajectory, "--plot", tmp_path / "link")
    assert_refusal(status, err, "link.png", "exists")
    assert mine.read_bytes() == b"my picture" and (tmp_path / "link.png").is_symlink()
    (tmp_path / "dangling.png").symlink_to(tmp_path / "nowhere.png")
    status, _, err = cli_run(capsys, "evaluate", trajectory, "--plot", tmp_path / "dangling")
    assert_refusal(status, err, "dangling.png")
    assert not (tmp_path / "nowhere.png").exists()
    before = set(os.listdir(tmp_path))
    status, out, err = cli_run(capsys, "evaluate", trajectory, "--plot", tmp_path / "fresh")
    assert status == 0, err
    assert json.loads(out)["samples"] == 201
    assert set(os.listdir(tmp_path)) - before == {"fresh.png"}
    assert (tmp_path / "fresh.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("history, plot", [("x.png", "x.png"), ("x.png", "x"),
                                           ("real/x.png", "link/x.png")],
                         ids=["same-name", "same-after-suffix", "through-a-symlink"])
def test_evaluate_history_and_plot_naming_one_file_are_refused(tmp_path, trajectory, capsys,
                                                               history, plot):
    """`--history X --plot X` (also when X is only the same once .png is added, or through a
    symlinked folder) is refused before anything is written."""
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    before = tree(tmp_path)
    status, _, err = cli_run(capsys, "evaluate", trajectory, "--history", tmp_path / history,
                             "--plot", tmp_path / plot)
    assert_refusal(status, err, "--history", "--plot")
    assert tree(tmp_path) == before


def test_an_output_that_appears_meanwhile_is_never_replaced(tmp_path):
    """The output is linked into place, never renamed over: a file that appears between the
    check and the write is kept, and the error names it."""
    target = tmp_path / "h.csv"

    def write(folder: Path) -> Path:
        target.write_text("the user's, made meanwhile\n")
        (folder / "made.csv").write_text("ours\n")
        return folder / "made.csv"

    with pytest.raises(cli.InputError, match="h.csv: exists already"):
        cli._create(target, write)
    assert target.read_text() == "the user's, made meanwhile\n"
    assert sorted(os.listdir(tmp_path)) == ["h.csv"]          # no scratch folder left


# ------------------------------------------------------------------ item 9: one-line errors

@pytest.mark.parametrize("name", ["out.txt", "out.csv", "out.jpeg"])
def test_evaluate_plot_of_an_unknown_format_is_one_line(tmp_path, trajectory, capsys, name):
    """`--plot out.txt`: exit 2, one line naming the suffix and the formats allowed; nothing
    written."""
    before = tree(tmp_path)
    status, _, err = cli_run(capsys, "evaluate", trajectory, "--plot", tmp_path / name)
    line = assert_refusal(status, err, Path(name).suffix, ".png", ".svg", ".pdf")
    assert "--plot" in line
    assert tree(tmp_path) == before


@pytest.mark.parametrize("name", ["", "sub/", ".", "missing/x.png"])
def test_evaluate_outputs_that_are_no_new_file_are_one_line(tmp_path, trajectory, capsys,
                                                            monkeypatch, name):
    """An empty name, a folder, or a file in a missing folder, for --plot or --history."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    for option in ("--plot", "--history"):
        before = tree(tmp_path)
        status, _, err = cli_run(capsys, "evaluate", trajectory, option, name)
        assert_refusal(status, err, option)
        assert tree(tmp_path) == before


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("address", ["nonsense://::::", "", "  ", "tcp://", "tcp://[::1",
                                     "tcp://127.0.0.1:99999", "http://127.0.0.1:8786",
                                     "inproc://x", "closed-port"])
def test_batch_with_a_malformed_or_unreachable_scheduler_is_one_line(tmp_path, capsys,
                                                                     address):
    """`--backend dask --scheduler ADDRESS` that is malformed or where nothing listens: exit
    2, one line naming --scheduler; no batch folder made."""
    pytest.importorskip("distributed")
    if address == "closed-port":
        address = f"tcp://127.0.0.1:{_closed_port()}"
    out = tmp_path / "batch"
    status, _, err = cli_run(capsys, "batch", ROOT / "experiments/smoke.yaml", "--out", out,
                             "--backend", "dask", "--scheduler", address, "--quiet")
    assert_refusal(status, err, "--scheduler")
    assert not out.exists()


def test_batch_with_a_scheduler_that_never_answers_is_one_line(tmp_path, capsys,
                                                               monkeypatch):
    """Something listens at the address but never speaks Dask: refused once the (here
    shortened) connect time is up, instead of Dask's client waiting for ever."""
    pytest.importorskip("distributed")
    import search.runs.backends
    monkeypatch.setattr(search.runs.backends, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        status, _, err = cli_run(capsys, "batch", ROOT / "experiments/smoke.yaml", "--out",
                                 tmp_path / "batch", "--backend", "dask", "--scheduler",
                                 address, "--quiet")
    assert_refusal(status, err, "--scheduler", address, "Dask scheduler")
    assert not (tmp_path / "batch").exists()


def test_batch_starts_no_more_workers_than_runs(tmp_path, capsys, monkeypatch):
    """`search batch --jobs 100000` of 2 runs asks joblib for 2 worker processes, not 100000."""
    import joblib
    asked = []
    real = joblib.Parallel

    def recording(n_jobs=None, **kwargs):
        asked.append(n_jobs)
        return real(n_jobs=1, **kwargs)

    monkeypatch.setattr(joblib, "Parallel", recording)
    experiment = tmp_path / "two.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs/paper_random_bilinear.yaml")], "seeds": [1, 2],
        "overrides": {"plots": [False], "algorithm.evaluations": [20], "task.steps": [400]}}))
    status, _, err = cli_run(capsys, "batch", experiment, "--out", tmp_path / "b", "--quiet",
                             "--no-plots", "--jobs", "100000")
    assert status == 0, err
    assert asked == [2]


# ------------------------------------------------------------------ item 7: read limits

def _copy(run: Path, where: Path) -> Path:
    shutil.copytree(run, where, symlinks=True)
    (where / ".lock").unlink(missing_ok=True)
    return where


def test_plot_of_a_front_of_a_million_rows_is_refused(tmp_path, tiny_run):
    """`search plot` of a run whose pareto.csv holds 10^6 well-formed rows (about 50 MB):
    exit 2, one line naming pareto.csv and the row limit, within a bounded address space."""
    run = _copy(tiny_run, tmp_path / "run")
    header = (run / "pareto.csv").read_text().splitlines()[0]
    row = ",".join(["4.1e-05", "4.4e-05"] + ["0.5"] * (header.count(",") - 1)) + "\n"
    (run / "pareto.csv").write_text(header + "\n" + row * 1_000_000)
    result = run_limited("plot", run, "--no-animation", "--quiet", cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, "pareto.csv", "20000 rows")


def test_convergence_csv_has_a_row_limit(tmp_path, tiny_run, capsys):
    """convergence.csv of one row more than its limit is refused naming file and limit; the
    limit is the code's."""
    run = _copy(tiny_run, tmp_path / "run")
    lines = (run / "convergence.csv").read_text().splitlines()
    rows = ROW_LIMITS["convergence.csv"] + 1
    (run / "convergence.csv").write_text(lines[0] + "\n" + (lines[-1] + "\n") * rows)
    status, _, err = cli_run(capsys, "plot", run, "--no-animation", "--quiet")
    assert_refusal(status, err, "convergence.csv", f"{rows - 1} rows")
    assert {name: results.READ_LIMITS[name].rows for name in ROW_LIMITS} == ROW_LIMITS


def test_plot_of_a_curated_copy_says_what_it_is_and_how_to_make_the_rest(tmp_path, tiny_run,
                                                                         capsys):
    """A folder whose pareto.csv holds the objectives only (as the committed results/ur5_front):
    one line naming pareto.csv, that it is a curated copy, and the command that re-makes it."""
    run = _copy(tiny_run, tmp_path / "run")
    lines = (run / "pareto.csv").read_text().splitlines()
    (run / "pareto.csv").write_text("".join(",".join(line.split(",")[:2]) + "\n"
                                            for line in lines))
    status, _, err = cli_run(capsys, "plot", run, "--no-animation", "--quiet")
    assert_refusal(status, err, "pareto.csv", "curated copy", f"run {run / 'config.yaml'}")


def test_plot_of_a_moved_folder_whose_urdf_is_gone_names_the_config_key(tmp_path, capsys):
    """A saved config naming its URDF relative to the folder, read after the folder moved:
    one line naming config.yaml, robot.urdf and the missing file (not "damaged")."""
    pytest.importorskip("pinocchio")
    run = _copy(ROOT / "results" / "ur5_front", tmp_path / "deep" / "ur5_front")
    status, _, err = cli_run(capsys, "plot", run, "--no-animation", "--quiet")
    line = assert_refusal(status, err, "config.yaml", "robot.urdf", "no such file", "moved")
    assert "damaged" not in line


def _sparse(path: Path, size: int) -> None:
    """``path`` replaced by a file of ``size`` bytes that takes no room on disk."""
    path.unlink(missing_ok=True)
    with open(path, "wb") as stream:
        stream.truncate(size)


@pytest.mark.parametrize("name", ["pareto.csv", "convergence.csv", "best.json", "config.yaml"])
def test_plot_refuses_a_results_file_over_its_byte_limit(tmp_path, tiny_run, capsys, name):
    """A run file one byte over its real (default) limit: refused before it is read, in one
    line naming it (a sparse file: no time or disk spent)."""
    run = _copy(tiny_run, tmp_path / "run")
    _sparse(run / name, BYTE_LIMITS[name] + 1)
    status, _, err = cli_run(capsys, "plot", run, "--no-animation", "--quiet")
    assert_refusal(status, err, name, "more than the")
    assert results.read_limit(run / name).bytes == BYTE_LIMITS[name]


def test_a_manifest_over_its_byte_limit_is_refused(tmp_path):
    """manifest.json over its limit: read_json (what the run model reads it with) refuses it
    naming the limit; read_manifest takes the folder for not ours."""
    folder = tmp_path / "run"
    folder.mkdir()
    _sparse(folder / "manifest.json", BYTE_LIMITS["manifest.json"] + 1)
    with pytest.raises(results.DamagedFileError, match="manifest.json: .*more than the 4 MiB"):
        results.read_json(folder / "manifest.json")
    assert results.read_manifest(folder) is None


def test_resume_refuses_a_checkpoint_over_its_byte_limit(tmp_path, tiny_run, capsys):
    """checkpoint.json one byte over its limit: `search run --resume` refuses it in one line
    naming it and the limit."""
    run = _copy(tiny_run, tmp_path / "run")
    manifest = json.loads((run / "manifest.json").read_text())
    manifest.update(status="interrupted", completed=False)
    (run / "manifest.json").write_text(json.dumps(manifest))
    _sparse(run / "checkpoint.json", BYTE_LIMITS["checkpoint.json"] + 1)
    status, _, err = cli_run(capsys, "run", ROOT / "configs/paper_nsga2.yaml", "--out", run,
                             "--quiet", "--no-plots", "--resume", *TINY)
    assert_refusal(status, err, "checkpoint.json", "256 MiB")


def test_plot_of_a_batch_refuses_a_summary_over_its_limit(tmp_path, tiny_batch, capsys):
    """summary.md of a batch over its limit: refused naming it."""
    batch = _copy(tiny_batch, tmp_path / "batch")
    _sparse(batch / "summary.md", BYTE_LIMITS["summary.md"] + 1)
    status, _, err = cli_run(capsys, "plot", batch, "--no-animation", "--quiet")
    assert_refusal(status, err, "summary.md", "16 MiB")


def test_a_batch_of_too_many_front_points_in_all_is_refused(tmp_path, tiny_batch, tiny_run):
    """Each run's pareto.csv within its limit, but the batch's fronts over 200 000 points in
    all (11 runs of 20 000): refused naming the batch and the limit."""
    batch = _copy(tiny_batch, tmp_path / "batch")
    header = (tiny_run / "pareto.csv").read_text().splitlines()[0]
    row = ",".join(["4.1e-05", "4.4e-05"] + ["0.5"] * (header.count(",") - 1)) + "\n"
    group = batch / "paper_nsga2"
    for seed in range(3, 14):
        shutil.copytree(group / "seed-1", group / f"seed-{seed}")
    for run in group.iterdir():
        (run / "pareto.csv").write_text(header + "\n" + row * ROW_LIMITS["pareto.csv"])
    result = run_limited("plot", batch, "--no-animation", "--quiet", cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, "batch", "200000 points")


def test_evaluate_refuses_a_trajectory_over_its_limits(tmp_path, capsys):
    """A trajectory CSV of more samples than the limit (well-formed, 2 * 10^6 + 1 rows), or of
    more bytes (sparse): exit 2 naming the file and the limit, read a row at a time."""
    rows = ROW_LIMITS["best_trajectory.csv"]
    path = tmp_path / "long.csv"
    with open(path, "w") as stream:
        stream.write("t,theta1,theta2,theta3\n")
        stream.writelines(f"{k},0,0,0\n" for k in range(rows + 1))
    result = run_limited("evaluate", path, cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, "long.csv", f"{rows} rows")
    _sparse(path, BYTE_LIMITS["best_trajectory.csv"] + 1)
    status, _, err = cli_run(capsys, "evaluate", path)
    assert_refusal(status, err, "long.csv", "256 MiB")


def test_history_csv_reader_has_a_limit(tmp_path):
    """The row limit of a history_*.csv holds whatever the file's name (a well-formed file of
    one row more: about 32 MB), read as the tests read histories back."""
    from conftest import read_history_csv
    path = tmp_path / "mine.csv"
    header = "t [s]," + ",".join(f"{stem}{j} [{unit}]" for stem, unit in (
        ("theta", "rad"), ("omega", "rad/s"), ("alpha", "rad/s^2"), ("torque", "Nm"),
        ("power", "W")) for j in (1, 2, 3))
    path.write_text(header + "\n" + "0,0,0,0\n1,0,0,0\n2,0,0,0\n".replace(",0,0,0", ",0" * 15))
    assert read_history_csv(path)["q"].shape == (3, 3)
    rows = ROW_LIMITS["history_*.csv"]
    path.write_text(header + "\n" + ("0" + ",0" * 15 + "\n") * (rows + 1))
    with pytest.raises(results.DamagedFileError, match=f"mine.csv: more than {rows} rows"):
        read_history_csv(path)


def test_a_csv_line_longer_than_the_limit_is_refused(tmp_path):
    """One line of a hostile CSV (4 * 10^6 fields, 8 MiB) is refused before csv splits it."""
    path = tmp_path / "pareto.csv"
    path.write_text("work,peak_torque\n" + "0," * (4 << 20) + "\n")
    with pytest.raises(results.DamagedFileError, match="a line over"):
        results.read_csv(path)


# ------------------------------------------------------------------ item 11: report.md

HOSTILE_ROBOT = "<script>alert(1)</script>"
HOSTILE_NAME = "[click](javascript:alert(2)) ![x](x.png) <b>bold"     # no "/": a folder name
HOSTILE_GROUP = "<img src=x onerror=alert(3)>"


def _no_markup(text: str) -> None:
    """Nothing in ``text`` a Markdown viewer would run or fetch."""
    lowered = text.lower()
    for bad in ("<script", "<img", "<b>", "![x](", "[click]("):
        assert bad not in lowered, f"{bad!r} in the report"
    # an unescaped "](" is a link target; "\\](" is text
    assert not re.search(r"(?<!\\)\]\(javascript", lowered)


def test_report_shows_hostile_robot_and_run_names_as_text(tmp_path, tiny_run):
    """A robot named <script>alert(1)</script> and a run named with a link, an image and a tag:
    report.md holds none of them as markup, and both names still read as typed."""
    run = _copy(tiny_run, tmp_path / "run")
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["name"], config["robot"]["name"] = HOSTILE_NAME, HOSTILE_ROBOT
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    text = write_report(run).read_text()
    _no_markup(text)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "\\[click\\](javascript:alert(2)) !\\[x\\](x.png) &lt;b&gt;bold" in text


@pytest.fixture(scope="module")
def tiny_batch(tmp_path_factory) -> Path:
    """A tiny batch of 2 NSGA-II runs, without figures."""
    root = tmp_path_factory.mktemp("third_pass_batch")
    experiment = root / "tiny.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs/paper_nsga2.yaml")], "seeds": [1, 2],
        "overrides": {"plots": [False], "algorithm.population": [8],
                      "algorithm.generations": [2], "task.steps": [400],
                      "family.blend_bounds": [[0.5, 10.0]]}}))
    assert cli.main(["batch", str(experiment), "--out", str(root / "batch"), "--quiet",
                     "--no-plots"]) == 0
    return root / "batch"


def test_report_of_a_batch_shows_hostile_folder_names_and_summary_as_text(tmp_path,
                                                                          tiny_batch):
    """A batch whose group folder is named <img ...> and whose summary.md holds a script, an
    image and a link definition: report.md shows the name as text, links the run's report by a
    percent-encoded path, and embeds no markup."""
    batch = _copy(tiny_batch, tmp_path / "batch")
    (batch / "paper_nsga2").rename(batch / HOSTILE_GROUP)
    (batch / HOSTILE_GROUP / "seed-1" / "report.md").write_text("# a run\n")
    (batch / "summary.md").write_text("# Batch summary\n\n<script>alert(4)</script>\n"
                                      "![x](http://tracker.example/p.png) [click][1]\n\n"
                                      "[1]: javascript:alert(5)\n")
    text = write_report(batch).read_text()
    _no_markup(text)
    assert "]: javascript" not in text
    assert "&lt;img src=x onerror=alert(3)&gt;" in text
    assert "[report](%3Cimg%20src%3Dx%20onerror%3Dalert%283%29%3E/seed-1/report.md)" in text


def test_summary_md_shows_hostile_config_names_and_messages_as_text(tmp_path):
    """summary.md (which report.md embeds) writes config names, labels and failure messages
    as text."""
    out = tmp_path / "b"
    out.mkdir()
    summaries = [{"config": HOSTILE_ROBOT, "overrides": "x=<b>bold</b>", "seed": 1,
                  "out": str(out / "g" / "seed-1"), "status": "failed",
                  "message": "ValueError: ![x](http://tracker.example/p.png)"}]
    write_summary(out, summaries)
    text = (out / "summary.md").read_text()
    _no_markup(text)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text and "x=&lt;b&gt;bold" in text


def test_reports_of_plain_names_are_unchanged(tiny_run, tmp_path):
    """Plain names (as every shipped config has) keep their inline code: `paper_nsga2`."""
    run = _copy(tiny_run, tmp_path / "run")
    assert write_report(run).read_text().startswith("# Run `paper_nsga2`\n")


# ------------------------------------------------------------------ item 12: reproduce --resume

@pytest.fixture()
def tiny_reproduce(tmp_path, monkeypatch):
    """`search reproduce` on tiny configs (Table 1 and NSGA-II on 400 steps, a batch of one
    config and 2 seeds), without the batch figures."""
    import search.figures.draw
    import search.runs.reproduce
    configs = tmp_path / "cfg"
    configs.mkdir()
    robot = str(ROOT / "configs/robots/paper.yaml")
    table1 = yaml.safe_load((ROOT / "configs/paper_table1.yaml").read_text())
    table1.update(robot=robot, plots=False)
    table1["task"]["steps"] = 400
    nsga2 = yaml.safe_load((ROOT / "configs/paper_nsga2.yaml").read_text())
    nsga2.update(robot=robot, plots=False)
    nsga2["task"]["steps"] = 400
    nsga2["algorithm"].update(population=8, generations=2)
    for name, data in (("table1", table1), ("nsga2", nsga2)):
        (configs / f"{name}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    (configs / "exp.yaml").write_text(yaml.safe_dump(
        {"configs": [str(configs / "nsga2.yaml")], "seeds": [1, 2]}))
    monkeypatch.setattr(search.runs.reproduce, "TABLE1_CONFIG", configs / "table1.yaml")
    monkeypatch.setattr(search.runs.reproduce, "NSGA2_CONFIG", configs / "nsga2.yaml")
    monkeypatch.setattr(search.runs.reproduce, "EXPERIMENT", configs / "exp.yaml")
    monkeypatch.setattr(search.figures.draw, "draw", lambda *args, **kwargs: [])
    return tmp_path / "paper"


def _run_ids(out: Path) -> dict[str, str]:
    return {p.parent.relative_to(out).as_posix(): json.loads(p.read_text())["run_id"]
            for p in out.rglob("manifest.json")}


def test_reproduce_resume_keeps_finished_runs_and_finishes_the_rest(tiny_reproduce, capsys):
    """An unfinished reproduce (a batch run lost): without --resume it is refused with a hint
    that works; `search reproduce --resume` keeps every finished run (same run ids) and makes
    the missing one."""
    out = tiny_reproduce
    status, _, err = cli_run(capsys, "reproduce", "--out", out, "--quiet", "--jobs", "1")
    assert status == 0, err
    lost = out / "algorithms" / "nsga2" / "seed-2"
    shutil.rmtree(lost)
    kept = _run_ids(out)
    status, _, err = cli_run(capsys, "reproduce", "--out", out, "--quiet", "--jobs", "1")
    assert_refusal(status, err, "--resume")
    status, _, err = cli_run(capsys, "reproduce", "--out", out, "--quiet", "--jobs", "1",
                             "--resume")
    assert status == 0, err
    after = _run_ids(out)
    assert {k: after[k] for k in kept} == kept
    assert json.loads((lost / "manifest.json").read_text())["status"] == "completed"
    assert json.loads((out / "manifest.json").read_text())["status"] == "completed"


def test_reproduce_resume_and_force_together_are_refused(tiny_reproduce, capsys):
    status, _, err = cli_run(capsys, "reproduce", "--out", tiny_reproduce, "--quiet",
                             "--resume", "--force")
    assert_refusal(status, err, "--resume", "--force")
    assert not tiny_reproduce.exists()


# ------------------------------------------------------------------ search plot writes only ours

def test_plot_never_writes_into_a_folder_that_is_not_ours(tmp_path, tiny_run, capsys):
    """A folder with a run's files but no manifest of ours (the user's report.md beside):
    `search plot` refuses it and writes nothing."""
    folder = _copy(tiny_run, tmp_path / "theirs")
    (folder / "manifest.json").unlink()
    (folder / "report.md").write_text("my notes\n")
    before = tree(folder)
    status, _, err = cli_run(capsys, "plot", folder, "--no-animation", "--quiet")
    assert_refusal(status, err, "theirs", "manifest.json")
    assert tree(folder) == before


def test_plot_never_writes_through_a_symlinked_plots_folder(tmp_path, tiny_run, capsys):
    """plots/ a symlink to a user's folder holding pareto.png: refused, the user's file kept."""
    run = _copy(tiny_run, tmp_path / "run")
    pictures = tmp_path / "pictures"
    pictures.mkdir()
    (pictures / "pareto.png").write_bytes(b"my picture")
    (run / "plots").symlink_to(pictures)
    for extra in ([], ["--solution", "best_work"]):
        status, _, err = cli_run(capsys, "plot", run, "--no-animation", "--quiet", *extra)
        assert_refusal(status, err, "plots")
        assert os.listdir(pictures) == ["pareto.png"]
        assert (pictures / "pareto.png").read_bytes() == b"my picture"


def test_a_signal_to_a_one_worker_batch_stops_the_batch(tmp_path):
    """SIGINT to a --jobs 1 batch (whose runs run in its own process) checkpoints the run under
    way and stops the batch, exit 130: the next run never starts (it used to: only the run was
    interrupted and the batch went on to the next)."""
    import signal
    import time
    experiment = tmp_path / "long.yaml"
    experiment.write_text(yaml.safe_dump({
        "configs": [str(ROOT / "configs" / "paper_ga_multisegment.yaml")], "seeds": [1, 2],
        "overrides": {"algorithm.generations": [100000], "plots": [False],
                      # Generations of a few ms: the first run logs its first ones at once.
                      "task.steps": [400], "family.blend_bounds": [[0.5, 10.0]],
                      "algorithm.population": [8]}}))
    out = tmp_path / "batch"
    process = subprocess.Popen([sys.executable, "-m", "search", "batch", str(experiment),
                                "--out", str(out), "--quiet", "--no-plots"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        logs = list(out.glob("*/seed-1/convergence.csv"))
        if logs and len(logs[0].read_text().splitlines()) > 2:
            break
        time.sleep(0.2)
    else:
        process.kill()
        pytest.fail("the first run never started")
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail("the batch went on after SIGINT")
    assert process.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    assert not list(out.glob("*/seed-2/manifest.json")), "the batch went on to the next run"
    manifest = json.loads(next(out.glob("*/seed-1/manifest.json")).read_text())
    assert manifest["status"] == "interrupted"
