"""YAML values to typed dataclasses, and the dotted ``KEY=VALUE`` overrides applied before.

:func:`_build` reads a mapping into a config dataclass: unknown keys are refused (with the
closest valid one), each value is converted to its field's type by :func:`_coerce` and passed
through the field's ``check``. Nothing here knows which dataclasses exist; a dataclass with a
``layout(mapping)`` class method is built as the class it returns for that mapping.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from typing import Any

import yaml

from search.config.errors import ConfigError, _describe


def _type_name(hint: Any) -> str:
    """A reader's name for a config type: 'number', 'list of numbers', '[number, number] or null'."""
    names = {float: "number", int: "integer", str: "string", bool: "true/false", Any: "value"}
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}s"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is dict:
        return f"mapping of key to {_type_name(args[1])}"
    if dataclasses.is_dataclass(hint):
        return "mapping"
    return names.get(hint, getattr(hint, "__name__", str(hint)))


_LOOKS_NUMERIC = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def _coerce(value: Any, hint: Any, key: str, fail: typing.Callable[[str, str], ConfigError]) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, key, fail)
    if hint is Any:
        return value
    if origin is dict:
        if not isinstance(value, dict):
            raise fail(key, f"expected a mapping, got {_describe(value)}")
        return {str(k): _coerce(v, args[1], f"{key}.{k}", fail) for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise fail(key, f"expected a mapping of {hint.__name__} keys, got {_describe(value)}")
        # A section whose keys depend on a value in it (the algorithm's or family's name).
        layout = getattr(hint, "layout", None)
        return _build(hint if layout is None else layout(value), value, key, fail)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise fail(key, f"expected a list, got {_describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            if not value:
                raise fail(key, "expected a non-empty list")
            return tuple(_coerce(v, args[0], f"{key}[{i}]", fail) for i, v in enumerate(value))
        if len(value) != len(args):
            raise fail(key, f"expected a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{key}[{i}]", fail)
                     for i, (v, a) in enumerate(zip(value, args)))
    if hint is bool:
        if not isinstance(value, bool):
            raise fail(key, f"expected true or false, got {_describe(value)}")
        return value
    if hint is int:
        return _integer(value, key, fail)
    if hint is float:
        if isinstance(value, str) and _LOOKS_NUMERIC.match(value):
            raise fail(key, f"expected a number, got the string {_describe(value)} (YAML reads "
                            f"1e-4 as text: write 1.0e-4)")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(key, f"expected a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise fail(key, f"expected a finite number, got {_describe(value)}")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise fail(key, f"expected a string, got {_describe(value)}")
        return value
    raise TypeError(f"unsupported config type {_type_name(hint)}")  # a bug here, not in the YAML


def _integer(value: Any, key: str, fail: typing.Callable[[str, str], ConfigError]) -> int:
    """An integer from an int, an integral float (100.0, 1.0e9) or the text YAML 1.1 makes of
    a number with an exponent and no dot (``1e9``); 2.5, true and other text are refused."""
    if isinstance(value, bool):
        raise fail(key, f"expected an integer, got {_describe(value)}")
    if isinstance(value, int):
        return value
    number = value
    if isinstance(value, str) and _LOOKS_NUMERIC.match(value):
        try:
            number = float(value)
        except OverflowError:   # pragma: no cover - float() of text gives inf, not this
            number = math.inf
    if not isinstance(number, float):
        raise fail(key, f"expected an integer, got {_describe(value)}")
    if not math.isfinite(number):
        raise fail(key, f"expected a finite integer, got {_describe(value)}")
    if not number.is_integer():
        raise fail(key, f"expected an integer, got {_describe(value)}")
    return int(number)


def _build(cls: type, data: dict, prefix: str, fail: typing.Callable[[str, str], ConfigError]):
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            path = f"{prefix}.{key}" if prefix else str(key)
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise fail(path, f"unknown key{hint}; valid keys here: {', '.join(fields)}")
    values = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        if name in data:
            value = _coerce(data[name], hints[name], path, fail)
            check = f.metadata.get("check")
            if check is not None and value is not None:
                problem = check(value)
                if problem:
                    raise fail(path, problem)
            values[name] = value
        elif f.default is dataclasses.MISSING:
            raise fail(path, "required key is missing")
    return cls(**values)


def set_key(data: dict, dotted: str, value: Any) -> None:
    """Set ``a.b.c = value`` in a nested dict, creating mappings on the way."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``a.b=v`` (v read as YAML) into ("a.b", v)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(None, "--set", f"expected KEY=VALUE, got {text!r}")
    try:
        return key, yaml.safe_load(raw)
    except yaml.MarkedYAMLError as error:
        raise ConfigError(None, f"--set {key}", f"cannot read value {raw!r} as YAML: "
                          f"{error.problem or error.context}") from None
    except (yaml.YAMLError, RecursionError):
        raise ConfigError(None, f"--set {key}", f"cannot read value {raw!r} as YAML") from None


def _dotted_problem(key: Any) -> str | None:
    if not isinstance(key, str) or not key:
        return f"expected a dotted config key such as task.steps, got {_describe(key)}"
    if any(not part.strip() for part in key.split(".")):
        return f"{key!r} has an empty part; expected a dotted key such as task.steps"
    return None
