"""Result folders: ownership, one writer at a time, nothing lost or overwritten.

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

import errno
import fcntl
import os
import shutil
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Sequence

import yaml

from search.results.files import (FILE_MODE, LOCK, MANIFEST, NAME_MAX, OWN_FILES, TOOL,
                                  DamagedFileError, atomic_write_text, is_figure_file,
                                  package_versions, read_manifest, read_text, tool_version,
                                  write_json)


class ResultsExistError(FileExistsError):
    """A results folder cannot be used as asked: taken, foreign, protected or locked."""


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
                is_figure_file(entry.name) or _is_temporary(entry.name)):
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
        #: manifest.json as this process last wrote or (once) read it: the folder is locked.
        self._manifest: dict | None = None
        #: config.yaml's text as written by :meth:`start` or read by :meth:`ensure_same_config`.
        self.config_text: str | None = None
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
            self._manifest = {}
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
            self._manifest = {}
        elif resume:
            self.resumed = True
            self._manifest = manifest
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
        """manifest.json as saved ({} before :meth:`start`), read from the folder at most once."""
        if self._manifest is None:
            self._manifest = read_manifest(self.path) or {}
        return dict(self._manifest)

    @property
    def completed(self) -> bool:
        return self.manifest().get("status") == "completed"

    def start(self, resolved_config: dict | None, seed: int | None) -> None:
        """Record the resolved config, the seed and the package versions; mark it running."""
        if resolved_config is not None:
            self.config_text = yaml.safe_dump(plain(resolved_config), sort_keys=False)
            atomic_write_text(self.file("config.yaml"), self.config_text)
        previous = self.manifest()
        self._manifest = write_json(self.manifest_path, {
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
        from search.config import ConfigError
        path = self.file("config.yaml")
        if not path.exists():
            return []
        try:
            self.config_text = read_text(path)
            saved = yaml.safe_load(self.config_text)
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
        self._manifest = write_json(self.manifest_path, manifest)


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

