"""Every refusal is one line: exit 2, one ``search: error:`` line naming the path (or file and
key), nothing outside the run folder changed, nothing created for an invalid or too large config
(C1); odd paths, corrupt files, absurd sizes and values are refused that way or give clean
results (C7). Contract bullets of issue 9; helpers in conftest.py.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from types import SimpleNamespace

import pytest

from conftest import (TABLE1, CONFIG_TEXTS, write_configs, write_experiment, make_tree, snapshot,
                      assert_untouched, forms, cli, assert_refusal, strict_json, copy_of,
                      run_limited)


HUGE_MASSES = "name: heavy\nmasses: [1.0e+300, 1.0e+300, 1.0e+300]\nlengths: [0.08, 0.07, 0.03]\n"
HUGE_LENGTHS = "name: vast\nmasses: [0.1, 0.1, 0.05]\nlengths: [1.0e+200, 1.0e+200, 1.0e+200]\n"


# ------------------------------------------------------------------------------------ helpers

def numbers_of(path: Path) -> list[float]:
    """Every cell of a CSV that reads as a number (inf and nan included)."""
    values = []
    for row in csv.reader(io.StringIO(path.read_text())):
        for cell in row:
            try:
                values.append(float(cell))
            except ValueError:
                pass
    return values


def assert_clean_results(out: Path, all_finite: bool) -> None:
    """Every JSON result in ``out`` is strict JSON; no CSV holds a NaN; fronts, trajectories and
    tables are finite (and every CSV when ``all_finite``). checkpoint.json is internal state read
    back only by search (NSGA-II's crowding distances are infinite at the front's ends): it need
    only be JSON as Python reads it."""
    for path in out.rglob("*.json"):
        if path.name == "checkpoint.json":
            json.loads(path.read_text())
            continue
        try:
            strict_json(path.read_text())
        except ValueError as error:
            raise AssertionError(f"{path.relative_to(out)}: {error}") from None
    for path in out.rglob("*.csv"):
        values = numbers_of(path)
        assert not any(math.isnan(v) for v in values), f"NaN in {path}"
        if all_finite or path.name in ("pareto.csv", "best_trajectory.csv", "table1.csv"):
            assert all(math.isfinite(v) for v in values), f"non-finite value in {path}"


def write_trajectory(path: Path, t: list[float], q: list[list[float]]) -> Path:
    lines = ["t,theta1,theta2,theta3"] + [",".join(repr(float(v)) for v in (ti, *qi))
                                          for ti, qi in zip(t, q)]
    path.write_text("\n".join(lines) + "\n")
    return path


def smooth_trajectory(path: Path) -> Path:
    """201 samples of 0.01 s of a gentle motion, a valid input for ``search evaluate``."""
    t = [0.01 * k for k in range(201)]
    q = [[math.sin(x), 1.0 + 0.5 * math.cos(x), -0.3 * x] for x in t]
    return write_trajectory(path, t, q)


# ------------------------------------------------------------------------ C1: refusals

INVALID = ("--set", "algorithm.generations=abc")


@pytest.mark.parametrize("extra", [(), ("--force",), ("--resume",)],
                         ids=["plain", "force", "resume"])
def test_c1_invalid_config_creates_no_run_folder(tmp_path, capsys, cfg, extra):
    """C1: an invalid override is refused naming the config and the key; no --out created."""
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--out", tmp_path / "new", "--quiet",
                         *INVALID, *extra)
    assert_refusal(status, err, forms(cfg.tiny), "algorithm.generations")
    assert not (tmp_path / "new").exists()
    assert_untouched(before, snapshot(tmp_path))


def test_c1_invalid_config_creates_no_default_folder(tmp_path, capsys, cfg, monkeypatch):
    """C1: without --out, an invalid config creates no results/ folder in the current one."""
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", cfg.tiny, "--quiet", *INVALID)
    assert_refusal(status, err, "algorithm.generations")
    assert_untouched(before, snapshot(tmp_path))


def test_c1_invalid_experiment_creates_no_batch_folder(tmp_path, capsys, cfg):
    """C1: an experiment naming a missing config is refused naming it; no batch folder."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/missing.yaml"], [1])
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "batch", experiment, "--out", tmp_path / "b", "--quiet")
    assert_refusal(status, err, forms(experiment))
    assert_untouched(before, snapshot(tmp_path))


