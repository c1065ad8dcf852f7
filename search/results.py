"""Result folders: ownership, one writer at a time, atomic writers, nothing lost or overwritten.

A folder is *ours* (a run, Table 1, batch or reproduce folder) only when its ``manifest.json``
is a JSON object written by this project: ``"tool": "search"``, a ``"run_id"`` and a ``"kind"``.
A bare ``manifest.json`` (web apps and browser extensions have one) does not make a folder ours.

Rules every command follows (see :class:`RunDirectory`):

* a folder that is not empty and not ours is never written into, with or without ``--force`` or
  ``--resume``;
* ``--force`` removes only files this project makes (:func:`clear_own`), and refuses when the
  folder holds anything else; it never applies to the current folder, its ancestors or the home
  folder; paths are resolved (``..``, symlinks) before any check;
* one process writes a folder at a time: an exclusive ``flock`` on ``.lock`` inside it, which the
  kernel frees when the holder dies, even by kill -9;
* every file read back is read within a limit of its kind (:data:`READ_LIMITS`: bytes, and
  rows of a CSV), checked before it is read (:func:`open_limited`).
"""
from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import fnmatch
import io
import json
import os
import platform
import re
import shutil
import stat
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import yaml

TOOL = "search"
MANIFEST = "manifest.json"
LOCK = ".lock"

#: What each kind of folder holds that this project wrote: file names, and folder names whose
#: content is ours too (``plots/`` of figures). Subfolders that are ours themselves (a batch's
#: ``group/seed-N`` runs, reproduce's ``table1/`` and ``algorithms/``) are checked on their own.
OWN_FILES = {
    "run": {"config.yaml", MANIFEST, LOCK, "convergence.csv", "pareto.csv", "best.json",
            "best_trajectory.csv", "checkpoint.json", "report.md", "report.html",
            "history_best_work.csv", "history_knee.csv", "history_lowest_peak.csv"},
    "table1": {"config.yaml", MANIFEST, LOCK, "table1.csv", "table1.md", "report.md",
               "report.html"},
    "batch": {MANIFEST, LOCK, "summary.csv", "summary.md", "runs.csv", "report.md",
              "report.html"},
    "reproduce": {MANIFEST, LOCK, "README.md"},
}
FIGURE_SUFFIXES = {".png", ".svg", ".pdf", ".gif"}
#: The figure files ``search.plots`` writes into a ``plots/`` folder, exactly the names of
#: ``search.plots.registry`` (``tests/test_rundir.py`` checks that both agree on every candidate
#: name); anything else there is the user's.
FIGURE_NAME = re.compile(
    r"(?:(?:convergence|pareto|compare_techniques|table1_bars|batch_convergence|batch_final|"
    r"batch_pareto|(?:history|stick)_(?:best_work|knee|lowest_peak|accel_decel|cos_var|linear|"
    r"bilinear))\.(?:png|svg|pdf)|motion_(?:best_work|knee|lowest_peak|accel_decel|cos_var|"
    r"linear|bilinear)\.gif)")
#: Longest file or folder name most file systems take, in bytes.
NAME_MAX = 255


class ResultsExistError(FileExistsError):
    """A results folder cannot be used as asked: taken, foreign, protected or locked."""


def _file_mode() -> int:
    """The mode ordinary files get here (0o666 less the umask): mkstemp's own is 0o600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


FILE_MODE = _file_mode()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and a rename, so a
    reader (or a crash, or a full disk) never sees a partial file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.chmod(temporary, FILE_MODE)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Text counterpart of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """CSV text; floats written with repr precision so files round-trip exactly."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in row])
    return buffer.getvalue()


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    atomic_write_text(path, csv_text(header, rows))


