"""Checkpoints as plain data: JSON with numpy arrays spelled out, never a pickle.

A checkpoint is read back with ``json.loads`` and checked field by field, so a run folder's
content can never run code. Floats round-trip exactly (JSON numbers are written with ``repr``
precision; ``NaN`` and ``Infinity`` are allowed in this internal file), so a resumed run is
bit-identical to an uninterrupted one.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from search.results.files import READ_LIMITS, DamagedFileError, atomic_write_text, read_text

#: Version of the checkpoint layout; a file of another version is refused, not guessed at.
#: 2: populations carry each individual's constraint violation beside its objectives.
FORMAT = 2
NAME = "checkpoint.json"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and the problem."""


def encode(value: Any) -> Any:
    """Plain JSON-able data from nested dicts, lists, tuples, numpy arrays and scalars."""
    if isinstance(value, np.ndarray):
        return {"__array__": str(value.dtype), "shape": list(value.shape),
                "data": value.ravel().tolist()}
    if isinstance(value, dict):
        return {str(k): encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [encode(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def decode(value: Any) -> Any:
    """The inverse of :func:`encode` (tuples come back as lists)."""
    if isinstance(value, dict):
        if "__array__" in value:
            dtype = value["__array__"]
            if dtype not in ("float64", "int64", "bool"):
                raise ValueError(f"array of unexpected type {dtype!r}")
            shape = tuple(int(n) for n in value["shape"])
            data = np.array(value["data"], dtype=dtype)
            if data.size != int(np.prod(shape)):
                raise ValueError(f"array of shape {shape} holds {data.size} values")
            return data.reshape(shape)
        return {k: decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode(v) for v in value]
    return value


def write_checkpoint(path: Path, state: dict) -> None:
    """Write ``state`` (plain data and arrays) atomically."""
    atomic_write_text(path, json.dumps({"format": FORMAT, **encode(state)}))


def read_checkpoint(path: Path) -> dict:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Raises:
        CheckpointError: unreadable, over its read limit (``search.results.files.READ_LIMITS``), not
            JSON, another format, or malformed arrays.
    """
    try:
        data = json.loads(read_text(Path(path), READ_LIMITS[NAME]))
    except DamagedFileError as error:   # not a regular file, over the limit, not UTF-8
        raise CheckpointError(f"{error}; start afresh with --force") from None
    except (OSError, ValueError, RecursionError) as error:
        raise CheckpointError(f"{path}: damaged checkpoint ({type(error).__name__}); start "
                              f"afresh with --force") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a checkpoint of format {FORMAT}; start afresh with "
                              f"--force")
    try:
        return decode(data)
    except (TypeError, ValueError, KeyError) as error:
        raise CheckpointError(f"{path}: damaged checkpoint ({error}); start afresh with "
                              f"--force") from None
