"""Declaring a config key: a dataclass field with its doc (meaning, unit, default) and check.

The config schema and every registry entry (an algorithm's or a family's parameter dataclass)
declare their keys with :func:`key`; ``search keys`` prints each field's ``doc`` and the loader
applies its ``check`` to every value given. It sits in the lowest layer so that families and
algorithms, below the config package, can declare keys of their own.

A check takes a value already converted to the field's type and returns None, or what is wrong
with it as the end of a sentence naming the key ("must be positive, got -1").
"""
from __future__ import annotations

import math
import typing
from dataclasses import field
from typing import Any

Check = typing.Callable[[Any], "str | None"]


def key(text: str, check: Check | None = None, **kwargs: Any) -> Any:
    """A dataclass field documented by ``text`` and checked by ``check`` (``kwargs``: the
    field's ``default`` or ``default_factory``)."""
    metadata = {"doc": text}
    if check is not None:
        metadata["check"] = check
    return field(metadata=metadata, **kwargs)


def positive(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    bad = [v for v in values if not v > 0]
    return None if not bad else f"must be positive, got {bad[0]}"


def non_negative(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    bad = [v for v in values if not v >= 0]
    return None if not bad else f"must be >= 0, got {bad[0]}"


def at_least(limit: int) -> Check:
    return lambda value: None if value >= limit else f"must be at least {limit}, got {value}"


def probability(value: Any) -> str | None:
    return None if value is None or 0.0 <= value <= 1.0 else f"must be in [0, 1], got {value}"


def interval(value: Any) -> str | None:
    if value is None:
        return None
    low, high = value
    if not low < high:
        return f"low ({low}) must be below high ({high})"
    # Draws and steps within the bounds need their width as a double.
    return None if math.isfinite(high - low) else "its width, high - low, overflows a double"
