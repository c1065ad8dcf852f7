"""Adversarial tests of what `search` promises about the user's files, locks, failures,
checkpoints, interrupts and errors (issue 9).

Each test's docstring names the contract bullet it guards, C1..C8:

C1 a refusal: exit 2, one ``search: error:`` line naming the path (or file and key), nothing
   outside the run folder changed, nothing created for an invalid or too large config;
C2 ownership: only a folder whose manifest.json says ``"tool": "search"`` with a ``run_id`` is
   ours; ``--force`` and ``--resume`` never touch anything else, nor the current folder, its
   ancestors or the home folder;
C3 one writer per folder (an OS lock, freed by kill -9); no orphan writers after kill -9 of a
   parallel batch;
C4 a run failing in a batch is recorded, the rest finish, exit 1, ``--resume`` retries it;
C5 checkpoints are plain JSON, never unpickled; a bad checkpoint.json is a one-line error;
C6 SIGINT, SIGTERM, SIGHUP: exit 130, a checkpoint, and ``--resume`` ends as if never stopped;
C7 every error is one line with exit 2 (odd paths, corrupt files, absurd sizes and values);
C8 a Table 1 config in a batch never runs a GA; batch folder names never collide and stay
   within 255 bytes.

The CLI runs in-process (``search.cli.main``) where it can, and as a subprocess only for
signals, locks, kill -9 and inputs that could exhaust memory (those get an address-space limit
and a timeout, as guards against a hang rather than a speed requirement).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import pickle
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from search.cli import main

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / "configs" / "paper_table1.yaml"
PREFIX = "search: error: "
MEMORY_LIMIT = 2 << 30      # bytes of address space for subprocesses fed absurd inputs
HANG_GUARD = 60             # s: a subprocess still running by then is stuck, not slow

INLINE_ROBOT = "robot: {masses: [0.1, 0.1, 0.05], lengths: [0.08, 0.07, 0.03], name: paper}\n"
HV_REFERENCE = "hypervolume_reference: [1.25e-4, 4.5e-4]"

# Small configs, written into every test's own folder. ``tiny`` and ``random`` finish in well
# under a second; ``long`` (3-4 s) is stopped by signals and kill -9 well before its end.
CONFIG_TEXTS = {
    "tiny": (
        "name: tiny\n" + INLINE_ROBOT + "seed: 1\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 400}\n"
        "family: {name: multisegment, via_points: 2, via_bounds: [-1.0, 2.0],"
        " blend_bounds: [0.5, 10.0]}\n"
        "algorithm: {name: ga, population: 8, generations: 2, elites: 1, checkpoint_every: 1, "
        + HV_REFERENCE + "}\nplots: false\n"),
    "random": (
        "name: tinyrandom\n" + INLINE_ROBOT + "seed: 1\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 400}\n"
        "family: {name: bilinear, via_bounds: [0.0, 1.0], blend_duration: 0.64}\n"
        "algorithm: {name: random, evaluations: 16, batch_size: 8, " + HV_REFERENCE + "}\n"
        "plots: false\n"),
    "long": (
        "name: long\n" + INLINE_ROBOT + "seed: 3\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 2000}\n"
        "family: {name: multisegment, via_points: 3, via_bounds: [-1.0, 2.0],"
        " blend_bounds: [0.1, 10.0]}\n"
        "algorithm: {name: ga, population: 100, generations: 100, elites: 2, checkpoint_every: 1, "
        + HV_REFERENCE + "}\nplots: false\n"),
    # As long, but checkpoints every 7 generations: an interrupt between two must still save
    # the state of the last finished generation.
    "signals": (
        "name: sig\n" + INLINE_ROBOT + "seed: 4\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 2000}\n"
        "family: {name: multisegment, via_points: 3, via_bounds: [-1.0, 2.0],"
        " blend_bounds: [0.1, 10.0]}\n"
        "algorithm: {name: ga, population: 100, generations: 100, elites: 2, checkpoint_every: 7, "
        + HV_REFERENCE + "}\nplots: false\n"),
    # Runs of tens of seconds: a worker left alive after kill -9 would still be writing.
    "batchlong": (
        "name: blong\n" + INLINE_ROBOT + "seed: 1\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 2000}\n"
        "family: {name: multisegment, via_points: 3, via_bounds: [-1.0, 2.0],"
        " blend_bounds: [0.1, 10.0]}\n"
        "algorithm: {name: ga, population: 100, generations: 600, elites: 2, "
        + HV_REFERENCE + "}\nplots: false\n"),
}
HUGE_MASSES = "name: heavy\nmasses: [1.0e+300, 1.0e+300, 1.0e+300]\nlengths: [0.08, 0.07, 0.03]\n"
HUGE_LENGTHS = "name: vast\nmasses: [0.1, 0.1, 0.05]\nlengths: [1.0e+200, 1.0e+200, 1.0e+200]\n"


# ------------------------------------------------------------------------------------ helpers

def write_configs(folder: Path) -> SimpleNamespace:
    """The configs of CONFIG_TEXTS as files in ``folder``; attributes are their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for key, text in CONFIG_TEXTS.items():
        paths[key] = folder / f"{key}.yaml"
        paths[key].write_text(text)
    return SimpleNamespace(**paths)


