"""Reading one YAML file with its source positions: file:line of every key, duplicate keys.

Only files that can be a config are read: regular files up to ``MAX_YAML_BYTES``, UTF-8 text.
Every problem goes through the caller's ``fail(key, message, line=None)``, which makes the
:class:`~search.config.errors.ConfigError`.
"""
from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Any

import yaml

from search.config.errors import ConfigError


#: Largest config or robot file read (bytes): anything bigger is not one.
MAX_YAML_BYTES = 1 << 20


def _key_lines(node: yaml.Node | None, prefix: str = "",
               _seen: set[int] | None = None) -> dict[str, int]:
    """Map dotted key paths, and ``key[i]`` list items, to 1-based YAML line numbers."""
    seen = set() if _seen is None else _seen
    lines: dict[str, int] = {}
    if node is None or id(node) in seen:  # an alias walked before (aliases may be recursive)
        return lines
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = f"{prefix}.{key_node.value}" if prefix else str(key_node.value)
            lines[path] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, path, seen))
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            path = f"{prefix}[{index}]"
            lines[path] = item.start_mark.line + 1
            lines.update(_key_lines(item, path, seen))
    return lines


def _find_duplicate(node: yaml.Node | None) -> tuple[str, int, int] | None:
    """The first key given twice in one mapping: (dotted key, first line, second line)."""
    stack, seen = [(node, "")], set()
    while stack:
        node, prefix = stack.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for key_node, value_node in node.value:
                key = key_node.value if isinstance(key_node, yaml.ScalarNode) else id(key_node)
                path = f"{prefix}.{key}" if prefix else str(key)
                line = key_node.start_mark.line + 1
                if key in first and key != "<<":
                    return path, first[key], line
                first[key] = line
                stack.append((value_node, path))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{prefix}[{i}]") for i, item in enumerate(node.value))
    return None


_LAST_PART = re.compile(r"(\[\d+\]|\.[^.\[\]]*)$")


def _line_of(lines: dict[str, int], key: str) -> int | None:
    """The line of ``key``, else of its nearest ancestor in the YAML (``a.b[1]`` -> ``a.b``)."""
    while key:
        if key in lines:
            return lines[key]
        parent = _LAST_PART.sub("", key, count=1)
        if parent == key:
            return None
        key = parent
    return None


def _read_yaml(path: Path, fail_file: typing.Callable[..., ConfigError],
               text: str | None = None) -> tuple[Any, yaml.Node]:
    """Read one YAML file; ``fail_file(key, message, line=None)`` makes the errors.

    ``text``: the file's content, already read by the caller (a results folder is read once);
    parsed as if read from ``path``.
    """
    return _parse_yaml(_read_text(path, fail_file) if text is None else text, fail_file)


def _read_text(path: Path, fail_file: typing.Callable[..., ConfigError]) -> str:
    """The text of a YAML file, refusing what is no config: not a regular file, too large."""
    try:
        regular, size = path.is_file(), path.stat().st_size if path.is_file() else 0
    except (OSError, ValueError):
        regular, size = False, 0
    if path.exists() and not path.is_dir() and not regular:  # /dev/zero, a FIFO: never ends
        raise fail_file("", "not a regular file")
    if size > MAX_YAML_BYTES:
        raise fail_file("", f"over {MAX_YAML_BYTES // 2**20} MiB: not a config")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise fail_file("", "file not found") from None
    except IsADirectoryError:
        raise fail_file("", "is a directory, not a YAML file") from None
    except UnicodeDecodeError:
        raise fail_file("", "cannot read: not a UTF-8 text file") from None
    except OSError as error:
        raise fail_file("", f"cannot read: {error.strerror or error}") from None
    except ValueError as error:  # e.g. a NUL in the path
        raise fail_file("", f"cannot read: {error}") from None


def _parse_yaml(text: str, fail_file: typing.Callable[..., ConfigError]) -> tuple[Any, yaml.Node]:
    """YAML text to (data, node), refusing syntax errors and duplicate keys with their line."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        problem = ", ".join(p for p in (error.context, error.problem) if p) or "invalid YAML"
        raise fail_file("", f"YAML syntax error: {problem}",
                        mark.line + 1 if mark is not None else None) from None
    except yaml.YAMLError as error:
        raise fail_file("", f"YAML syntax error: {error}") from None
    except RecursionError:
        raise fail_file("", "YAML syntax error: nested too deeply") from None
    duplicate = _find_duplicate(node)
    if duplicate is not None:
        key, first, line = duplicate
        raise fail_file(key, f"duplicate key (first given on line {first})", line)
    return data, node