NEWLINE_NAMES = {
    "out": lambda tmp, cfg: ["run", cfg.tiny, "--out", _foreign(tmp / "new\nline"), "--quiet"],
    "config": lambda tmp, cfg: ["run", _invalid_config(tmp / "new\nline.yaml"), "--out",
                                tmp / "run", "--quiet"],
    "trajectory": lambda tmp, cfg: ["evaluate", _bad_csv(tmp / "new\nline.csv")],
}


def _foreign(folder: Path) -> Path:
    make_tree(folder, {"thesis.tex": b"mine\n"})
    return folder


def _invalid_config(path: Path) -> Path:
    path.write_text(CONFIG_TEXTS["tiny"].replace("generations: 2", "generations: many"))
    return path


def _bad_csv(path: Path) -> Path:
    path.write_text("t,theta1,theta2,theta3\n0,0,0,0\n1,x,0,0\n2,0,0,0\n")
    return path


@pytest.mark.parametrize("make_args", NEWLINE_NAMES.values(), ids=NEWLINE_NAMES.keys())
def test_c1_a_newline_in_a_name_keeps_the_error_on_one_line(tmp_path, capsys, cfg, make_args):
    """C1: a path holding a newline (a foreign --out, an invalid config, a bad trajectory) is
    still refused on exactly one line, which names it (however escaped)."""
    args = make_args(tmp_path, cfg)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, *args)
    line = assert_refusal(status, err, "new")
    assert "line" in line.split("new", 1)[1], line
    assert_untouched(before, snapshot(tmp_path))


# ------------------------------------------------------------------ C7: one-line errors

@pytest.mark.parametrize("command", ["run", "run-below", "batch"])
def test_c7_out_that_is_a_file(tmp_path, capsys, cfg, command):
    """C7: --out that is a regular file (or below one): exit 2 naming it; the file intact."""
    target = tmp_path / "results.txt"
    target.write_text("not a folder\n")
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1])
    args = {"run": ["run", cfg.tiny, "--out", target],
            "run-below": ["run", cfg.tiny, "--out", target / "sub"],
            "batch": ["batch", experiment, "--out", target, "--no-plots"]}[command]
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, *args, "--quiet")
    assert_refusal(status, err, forms(target))
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file permissions")
def test_c7_read_only_parent(tmp_path, capsys, cfg):
    """C7: --out inside a read-only folder: exit 2 naming the path."""
    parent = tmp_path / "locked"
    parent.mkdir()
    parent.chmod(0o555)
    try:
        before = snapshot(tmp_path)
        status, _, err = cli(capsys, "run", cfg.tiny, "--out", parent / "run", "--quiet")
        assert_refusal(status, err, forms(parent))
        assert_untouched(before, snapshot(tmp_path))
    finally:
        parent.chmod(0o755)


LONG_NAME = "x" * 300


@pytest.mark.parametrize("case", ["out", "out-parent", "batch-out", "config-name"])
def test_c7_name_too_long(tmp_path, capsys, cfg, monkeypatch, case):
    """C7: a 300-character path component (--out, a parent of --out, a batch --out, or a run
    name that becomes the default folder): exit 2, one line; nothing created."""
    monkeypatch.chdir(tmp_path)
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1])
    args = {"out": ["run", cfg.tiny, "--out", tmp_path / LONG_NAME],
            "out-parent": ["run", cfg.tiny, "--out", tmp_path / LONG_NAME / "run"],
            "batch-out": ["batch", experiment, "--out", tmp_path / LONG_NAME, "--no-plots"],
            "config-name": ["run", cfg.tiny, "--set", f"name={LONG_NAME}"]}[case]
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, *args, "--quiet")
    assert_refusal(status, err, (LONG_NAME, ": name:"))
    assert_untouched(before, snapshot(tmp_path))


