"""Fixtures and helpers shared by the test files.

Most of them serve the adversarial tests of what `search` promises about the user's files, locks,
failures, checkpoints, interrupts and errors (issue 9: test_overwrite_protection.py,
test_checkpoint_safety.py, test_signals.py, test_bad_input.py, test_batch_safety.py). The CLI
runs in-process (``search.cli.main``) where it can, and as a subprocess only for signals, locks,
kill -9 and inputs that could exhaust memory (those get an address-space limit and a timeout, as
guards against a hang rather than a speed requirement).
"""
from __future__ import annotations

import array
import csv
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from search.cli import main
from search.results.files import READ_LIMITS, DamagedFileError, csv_rows as csv_reader
from search.results.trajectory_csv import HISTORY_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / "configs" / "paper_table1.yaml"
PREFIX = "search: error: "
MEMORY_LIMIT = 2 << 30      # bytes of address space for subprocesses fed absurd inputs
HANG_GUARD = 120            # s: a subprocess still running by then is stuck, not slow

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]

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
    # Generations of a few ms, 300 of them: a signal sent once 2 are logged lands seconds before
    # the end. Checkpoints every 7 generations: an interrupt between two must still save the
    # state of the last finished generation.
    "signals": (
        "name: sig\n" + INLINE_ROBOT + "seed: 4\n"
        "task: {start_deg: [-60, 100, -20], end_deg: [75, 60, 20], duration: 20.0, steps: 400}\n"
        "family: {name: multisegment, via_points: 3, via_bounds: [-1.0, 2.0],"
        " blend_bounds: [0.5, 10.0]}\n"
        "algorithm: {name: ga, population: 8, generations: 300, elites: 1, checkpoint_every: 7, "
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


def run_folders(batch: Path) -> list[Path]:
    """The run folders of a batch: every folder below it holding a manifest.json."""
    return sorted(p.parent for p in batch.rglob("manifest.json") if p.parent != batch)


def copy_of(source: Path, target: Path) -> Path:
    shutil.copytree(source, target, symlinks=True)
    return target


def search_command(*args) -> list[str]:
    return [sys.executable, "-m", "search", *map(str, args)]


def run_cli(*args, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``search ARGS`` as a subprocess run from ``cwd``, its output captured as text."""
    return subprocess.run(search_command(*args), cwd=cwd, capture_output=True, text=True,
                          timeout=300)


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


def read_history_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV written by ``search.results.trajectory_csv.history_csv_text`` read back into arrays
    (``t`` (S,), the rest (S, J)), within the read limit of a run's ``history_*.csv``.

    Raises:
        DamagedFileError: not such a CSV, or over the limit.
    """
    rows = csv_reader(path, READ_LIMITS["history_*.csv"])
    header = next(rows, [])
    values = array.array("d")   # (S + 1) x (1 + 5 J) doubles, not as many float objects
    for row in rows:
        if len(row) != len(header):
            raise DamagedFileError(f"{path}: damaged (rows do not match the header)")
        try:
            values.extend([float(v) for v in row])
        except ValueError as error:
            raise DamagedFileError(f"{path}: damaged ({error})") from None
    values = np.frombuffer(values, dtype=float).reshape(-1, len(header))
    out = {"t": values[:, 0]}
    for key, stem, unit in HISTORY_COLUMNS:
        columns = [i for i, name in enumerate(header) if name.startswith(stem)
                   and name.endswith(f"[{unit}]")]
        out[key] = values[:, columns]
    return out


# ----------------------------------------------------------------------------------- fixtures

@pytest.fixture
def cfg(tmp_path) -> SimpleNamespace:
    return write_configs(tmp_path / "cfg")


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory) -> Path:
    """A finished run of ``tiny``, made by the CLI (copy it before changing anything)."""
    base = tmp_path_factory.mktemp("finished")
    configs = write_configs(base / "cfg")
    out = base / "run"
    assert main(["run", str(configs.tiny), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def plotted_run(tmp_path_factory, finished_run) -> Path:
    """The finished run with its figures drawn by ``search plot`` (so it has plots/)."""
    out = copy_of(finished_run, tmp_path_factory.mktemp("plotted") / "run")
    assert main(["plot", str(out), "--no-animation"]) == 0
    assert (out / "plots").is_dir()
    return out


@pytest.fixture(scope="session")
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


@pytest.fixture(scope="session")
def our_batch(tmp_path_factory) -> Path:
    """A finished batch of ``tiny`` with seeds 1 and 2 (experiment ``exp.yaml``)."""
    base = tmp_path_factory.mktemp("batch")
    write_configs(base / "cfg")
    experiment = write_experiment(base / "exp.yaml", ["cfg/tiny.yaml"], [1, 2])
    out = base / "batch"
    assert main(["batch", str(experiment), "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium, headless, driven by playwright (skips without either)."""
    if not CHROMIUM.exists():
        pytest.skip(f"Debian's chromium is not at {CHROMIUM} (apt-get install -y chromium)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (pip install -e '.[test]')")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield browser
        browser.close()
