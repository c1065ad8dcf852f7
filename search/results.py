"""Result writers: one run directory per run, files written atomically, nothing overwritten.

A run directory holds ``config.yaml`` (the resolved config), ``manifest.json`` (seed, package
versions, start and end times, and ``completed``), and the run's own outputs.
"""
from __future__ import annotations

import csv
import io
import json
import os
import platform
import shutil
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

import yaml


class ResultsExistError(FileExistsError):
    """The output directory exists and the caller asked neither to resume nor to force."""


def _file_mode() -> int:
    """The mode ordinary files get here (0o666 less the umask): mkstemp's own is 0o600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


FILE_MODE = _file_mode()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and a rename, so a
    reader (or a crash) never sees a partial file."""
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


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in ("search", "numpy", "deap", "joblib", "matplotlib", "pyyaml", "numba"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


class RunDirectory:
    """The directory of one run.

    Args:
        path: where the run writes.
        force: replace an existing run directory (one holding a manifest.json) as a whole.
        resume: continue in an existing directory.

    Raises:
        ResultsExistError: if ``path`` exists, is not empty, and neither flag is set.
    """

    def __init__(self, path: Path, force: bool = False, resume: bool = False):
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()) and not resume:
            if not force:
                raise ResultsExistError(
                    f"{self.path}: results exist already; pass --resume to continue or --force "
                    f"to replace them, or choose another --out")
            if not (self.path / "manifest.json").exists():
                raise ResultsExistError(
                    f"{self.path}: not a results directory (no manifest.json); --force replaces "
                    f"only a run's own directory, choose another --out")
            shutil.rmtree(self.path)  # --force: nothing of the old run may mix with the new
        self.path.mkdir(parents=True, exist_ok=True)

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def manifest_path(self) -> Path:
        return self.file("manifest.json")

    def manifest(self) -> dict:
        if self.manifest_path.exists():
            return json.loads(self.manifest_path.read_text())
        return {}

    @property
    def completed(self) -> bool:
        return bool(self.manifest().get("completed"))

    def start(self, resolved_config: dict, seed: int) -> None:
        """Record the resolved config, the seed and the package versions; mark incomplete."""
        atomic_write_text(self.file("config.yaml"), yaml.safe_dump(plain(resolved_config),
                                                                  sort_keys=False))
        previous = self.manifest()
        write_json(self.manifest_path, {
            "seed": seed,
            "completed": False,
            "started": previous.get("started", time.strftime("%Y-%m-%dT%H:%M:%S%z")),
            "versions": package_versions(),
        })

    def ensure_same_config(self, resolved_config: dict) -> None:
        """Refuse to continue a run with a config other than the one it was started with.

        Raises:
            ConfigError: naming the run's config.yaml and the dotted keys that differ.
        """
        from .config import ConfigError
        path = self.file("config.yaml")
        if not path.exists():
            return
        changed = _differences(yaml.safe_load(path.read_text()), plain(resolved_config))
        if changed:
            raise ConfigError(path, ", ".join(changed[:4]),
                              "differs from the config this run was started with; resume with "
                              "the same config, --seed and --set, or start afresh with --force")

    def finish(self, **extra: Any) -> None:
        """Mark the run complete, with any summary figures given."""
        manifest = self.manifest()
        manifest.update(extra)
        manifest["completed"] = True
        manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        write_json(self.manifest_path, manifest)


def plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the YAML is plain."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted(set(old) | set(new))
        return [key for k in keys
                for key in _differences(old.get(k), new.get(k), f"{prefix}.{k}" if prefix else k)]
    return [] if old == new else [prefix or "(top level)"]