@pytest.mark.parametrize("content", [b"", b"\x00\xff{ not: [valid"], ids=["empty", "garbage"])
@pytest.mark.parametrize("name", ["manifest.json", "config.yaml"])
@pytest.mark.parametrize("state", ["finished", "unfinished"])
def test_c7_corrupt_run_files_on_resume(tmp_path, capsys, request, state, name, content):
    """C7: our run's manifest.json or config.yaml empty or corrupt, on --resume: exit 2, one
    line naming it (a manifest.json that cannot be read may be reported as the folder)."""
    source = request.getfixturevalue(f"{state}_run")
    run = copy_of(source, tmp_path / "run")
    configs = write_configs(tmp_path / "cfg")
    (run / name).write_bytes(content)
    config = configs.tiny if state == "finished" else configs.long
    status, _, err = cli(capsys, "run", config, "--out", run, "--quiet", "--resume")
    assert_refusal(status, err, forms(run) if name == "manifest.json" else name)


CORRUPT_PLOT_INPUTS = {
    "pareto-text": ("pareto.csv", b"work,peak_torque,g0\nnot-a-number,1,2\n"),
    "pareto-binary": ("pareto.csv", b"\x00\xff\xfe\x80garbage" * 16),
    "best-truncated": ("best.json", b'{"total_work": '),
    "best-wrong-shape": ("best.json", b"[1, 2, 3]\n"),
    "convergence-text": ("convergence.csv", b"evaluations,best_work\nabc,def\n"),
    "convergence-empty": ("convergence.csv", b""),
}


@pytest.mark.parametrize("name, content", CORRUPT_PLOT_INPUTS.values(),
                         ids=CORRUPT_PLOT_INPUTS.keys())
def test_c7_plot_with_a_corrupt_file(tmp_path, capsys, plotted_run, name, content):
    """C7: `search plot DIR` with a corrupt pareto.csv, best.json or convergence.csv: exit 2,
    one line naming the file."""
    run = copy_of(plotted_run, tmp_path / "run")
    (run / name).write_bytes(content)
    status, _, err = cli(capsys, "plot", run, "--no-animation")
    assert_refusal(status, err, name)


HUGE_SIZES = {
    "ga-population": (("--set", "algorithm.population=1000000000"), "algorithm.population"),
    # Whole `algorithm` mappings: keys of the tiny GA config (elites) do not apply to others.
    "nsga2-population": (("--set", "algorithm={name: nsga2, population: 1000000000}"),
                         "algorithm.population"),
    "via-points": (("--set", "family.via_points=1000000"), "family.via_points"),
    # Beyond the two sizes the brief names: a random search's batch is a population too.
    "random-batch": (("--set", "algorithm={name: random, evaluations: 1000000000, "
                      "batch_size: 1000000000}"),
                     ("algorithm.batch_size", "algorithm.evaluations")),
}


@pytest.mark.parametrize("overrides, key", HUGE_SIZES.values(), ids=HUGE_SIZES.keys())
def test_c7_absurd_sizes_are_refused_before_allocating(tmp_path, cfg, overrides, key):
    """C7: a population of 1e9 or 1e6 via points: exit 2 naming the key, no folder; refused
    before allocating (the process gets 2 GB of address space and a hang guard)."""
    out = tmp_path / "run"
    before = snapshot(tmp_path)
    result = run_limited("run", cfg.tiny, "--out", out, "--quiet", *overrides, cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, key)
    assert_untouched(before, snapshot(tmp_path))


ENDLESS_INPUTS = {
    "evaluate": lambda tmp, cfg: ["evaluate", "/dev/zero"],
    "evaluate-robot": lambda tmp, cfg: ["evaluate", smooth_trajectory(tmp / "q.csv"), "--robot",
                                        "/dev/zero"],
    "run-config": lambda tmp, cfg: ["run", "/dev/zero", "--out", tmp / "run", "--quiet"],
    "batch-experiment": lambda tmp, cfg: ["batch", "/dev/zero", "--out", tmp / "b", "--quiet"],
}


@pytest.mark.parametrize("make_args", ENDLESS_INPUTS.values(), ids=ENDLESS_INPUTS.keys())
def test_c7_dev_zero_as_an_input_file(tmp_path, cfg, make_args):
    """C7: /dev/zero as a trajectory, robot, config or experiment file: exit 2 naming it,
    without reading it to the end of memory; nothing created."""
    args = make_args(tmp_path, cfg)
    before = snapshot(tmp_path)
    result = run_limited(*args, cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, "/dev/zero")
    assert_untouched(before, snapshot(tmp_path))


def _alias_bomb(path: Path) -> Path:
    """9 levels of 9 aliases: 9^9 = 387 million leaves if anything walks it as a tree."""
    lines = ['a0: &a0 ["x","x","x","x","x","x","x","x","x"]']
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    path.write_text(CONFIG_TEXTS["tiny"] + "\n".join(lines) + "\n")
    return path