def write_experiment(path: Path, configs: list[str], seeds: list[int],
                     overrides: dict | None = None) -> Path:
    """An experiment YAML; ``configs`` relative to its folder (or absolute)."""
    data: dict = {"configs": configs, "seeds": seeds}
    if overrides:
        data["overrides"] = overrides
    path.write_text(yaml.safe_dump(data, allow_unicode=True, sort_keys=False), encoding="utf-8")
    return path


def make_tree(root: Path, files: dict[str, bytes]) -> None:
    """Files (relative path -> bytes) under ``root``."""
    for relative, data in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def snapshot(root: Path, stats: bool = False) -> dict[str, tuple]:
    """Everything under ``root``: relative path -> ("dir",) | ("file", bytes) | ("link", target),
    plus (mtime_ns, size) when ``stats``. Symbolic links are recorded, never followed."""
    root = Path(root)
    tree: dict[str, tuple] = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder, name)
            info = os.lstat(path)
            if stat.S_ISLNK(info.st_mode):
                entry: tuple = ("link", os.readlink(path))
            elif stat.S_ISDIR(info.st_mode):
                entry = ("dir",)
            else:
                entry = ("file", path.read_bytes())
            if stats:
                entry += (info.st_mtime_ns, info.st_size)
            tree[path.relative_to(root).as_posix()] = entry
    return tree


def assert_untouched(before: dict, after: dict, ours: tuple[str, ...] = ()) -> None:
    """Outside the folders ``ours`` (relative paths of our own run folders), nothing was added,
    removed or changed; inside them nothing was removed or changed (new files are allowed)."""
    def inside(path: str) -> bool:
        return any(path == p or path.startswith(p + "/") for p in ours)

    problems = []
    for path in sorted(set(before) | set(after)):
        old, new = before.get(path), after.get(path)
        if old == new:
            continue
        if inside(path) and new is not None and old is None:
            continue
        what = "created" if old is None else "removed" if new is None else "changed"
        problems.append(f"{path} {what}")
    assert not problems, "files touched: " + ", ".join(problems[:10])


def forms(path: Path | str) -> tuple[str, ...]:
    """The ways a message may name a path: as given, absolute, resolved."""
    return (str(path), os.path.abspath(path), os.path.realpath(path))


def cli(capsys, *args) -> tuple[int, str, str]:
    """``search ARGS`` in this process: (exit status, stdout, stderr). An exception escaping
    ``main`` is a traceback the user would see: it fails the test as it is."""
    capsys.readouterr()
    try:
        status = main([str(a) for a in args])
    except SystemExit as stop:
        status = stop.code if isinstance(stop.code, int) else 1
    out, err = capsys.readouterr()
    return status, out, err


def assert_refusal(status: int, err: str, *names) -> str:
    """Exit 2 and exactly one ``search: error:`` line that contains, for every item of ``names``
    (a string, or a tuple of alternatives), one of its strings. Returns the line."""
    assert status == 2, f"exit status {status}, stderr: {err!r}"
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {err!r}"
    line = lines[0]
    assert line.startswith(PREFIX), line
    for name in names:
        options = name if isinstance(name, tuple) else (name,)
        assert any(str(o) in line for o in options), f"{line!r} names none of {options}"
    return line


