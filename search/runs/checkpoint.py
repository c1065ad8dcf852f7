"""Checkpoints as plain data: JSON with numpy arrays as base64 of their bytes, never a pickle.

A checkpoint is read back with ``json.loads`` and checked field by field, so a run folder's
content can never run code: an array is its type (float64, int64 or bool), its shape and the
base64 of its little-endian bytes, whose count must be the shape's. Floats round-trip exactly
(array bytes as they are; other numbers with ``repr`` precision, ``NaN`` and ``Infinity``
allowed in this internal file), so a resumed run is bit-identical to an uninterrupted one.
Bytes, not JSON numbers: a CMA-ES state holds every fitness since its last restart (10^5 and
more), and written as text the checkpoints took 15 % of a 200 000-evaluation run (1.4 % now).
"""
from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from search.results.files import READ_LIMITS, DamagedFileError, atomic_write_text, read_text

#: Version of the checkpoint layout; a file of another version is refused, not guessed at.
#: 2: populations carry each individual's constraint violation beside its objectives.
#: 3: arrays as base64 of their bytes (2 spelled them out as JSON numbers); the runner's log
#: rows as columns. A checkpoint of format 2 is refused (start afresh with --force).
FORMAT = 3
NAME = "checkpoint.json"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and the problem."""


#: The array types a checkpoint holds, and the byte layout of each in the file.
ARRAY_TYPES = {"float64": np.dtype("<f8"), "int64": np.dtype("<i8"), "bool": np.dtype("|b1")}


def encode(value: Any) -> Any:
    """Plain JSON-able data from nested dicts, lists, tuples, numpy arrays (of
    :data:`ARRAY_TYPES`) and scalars.

    Raises:
        TypeError: for an array of another type.
    """
    if isinstance(value, np.ndarray):
        layout = ARRAY_TYPES.get(value.dtype.name)     # either byte order
        if layout is None:
            raise TypeError(f"array of type {value.dtype} in a checkpoint (one of "
                            f"{', '.join(ARRAY_TYPES)} is read back)")
        data = np.ascontiguousarray(value, dtype=layout).tobytes()
        return {"__array__": value.dtype.name, "shape": list(value.shape),
                "base64": base64.b64encode(data).decode("ascii")}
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
            if dtype not in ARRAY_TYPES:
                raise ValueError(f"array of unexpected type {dtype!r}")
            layout = ARRAY_TYPES[dtype]
            shape = value["shape"]
            if not isinstance(shape, list) or not all(
                    type(n) is int and n >= 0 for n in shape):
                raise ValueError(f"array of shape {shape!r}")
            data = base64.b64decode(value["base64"], validate=True)
            if len(data) != math.prod(shape) * layout.itemsize:
                raise ValueError(f"array of shape {tuple(shape)} and type {dtype} in "
                                 f"{len(data)} bytes")
            # A copy of the native type: writable, not a view of the decoded bytes.
            return np.frombuffer(data, dtype=layout).astype(dtype).reshape(shape)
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