def _deep_yaml(path: Path) -> Path:
    path.write_text(CONFIG_TEXTS["tiny"].replace("name: tiny", "name: " + "[" * 100_000
                                                 + "]" * 100_000))
    return path


@pytest.mark.parametrize("make", [_alias_bomb, _deep_yaml], ids=["alias-bomb", "deep-nesting"])
def test_c7_hostile_yaml_config(tmp_path, make):
    """C7: a config that is an alias bomb, or nested 100,000 deep: exit 2, one line naming the
    file; nothing created (a subprocess, with a memory limit and a hang guard)."""
    config = make(tmp_path / "hostile.yaml")
    before = snapshot(tmp_path)
    result = run_limited("run", config, "--out", tmp_path / "run", "--quiet", cwd=tmp_path)
    assert_refusal(result.returncode, result.stderr, forms(config))
    assert_untouched(before, snapshot(tmp_path))


FOLDER_INPUTS = {
    "run-config": lambda tmp, cfg, folder: ["run", folder, "--out", tmp / "run", "--quiet"],
    "batch-experiment": lambda tmp, cfg, folder: ["batch", folder, "--out", tmp / "b",
                                                  "--quiet"],
    "evaluate": lambda tmp, cfg, folder: ["evaluate", folder],
    "evaluate-robot": lambda tmp, cfg, folder: ["evaluate", smooth_trajectory(tmp / "q.csv"),
                                                "--robot", folder],
    "robot-override": lambda tmp, cfg, folder: ["run", cfg.tiny, "--out", tmp / "run", "--set",
                                                f"robot={folder}", "--quiet"],
}


@pytest.mark.parametrize("make_args", FOLDER_INPUTS.values(), ids=FOLDER_INPUTS.keys())
def test_c7_folder_as_an_input_file(tmp_path, capsys, cfg, make_args):
    """C7: a folder where a config, experiment, robot or trajectory file is expected: exit 2
    naming it; nothing created."""
    folder = tmp_path / "a_folder"
    folder.mkdir()
    args = make_args(tmp_path, cfg, folder)
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, *args)
    assert_refusal(status, err, forms(folder))
    assert_untouched(before, snapshot(tmp_path))


def _run_with_robot(text: str, config: str, *extra: str):
    def make(tmp: Path, cfg: SimpleNamespace) -> tuple[list, Path | None]:
        robot = tmp / "robot.yaml"
        robot.write_text(text)
        source = TABLE1 if config == "table1" else getattr(cfg, config)
        out = tmp / "run"
        return ["run", source, "--out", out, "--quiet", "--no-plots", "--set",
                f"robot={robot}", *extra], out
    return make


def _evaluate_with_robot(text: str):
    def make(tmp: Path, cfg: SimpleNamespace) -> tuple[list, Path | None]:
        robot = tmp / "robot.yaml"
        robot.write_text(text)
        return ["evaluate", smooth_trajectory(tmp / "q.csv"), "--robot", robot], None
    return make


EXTREME_ROBOTS = {
    "ga-masses": _run_with_robot(HUGE_MASSES, "tiny"),
    "ga-lengths-default-reference": _run_with_robot(
        HUGE_LENGTHS, "tiny", "--set", "algorithm.hypervolume_reference=null"),
    "random-masses": _run_with_robot(HUGE_MASSES, "random"),
    "nsga2-masses": _run_with_robot(HUGE_MASSES, "tiny", "--set", "algorithm.name=nsga2"),
    "table1-masses": _run_with_robot(HUGE_MASSES, "table1"),
    "evaluate-masses": _evaluate_with_robot(HUGE_MASSES),
    "evaluate-lengths": _evaluate_with_robot(HUGE_LENGTHS),
}


@pytest.mark.parametrize("make", EXTREME_ROBOTS.values(), ids=EXTREME_ROBOTS.keys())
def test_c7_extreme_robot_values(tmp_path, capsys, cfg, make):
    """C7: masses of 1e300 kg or links of 1e200 m: exit 2 (one line), or a clean result:
    strict JSON, no NaN in any CSV, finite fronts, trajectories and tables; never a
    traceback."""
    args, out = make(tmp_path, cfg)
    status, stdout, err = cli(capsys, *args)
    if status == 2:
        assert_refusal(status, err)
        return
    assert status == 0, err
    if out is None:
        report = strict_json(stdout)
        assert all(math.isfinite(v) for v in report.values() if isinstance(v, float))
    else:
        assert_clean_results(out, all_finite=False)