def strict_json(text: str):
    """json.loads that refuses NaN and Infinity, which are not JSON."""
    def refuse(constant: str):
        raise ValueError(f"not JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def manifest(folder: Path) -> dict:
    return strict_json((folder / "manifest.json").read_text())


def is_ours(folder: Path) -> bool:
    data = manifest(folder)
    return isinstance(data, dict) and data.get("tool") == "search" and bool(data.get("run_id"))


def csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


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


def run_folders(batch: Path) -> list[Path]:
    """The run folders of a batch: every folder below it holding a manifest.json."""
    return sorted(p.parent for p in batch.rglob("manifest.json") if p.parent != batch)


def copy_of(source: Path, target: Path) -> Path:
    shutil.copytree(source, target, symlinks=True)
    return target


def search_command(*args) -> list[str]:
    return [sys.executable, "-m", "search", *map(str, args)]


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_limited(*args, cwd: Path) -> subprocess.CompletedProcess:
    """``search ARGS`` as a subprocess with a bounded address space and a hang guard."""
    try:
        return subprocess.run(search_command(*args), cwd=cwd, capture_output=True, text=True,
                              timeout=HANG_GUARD, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired:
        pytest.fail(f"search {' '.join(map(str, args))} still running after {HANG_GUARD} s")


def start(*args, cwd: Path, log: Path | None = None) -> subprocess.Popen:
    """``search ARGS`` in the background, in a session of its own (so that its workers can be
    ended with it), stderr to ``log``."""
    stderr = open(log, "w") if log is not None else subprocess.DEVNULL
    try:
        return subprocess.Popen(search_command(*args), cwd=cwd, stdout=subprocess.DEVNULL,
                                stderr=stderr, start_new_session=True)
    finally:
        if log is not None:
            stderr.close()


def end_session(process: subprocess.Popen) -> None:
    """SIGKILL to the process group this test started (the process and any worker of it)."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait(timeout=60)


def wait_until(condition, process: subprocess.Popen, what: str, timeout: float = 120) -> None:
    """Poll ``condition`` until true; fail if the process ends first or it takes too long."""
    deadline = time.monotonic() + timeout
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"the process ended (exit {process.returncode}) before {what}")
        if time.monotonic() > deadline:
            pytest.fail(f"no {what} after {timeout} s")
        time.sleep(0.01)


def data_rows(path: Path) -> int:
    """Rows below the header of a CSV written atomically (0 while it does not exist)."""
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def rows_without_time(path: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv_rows(path)]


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


# ----------------------------------------------------------------------------------- fixtures

@pytest.fixture
def cfg(tmp_path) -> SimpleNamespace:
    return write_configs(tmp_path / "cfg")


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished run of ``tiny``, made by the CLI (copy it before changing anything)."""
    base = tmp_path_factory.mktemp("finished")
    configs = write_configs(base / "cfg")
    out = base / "run"
    assert main(["run", str(configs.tiny), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def plotted_run(tmp_path_factory, finished_run) -> Path:
    """The finished run with its figures drawn by ``search plot`` (so it has plots/)."""
    out = copy_of(finished_run, tmp_path_factory.mktemp("plotted") / "run")
    assert main(["plot", str(out), "--no-animation"]) == 0
    assert (out / "plots").is_dir()
    return out


@pytest.fixture(scope="module")
def unfinished_run(tmp_path_factory) -> Path:
    """A run of ``long`` killed with SIGKILL right after its first checkpoint.json."""
    base = tmp_path_factory.mktemp("unfinished")
    configs = write_configs(base / "cfg")
    out = base / "run"
    process = start("run", configs.long, "--out", out, "--quiet", cwd=base)
    try:
        wait_until(lambda: (out / "checkpoint.json").exists(), process, "checkpoint.json")
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=60)
    finally:
        end_session(process)
    assert not (out / "best.json").exists(), "killed before the end, as intended"
    return out


@pytest.fixture(scope="module")
def our_batch(tmp_path_factory) -> Path:
    """A finished batch of ``tiny`` with seeds 1 and 2 (experiment ``exp.yaml``)."""
    base = tmp_path_factory.mktemp("batch")
    write_configs(base / "cfg")
    experiment = write_experiment(base / "exp.yaml", ["cfg/tiny.yaml"], [1, 2])
    out = base / "batch"
    assert main(["batch", str(experiment), "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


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


@pytest.fixture
def batch_copy(tmp_path, our_batch, cfg) -> SimpleNamespace:
    """A copy of ``our_batch`` in tmp_path with the experiment that made it."""
    experiment = write_experiment(tmp_path / "exp.yaml", ["cfg/tiny.yaml"], [1, 2])
    out = copy_of(our_batch, tmp_path / "batch")
    seed_one = sorted(out.glob("*/seed-1"))
    assert len(seed_one) == 1, seed_one
    return SimpleNamespace(experiment=experiment, out=out, seed_one=seed_one[0])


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
    if not other.exists():
        pytest.skip("a finished run keeps no checkpoint.json to borrow")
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


# ------------------------------------------------------------------------ C6: interrupts

@pytest.fixture(scope="module")
def signals_reference(tmp_path_factory) -> Path:
    """The ``signals`` config run without interruption."""
    base = tmp_path_factory.mktemp("signals_reference")
    configs = write_configs(base / "cfg")
    out = base / "run"
    assert main(["run", str(configs.signals), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_c6_interrupt_checkpoints_and_resume_matches(tmp_path, capsys, cfg, signals_reference,
                                                     signum):
    """C6: a signal mid-run: exit 130, one stderr line saying how to resume (--resume), a
    checkpoint.json; --resume then ends with the pareto.csv, best.json and convergence.csv
    (wall time aside) of the uninterrupted run."""
    out, log = tmp_path / "run", tmp_path / "stderr.txt"
    process = start("run", cfg.signals, "--out", out, "--quiet", cwd=tmp_path, log=log)
    try:
        wait_until(lambda: data_rows(out / "convergence.csv") >= 2, process, "2 generations")
        process.send_signal(signum)
        process.wait(timeout=120)
    finally:
        end_session(process)
    err = log.read_text()
    assert process.returncode == 130, f"exit status {process.returncode}: {err!r}"
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and "--resume" in lines[0], err
    assert isinstance(json.loads((out / "checkpoint.json").read_text()), dict)
    assert not list(out.glob("*.pkl"))
    assert not (out / "best.json").exists(), "interrupted before the end, as intended"

    status, _, err = cli(capsys, "run", cfg.signals, "--out", out, "--quiet", "--resume")
    assert status == 0, err
    for name in ("pareto.csv", "best.json"):
        assert (out / name).read_bytes() == (signals_reference / name).read_bytes(), name
    assert rows_without_time(out / "convergence.csv") == rows_without_time(
        signals_reference / "convergence.csv")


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
