"""The error of a config that cannot be used, and how its messages describe YAML values."""
from __future__ import annotations

import difflib
import typing
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A config that cannot be used: names the file, the key path and, when known, the line."""

    def __init__(self, file: str | Path | None, key: str, message: str, line: int | None = None):
        self.file, self.key, self.line, self.message = file, key, line, message
        #: the override (``--set`` or an experiment's) that supplied the bad value, if any
        self.override: str | None = None
        where = str(file) if file else ""
        if file and line is not None:
            where += f":{line}"
        text = ": ".join(part for part in (where, key, message) if part)
        # One line, whatever the file name, key or value held.
        super().__init__(text.replace("\r", "\\r").replace("\n", "\\n"))


def _describe(value: Any) -> str:
    """A short, one-line description of a YAML value for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _unknown(value: Any, names: typing.Sequence[str], what: str = "value") -> str:
    close = difflib.get_close_matches(str(value), names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown {what} {_describe(value)}{hint}; choose one of {', '.join(names)}"