STILL = ("--set", "task.end_deg=[-60, 100, -20]")
START_IS_END = {
    "ga": ("tiny", STILL),
    "ga-default-reference": ("tiny", STILL + ("--set", "algorithm.hypervolume_reference=null")),
    "random": ("random", STILL),
    "nsga2": ("tiny", STILL + ("--set", "algorithm.name=nsga2")),
    "table1": ("table1", STILL + ("--no-plots",)),
}


@pytest.mark.parametrize("config, overrides", START_IS_END.values(), ids=START_IS_END.keys())
def test_c7_start_equals_end(tmp_path, capsys, cfg, config, overrides):
    """C7: start == end postures: refused at load (exit 2, naming a task key) or completed with
    finite results everywhere; never a traceback or NaN."""
    source = TABLE1 if config == "table1" else getattr(cfg, config)
    out = tmp_path / "run"
    status, _, err = cli(capsys, "run", source, "--out", out, "--quiet", *overrides)
    if status == 2:
        assert_refusal(status, err, "task.")
        assert not out.exists()
        return
    assert status == 0, err
    assert_clean_results(out, all_finite=True)


# Every blend is scaled down with the duration (within [10 T / N, T / 2]), so that what is left
# to refuse is the time step itself.
DT_UNDERFLOW = {
    "ga": ("tiny", ("--set", "task.duration=1.0e-310",
                    "--set", "family.blend_bounds=[3.0e-312, 5.0e-311]",
                    "--set", "table1.blend_duration=1.0e-311")),
    "as-written": ("tiny", ("--set", "task.duration=1e-310")),
    "table1": ("table1", ("--set", "task.duration=1.0e-310",
                          "--set", "family.blend_duration=1.0e-311",
                          "--set", "table1.blend_duration=1.0e-311", "--no-plots")),
}


@pytest.mark.parametrize("config, overrides", DT_UNDERFLOW.values(), ids=DT_UNDERFLOW.keys())
def test_c7_duration_whose_time_step_underflows(tmp_path, capsys, cfg, config, overrides):
    """C7: task.duration = 1e-310 s (dt a subnormal number; blends scaled to stay valid):
    exit 2 naming the task key; no folder."""
    source = TABLE1 if config == "table1" else getattr(cfg, config)
    out = tmp_path / "run"
    before = snapshot(tmp_path)
    status, _, err = cli(capsys, "run", source, "--out", out, "--quiet", *overrides)
    assert_refusal(status, err, "task.")
    assert_untouched(before, snapshot(tmp_path))


EXTREME_TRAJECTORIES = {
    "huge-times": ([-1.7e308, 0.0, 1.7e308], [[0, 0, 0], [0.1, 0.1, 0.1], [0.2, 0.2, 0.2]]),
    "subnormal-step": ([0.0, 5e-324, 1e-323], [[0, 0, 0], [1, 1, 1], [0, 0, 0]]),
    "huge-angles": ([0.0, 1.0, 2.0], [[1.7e308] * 3, [-1.7e308] * 3, [1.7e308] * 3]),
    "tiny-step": ([0.0, 1e-300, 2e-300], [[0, 0, 0], [1, 1, 1], [2, 2, 2]]),
}


@pytest.mark.parametrize("t, q", EXTREME_TRAJECTORIES.values(), ids=EXTREME_TRAJECTORIES.keys())
def test_c7_evaluate_prints_strict_json_or_refuses(tmp_path, capsys, t, q):
    """C7: `search evaluate` of extreme but finite CSVs: strict JSON (no NaN or Infinity) with
    finite numbers, or exit 2 with one line naming the file."""
    path = write_trajectory(tmp_path / "q.csv", t, q)
    status, out, err = cli(capsys, "evaluate", path)
    if status == 2:
        assert_refusal(status, err, forms(path))
        return
    assert status == 0, err
    report = strict_json(out)
    assert all(math.isfinite(v) for v in report.values() if isinstance(v, (int, float)))
