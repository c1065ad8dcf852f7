"""Files of a results folder: atomic writers, and readers that check a limit before reading.

Every file written is written whole or not at all (a temporary file renamed into place). Every
file read back is read within a limit of its kind (:data:`READ_LIMITS`: bytes, and rows of a
CSV), checked before it is read (:func:`open_limited`); FIFOs, devices and symlinks are refused.
A folder is *ours* only when its ``manifest.json`` is a JSON object written by this project
(:func:`read_manifest`); :mod:`search.results.folder` keeps the rules of writing into one.
"""
from __future__ import annotations

import contextlib
import csv
import errno
import fnmatch
import io
import json
import os
import platform
import stat
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence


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


STATIC_SUFFIXES = (".png", ".svg", ".pdf")
ANIMATED_SUFFIXES = (".gif",)
FIGURE_SUFFIXES = {*STATIC_SUFFIXES, *ANIMATED_SUFFIXES}

#: The solutions of a run's front that get figures of their own, in order.
SOLUTIONS = ("best_work", "knee", "lowest_peak")
#: File-name slugs of the paper's techniques ("a+a-" makes awkward file names and URLs).
TECHNIQUE_SLUGS = {"a+a-": "accel_decel", "cos_var": "cos_var", "linear": "linear",
                   "bilinear": "bilinear"}
#: The names a per-solution figure is drawn for: a run's solutions, then the techniques' slugs.
FIGURE_SOLUTIONS = SOLUTIONS + tuple(TECHNIQUE_SLUGS.values())

#: The figure files of a ``plots/`` folder that are ours, by kind: (one file per solution of
#: :data:`FIGURE_SOLUTIONS`, as ``<kind>_<name>``; its suffixes). It starts with the figures
#: the package ships, so that this layer knows them without importing the figures;
#: ``search.figures.registry.register`` adds each figure it registers (through
#: :func:`register_figure_kind`). Anything else in ``plots/`` is the user's.
FIGURE_KINDS: dict[str, tuple[bool, tuple[str, ...]]] = {
    kind: (False, STATIC_SUFFIXES) for kind in (
        "table1_bars", "batch_convergence", "batch_final", "convergence", "batch_pareto",
        "pareto", "compare_techniques")}
FIGURE_KINDS.update(history=(True, STATIC_SUFFIXES), stick=(True, STATIC_SUFFIXES),
                    motion=(True, ANIMATED_SUFFIXES))
_SHIPPED_KINDS = dict(FIGURE_KINDS)


def register_figure_kind(kind: str, per_solution: bool, suffixes: Sequence[str]) -> None:
    """Count the files of figure ``kind`` as ours (``--force`` clears them).

    Raises:
        ValueError: for a kind another figure holds with other file names, or whose stems
            would clash with another figure's.
    """
    entry = (bool(per_solution), tuple(suffixes))
    if FIGURE_KINDS.get(kind, entry) != entry:
        raise ValueError(f"figure {kind!r}: its files are already named otherwise")
    unknown = [s for s in entry[1] if s not in FIGURE_SUFFIXES]
    if unknown or not entry[1]:
        raise ValueError(f"figure {kind!r}: suffixes must be some of "
                         f"{sorted(FIGURE_SUFFIXES)}, not {list(entry[1])}")
    if kind not in FIGURE_KINDS and (not kind or "_" in kind and per_solution
                                     or figure_stem(kind) is not None):
        raise ValueError(f"figure {kind!r}: a name of its own is needed (a per-solution "
                         f"figure's without '_')")
    FIGURE_KINDS[kind] = entry


def unregister_figure_kind(kind: str) -> None:
    """Forget a registered figure's files (a shipped figure's stay ours)."""
    if kind not in _SHIPPED_KINDS:
        FIGURE_KINDS.pop(kind, None)


def figure_stem(stem: str) -> tuple[str, str | None] | None:
    """(kind, solution name or None) of a figure file stem; None for a stem no figure has."""
    entry = FIGURE_KINDS.get(stem)
    if entry is not None and not entry[0]:
        return stem, None
    kind, _, name = stem.partition("_")
    entry = FIGURE_KINDS.get(kind)
    if entry is not None and entry[0] and name in FIGURE_SOLUTIONS:
        return kind, name
    return None


def figure_name(kind: str, name: str | None = None) -> str:
    """The file stem of a figure: ``kind`` itself, or ``<kind>_<slug of name>`` for a
    per-solution one (``a+a-`` is ``accel_decel``).

    Raises:
        ValueError: for a figure or solution no registered figure has.
    """
    text = kind if name is None else f"{kind}_{TECHNIQUE_SLUGS.get(name, name)}"
    if figure_stem(text) is None:
        raise ValueError(f"no figure {text!r} in the registry (search.figures.registry)")
    return text


def is_figure_file(name: str) -> bool:
    """True for the file names the figures write into ``plots/`` (stem and suffix)."""
    stem, dot, suffix = name.rpartition(".")
    found = figure_stem(stem) if dot else None
    return found is not None and f".{suffix}" in FIGURE_KINDS[found[0]][1]


#: Longest file or folder name most file systems take, in bytes.
NAME_MAX = 255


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


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """Write a CSV atomically; returns its text."""
    text = csv_text(header, rows)
    atomic_write_text(path, text)
    return text


def csv_dicts(text: str) -> list[dict[str, str]]:
    """The rows of CSV text as dicts, as :func:`read_csv` gives them of a file."""
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, [])
    return [dict(zip(header, row)) for row in reader if row]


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
#: rows), a checkpoint some MB (256 MiB: its arrays are base64 of their bytes, 10.7 characters
#: a float, so 2 * 10^7 floats, a population of 10^4 genomes of 2 000 genes or 10^6 CMA-ES
#: generations of 16), a time history one row a sample of a grid of up to 2 * 10^6 steps.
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


def csv_header(path: Path) -> list[str]:
    """The header of a CSV the project wrote ([] for an empty file), within its limits."""
    with contextlib.closing(csv_rows(path)) as rows:
        return next(rows, [])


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


def write_json(path: Path, data: Any) -> Any:
    """Strict JSON (no NaN or Infinity: they become null), indented; returns what reading the
    file back gives (tuples as lists, non-finite floats as None), without reading it."""
    text = json.dumps(finite_json(data), indent=2, allow_nan=False)
    atomic_write_text(path, text + "\n")
    return json.loads(text)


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
    return data if is_own_manifest(data) else None


def is_own_manifest(data: Any) -> bool:
    """Whether a manifest.json's content was written by this project."""
    return (isinstance(data, dict) and data.get("tool") == TOOL
            and isinstance(data.get("run_id"), str) and data.get("kind") in OWN_FILES)