def append_csv_rows(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """Append rows to a CSV, writing the header first when the file is new or empty.

    Each call ends with a flush and fsync-free close: a crash loses at most the rows of this
    call, never earlier ones (the runner rewrites the file from its checkpoint on resume).
    """
    path = Path(path)
    new = not path.exists() or path.stat().st_size == 0
    text = csv_text(header, rows)
    if not new:
        text = text.split("\n", 1)[1]
    with open(path, "a", encoding="utf-8") as stream:
        stream.write(text)


class DamagedFileError(ValueError):
    """A results file that cannot be read back; the message names it."""


@dataclass(frozen=True)
class ReadLimit:
    """The most of one kind of file that is read back: ``bytes``, and for a CSV its data
    ``rows`` (None: no row limit)."""

    bytes: int
    rows: int | None = None


#: What is read back of each results file, by name (``fnmatch`` patterns), so that no file,
#: however large or hostile, is read until memory runs out. Generous for real runs: a front of
#: a long run has hundreds to thousands of points (the limit is 20 000; the figures and the
#: explorer rebuild a trajectory for each), a run has up to some 10^4 generations (200 000
#: rows), a checkpoint of a big population holds some MB (256 MiB), a time history one row a
#: sample of a grid of up to 2 * 10^6 steps.
READ_LIMITS = {
    MANIFEST: ReadLimit(4 << 20),
    "config.yaml": ReadLimit(1 << 20),         # search.config's own limit of a config file
    "best.json": ReadLimit(16 << 20),
    "checkpoint.json": ReadLimit(256 << 20),
    "pareto.csv": ReadLimit(128 << 20, 20_000),
    "convergence.csv": ReadLimit(64 << 20, 200_000),
    "history_*.csv": ReadLimit(1 << 30, 2_000_001),
    "best_trajectory.csv": ReadLimit(256 << 20, 2_000_001),
    "table1.csv": ReadLimit(1 << 20, 1_000),
    "summary.csv": ReadLimit(16 << 20, 100_000),
    "runs.csv": ReadLimit(16 << 20, 100_000),
}
#: Any other file read back (table1.md, summary.md, a CSV of another name).
DEFAULT_READ_LIMIT = ReadLimit(16 << 20, 100_000)
#: Longest line of a CSV read back, in characters (a row of a front of 12 000 genes is some
#: 300 kB): one line of a hostile file must not become 10^8 fields.
MAX_CSV_LINE = 4 << 20
#: Most values (rows x columns) of one CSV read back as text (some 100 bytes each held).
MAX_CSV_CELLS = 1 << 24


def read_limit(path: str | Path) -> ReadLimit:
    """The :data:`READ_LIMITS` entry of a file, by its name."""
    name = Path(path).name
    for pattern, limit in READ_LIMITS.items():
        if fnmatch.fnmatchcase(name, pattern):
            return limit
    return DEFAULT_READ_LIMIT


def _size_text(count: int) -> str:
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if count >= 1 << shift and count % (1 << shift) == 0:
            return f"{count >> shift} {unit}"
    return f"{count} bytes"


@contextlib.contextmanager
def open_limited(path: str | Path, limit: ReadLimit | None = None, *,
                 error: type[Exception] = DamagedFileError, follow_symlinks: bool = False):
    """A binary stream of a file to read back, after the checks every reader makes: a regular
    file (not a FIFO, device or folder; not a symlink unless ``follow_symlinks``) of at most
    ``limit.bytes`` (default: :func:`read_limit` of its name). Every results file is read
    through here.

    Raises:
        FileNotFoundError: when it is missing.
        error: (DamagedFileError unless told) naming the file and the limit it breaks.
    """
    path = Path(path)
    limit = limit or read_limit(path)
    flags = os.O_RDONLY | os.O_NONBLOCK | (0 if follow_symlinks else os.O_NOFOLLOW)
    try:
        stream = open(path, "rb", opener=lambda name, _: os.open(name, flags))
    except OSError as problem:
        if problem.errno == errno.ELOOP:    # O_NOFOLLOW: a symlink, which results files never are
            raise error(f"{path}: not a regular file (a symlink)") from None
        raise
    with stream:
        status = os.fstat(stream.fileno())
        if stat.S_ISDIR(status.st_mode):
            raise error(f"{path}: is a directory, not a file")
        if not stat.S_ISREG(status.st_mode):
            raise error(f"{path}: not a regular file")
        if status.st_size > limit.bytes:
            raise error(f"{path}: {status.st_size} bytes, more than the "
                        f"{_size_text(limit.bytes)} {TOOL} reads of such a file")
        yield stream


def read_text(path: Path, limit: ReadLimit | int | None = None, *,
              error: type[Exception] = DamagedFileError, follow_symlinks: bool = False) -> str:
    """The text of a file this project wrote: a regular file (not a symlink, FIFO or device)
    of at most ``limit`` bytes (default: :func:`read_limit` of its name), in UTF-8.

    Raises:
        FileNotFoundError: when it is missing.
        error: (DamagedFileError unless told) when it is anything else than such a file.
    """
    limit = ReadLimit(limit) if isinstance(limit, int) else limit or read_limit(path)
    with open_limited(path, limit, error=error, follow_symlinks=follow_symlinks) as stream:
        data = stream.read(limit.bytes + 1)      # a file that grows meanwhile stops here too
    if len(data) > limit.bytes:
        raise error(f"{path}: more than the {_size_text(limit.bytes)} {TOOL} reads of such a "
                    f"file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{path}: damaged (not UTF-8 text)") from None


def csv_rows(path: str | Path, limit: ReadLimit | None = None, *,
             error: type[Exception] = DamagedFileError,
             follow_symlinks: bool = False) -> Iterator[list[str]]:
    """The rows of a CSV, header first, read as they come (never the whole file at once) and
    within ``limit`` (default: :func:`read_limit` of its name): its bytes, data rows and the
    length of a line (:data:`MAX_CSV_LINE`). Blank lines are skipped.

    Raises:
        FileNotFoundError: when it is missing.
        error: (DamagedFileError unless told) naming the file and the limit it breaks, or
            saying it is not UTF-8 CSV text.
    """
    path = Path(path)
    limit = limit or read_limit(path)
    with open_limited(path, limit, error=error, follow_symlinks=follow_symlinks) as binary:
        if limit.rows is not None:
            # Lines first, in bytes (fast): a file of too many rows is refused before one of
            # them is parsed. (The files read here have no blank lines nor quoted line breaks:
            # lines are rows, and the header.)
            lines = sum(chunk.count(b"\n") for chunk in iter(lambda: binary.read(1 << 20), b""))
            if lines > limit.rows + 1:
                raise error(f"{path}: more than {limit.rows} rows, the most {TOOL} reads of "
                            f"such a file")
            binary.seek(0)
        text = io.TextIOWrapper(binary, encoding="utf-8", newline="")
        read = [0]

        def lines() -> Iterator[str]:
            while True:
                line = text.readline(MAX_CSV_LINE + 1)
                if not line:
                    return
                if len(line) > MAX_CSV_LINE:
                    raise error(f"{path}: a line over {MAX_CSV_LINE} characters, the longest "
                                f"{TOOL} reads")
                read[0] += len(line)
                if read[0] > limit.bytes:
                    raise error(f"{path}: more than the {_size_text(limit.bytes)} {TOOL} "
                                f"reads of such a file")
                yield line

        rows = 0        # rows yielded so far, the header included: the number of this data row
        try:
            for row in csv.reader(lines()):
                if not row:
                    continue
                if limit.rows is not None and rows > limit.rows:
                    raise error(f"{path}: more than {limit.rows} rows, the most {TOOL} "
                                f"reads of such a file")
                rows += 1
                yield row
        except UnicodeDecodeError:
            raise error(f"{path}: damaged (not UTF-8 text)") from None
        except csv.Error as problem:
            raise error(f"{path}: damaged ({type(problem).__name__}: {problem})") from None


def read_csv(path: Path, columns: Sequence[str] | None = None) -> list[dict[str, str]]:
    """The rows of a CSV the project wrote, as dicts, within its :func:`read_limit` and
    :data:`MAX_CSV_CELLS` values.

    Args:
        columns: the header it must have, when given.

    Raises:
        DamagedFileError: not UTF-8 text, not CSV, over its limits, a row that does not match
            the header, or another header than ``columns``.
    """
    rows = csv_rows(path)
    header = next(rows, [])
    if columns is not None and header != list(columns):
        raise DamagedFileError(f"{path}: damaged or of another version (columns "
                               f"{','.join(header)[:80]!r}, expected "
                               f"{','.join(columns)[:80]!r})")
    out = []
    cells = len(header)
    for row in rows:
        if len(row) != len(header):
            raise DamagedFileError(f"{path}: damaged (rows do not match the header)")
        cells += len(row)
        if cells > MAX_CSV_CELLS:
            raise DamagedFileError(f"{path}: more than {MAX_CSV_CELLS} values, the most "
                                   f"{TOOL} reads of a CSV file")
        out.append(dict(zip(header, row)))
    return out


def read_json(path: Path) -> Any:
    """A JSON file the project wrote, within its :func:`read_limit`.

    Raises:
        DamagedFileError: not UTF-8 text, not JSON, or over its limit.
    """
    text = read_text(path)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as error:
        raise DamagedFileError(f"{path}: damaged ({type(error).__name__})") from None


def write_json(path: Path, data: Any) -> None:
    """Strict JSON (no NaN or Infinity: they become null), indented."""
    atomic_write_text(path, json.dumps(finite_json(data), indent=2, allow_nan=False) + "\n")


def finite_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, so that it is strict JSON."""
    if isinstance(value, float):
        return value if value == value and value not in (float("inf"), float("-inf")) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in ("search", "numpy", "deap", "joblib", "matplotlib", "pyyaml", "numba", "cma"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


def tool_version() -> str:
    try:
        return metadata.version(TOOL)
    except metadata.PackageNotFoundError:
        return "unknown"


# ----------------------------------------------------------------------------- ownership

def read_manifest(path: Path) -> dict | None:
    """The manifest of folder ``path`` if this project wrote it, else None (missing, damaged,
    foreign)."""
    if not os.path.lexists(Path(path) / MANIFEST):
        return None
    try:
        data = json.loads(read_text(Path(path) / MANIFEST))
    except (OSError, ValueError, RecursionError):   # DamagedFileError is a ValueError
        return None
    if (isinstance(data, dict) and data.get("tool") == TOOL
            and isinstance(data.get("run_id"), str) and data.get("kind") in OWN_FILES):
        return data
    return None


def is_ours(path: Path) -> bool:
    return Path(path).is_dir() and not Path(path).is_symlink() and read_manifest(path) is not None


def resolve(path: str | Path) -> Path:
    """``path`` made absolute with ``~``, ``..`` and symlinks resolved, before any check."""
    try:
        return Path(os.path.realpath(Path(path).expanduser()))
    except (OSError, ValueError, RuntimeError) as error:
        raise ResultsExistError(f"{path}: cannot resolve the path: {error}") from None


def protected(path: Path) -> str | None:
    """Why ``--force`` may never remove ``path`` (resolved), or None."""
    here = resolve(Path.cwd())
    if path == here or path in here.parents:
        return "is the current folder or one of its ancestors"
    home = resolve(Path.home())
    if path == home or path in home.parents:
        return "is the home folder or one of its ancestors"
    return None


def _stray_figure(path: Path) -> Path | None:
    """The first entry of a ``plots/`` folder that is not a figure of ours, or None."""
    for entry in sorted(path.iterdir()):
        if entry.is_symlink() or not entry.is_file() or not (
                FIGURE_NAME.fullmatch(entry.name) or _is_temporary(entry.name)):
            return entry
    return None


def _is_temporary(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def foreign_entry(path: Path, kind: str) -> Path | None:
    """The first entry of our folder ``path`` (of ``kind``) that this project did not make, or
    None when everything in it is ours. Subfolders that are ours are checked recursively."""
    names = OWN_FILES[kind]
    for entry in sorted(Path(path).iterdir()):
        if entry.is_symlink():
            return entry
        if entry.is_file():
            if entry.name in names or _is_temporary(entry.name):
                continue
            return entry
        if not entry.is_dir():
            return entry
        if entry.name == "plots" and entry.is_dir():
            stray = _stray_figure(entry)
            if stray is None:
                continue
            return stray
        inner = read_manifest(entry)
        if inner is not None:
            found = foreign_entry(entry, inner["kind"])
            if found is not None:
                return found
            continue
        if kind == "batch" and entry.is_dir():
            # A batch's group folder holds only run folders of ours.
            for run in sorted(entry.iterdir()):
                manifest = read_manifest(run) if run.is_dir() and not run.is_symlink() else None
                if manifest is None:
                    return run
                found = foreign_entry(run, manifest["kind"])
                if found is not None:
                    return found
            continue
        return entry
    return None


# ----------------------------------------------------------------------------- locking

class FolderLock:
    """An exclusive, OS-level lock on ``folder/.lock`` (flock): freed by the kernel when the
    holding process ends, however it ends. The file records the holder's pid and command."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / LOCK
        self._fd: int | None = None

    @staticmethod
    def holder(folder: Path) -> str | None:
        """A description of the process holding ``folder``'s lock, or None if it is free.

        Opens the lock file read-only, so it never changes a foreign folder."""
        path = Path(folder) / LOCK
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as error:
            if error.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                return None
            text = os.read(fd, 4096).decode("utf-8", "replace").strip().replace("\n", " ")
            return text or "another process"
        finally:
            os.close(fd)
        return None

    def acquire(self) -> None:
        """Take the lock or raise :class:`ResultsExistError` naming its holder."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, FILE_MODE)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            os.close(fd)
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise ResultsExistError(
                    f"{self.path.parent}: in use by {FolderLock.holder(self.path.parent) or 'another process'}; "
                    f"wait for it to finish, or stop it") from None
            raise
        os.ftruncate(fd, 0)
        command = " ".join([Path(sys.argv[0]).name] + sys.argv[1:])[:300]
        os.write(fd, f"process {os.getpid()} ({command})\n".encode("utf-8", "replace"))
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor frees the flock
            self._fd = None


def _entries_besides_lock(path: Path) -> list[Path]:
    return [entry for entry in path.iterdir() if entry.name != LOCK]


def clear_own(path: Path) -> None:
    """Empty our folder ``path`` but for its lock file, after checking that all of it is ours.

    Raises:
        ResultsExistError: naming the first entry this project did not make; nothing is removed.
    """
    manifest = read_manifest(path)
    if manifest is None:
        raise ResultsExistError(f"{path}: not a folder of {TOOL}'s results (no manifest.json "
                                f"of ours); --force replaces only the project's own folders")
    found = foreign_entry(path, manifest["kind"])
    if found is not None:
        raise ResultsExistError(f"{found}: not a file {TOOL} wrote; --force will not delete it: "
                                f"move it away, or choose another --out")
    for entry in _entries_besides_lock(path):
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


class RunDirectory:
    """The folder of one run, Table 1 run, batch or reproduce, held exclusively while open.

    Use as a context manager (the lock is released on exit; a process that dies releases it too).
    Nothing is created or changed until every check has passed.

    Args:
        path: where to write; resolved (``~``, ``..``, symlinks) before any check.
        kind: ``run``, ``table1``, ``batch`` or ``reproduce``.
        force: replace an existing folder of ours of the same kind (only files this project
            made; never the current folder, its ancestors or the home folder).
        resume: continue in an existing folder of ours of the same kind.

    Raises:
        ResultsExistError: the folder is a file, foreign, of another kind, in use, protected, or
            holds results and neither flag is set.
    """

    def __init__(self, path: str | Path, kind: str = "run", force: bool = False,
                 resume: bool = False):
        self.path = resolve(path)
        long = [part for part in self.path.parts if len(part.encode("utf-8", "surrogateescape"))
                > NAME_MAX]
        if long:
            raise ResultsExistError(f"{path}: a name of {len(long[0].encode())} bytes; file "
                                    f"systems take at most {NAME_MAX}")
        self.kind = kind
        self._lock = FolderLock(self.path)
        self.resumed = False
        folder = self.path
        if folder.exists() and not folder.is_dir():
            raise ResultsExistError(f"{folder}: exists and is not a folder; choose another --out")
        if folder.is_dir() and _entries_besides_lock(folder):
            holder = FolderLock.holder(folder)
            if holder is not None:
                raise ResultsExistError(f"{folder}: in use by {holder}; wait for it to end or "
                                        f"stop it")
            if read_manifest(folder) is None:
                raise ResultsExistError(
                    f"{folder}: not empty and not a folder of {TOOL}'s results (no manifest.json "
                    f"of ours); {TOOL} never writes into it: choose another --out")
        folder.mkdir(parents=True, exist_ok=True)
        self._lock.acquire()
        try:
            self._check_locked(force, resume)
        except BaseException:
            self._lock.release()
            raise

    def _check_locked(self, force: bool, resume: bool) -> None:
        """The checks that must see the folder as it is under the lock."""
        folder = self.path
        if not _entries_besides_lock(folder):
            return
        manifest = read_manifest(folder)
        if manifest is None:
            raise ResultsExistError(f"{folder}: not a folder of {TOOL}'s results; choose another "
                                    f"--out")
        if manifest["kind"] != self.kind:
            raise ResultsExistError(f"{folder}: holds a {manifest['kind']} folder, not a "
                                    f"{self.kind}; choose another --out")
        if force:
            why = protected(folder)
            if why:
                raise ResultsExistError(f"{folder}: {why}; --force never replaces it")
            clear_own(folder)
        elif resume:
            self.resumed = True
        else:
            raise ResultsExistError(f"{folder}: results exist already; pass --resume to continue "
                                    f"or --force to replace them, or choose another --out")

    def __enter__(self) -> "RunDirectory":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the folder's lock."""
        self._lock.release()

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def manifest_path(self) -> Path:
        return self.file(MANIFEST)

    def manifest(self) -> dict:
        return read_manifest(self.path) or {}

    @property
    def completed(self) -> bool:
        return self.manifest().get("status") == "completed"

    def start(self, resolved_config: dict | None, seed: int | None) -> None:
        """Record the resolved config, the seed and the package versions; mark it running."""
        if resolved_config is not None:
            atomic_write_text(self.file("config.yaml"),
                              yaml.safe_dump(plain(resolved_config), sort_keys=False))
        previous = self.manifest()
        write_json(self.manifest_path, {
            "tool": TOOL,
            "version": tool_version(),
            "kind": self.kind,
            "run_id": previous.get("run_id", uuid.uuid4().hex),
            "status": "running",
            "completed": False,
            "seed": seed,
            "started": previous.get("started", time.strftime("%Y-%m-%dT%H:%M:%S%z")),
            "versions": package_versions(),
        })

    def ensure_same_config(self, resolved_config: dict,
                           extendable: Sequence[str] = ()) -> list[str]:
        """Refuse to continue a run with a config other than the one it was started with.

        Args:
            resolved_config: the config to continue with, as plain data.
            extendable: dotted keys (budgets) that may grow: a finished run continues to the
                larger budget.

        Returns:
            The extendable keys whose values grew.

        Raises:
            ConfigError: naming the run's config.yaml and the dotted keys that differ (an
                extendable one that shrank included), or saying that the file is damaged.
        """
        from .config import ConfigError
        path = self.file("config.yaml")
        if not path.exists():
            return []
        try:
            saved = yaml.safe_load(read_text(path))
        except (yaml.YAMLError, DamagedFileError, RecursionError) as error:
            raise ConfigError(path, "", f"damaged ({type(error).__name__}); cannot check what "
                              "the run was started with: start afresh with --force") from None
        new = plain(resolved_config)
        changed = _differences(saved, new)
        grown = [key for key in changed if key in extendable
                 and _grows(_at(saved, key), _at(new, key))]
        others = [key for key in changed if key not in grown]
        if others:
            hint = (f" (only {', '.join(extendable)} may grow, to extend a run)"
                    if extendable else "")
            raise ConfigError(path, ", ".join(others[:4]),
                              "differs from the config this run was started with; resume with "
                              "the same config, --seed and --set, or start afresh with --force"
                              + hint)
        return grown

    def finish(self, status: str = "completed", **extra: Any) -> None:
        """Mark the run ``completed`` (or ``failed``, ``interrupted``), with summary figures."""
        manifest = self.manifest()
        manifest.update(extra)
        manifest["status"] = status
        manifest["completed"] = status == "completed"
        manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        write_json(self.manifest_path, manifest)


def plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the YAML is plain."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _at(data: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        data = data.get(part) if isinstance(data, dict) else None
    return data


def _grows(old: Any, new: Any) -> bool:
    return (isinstance(old, int) and isinstance(new, int) and not isinstance(old, bool)
            and new > old)


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted(set(old) | set(new))
        return [key for k in keys
                for key in _differences(old.get(k), new.get(k), f"{prefix}.{k}" if prefix else k)]
    return [] if old == new else [prefix or "(top level)"]
