"""Experiment files (``search batch``): configs x seeds x a grid of overrides, all checked.

:func:`load_experiment` loads every config it names under every combination of the overrides
once, so that a batch fails before its first run, naming the override that caused a problem.
"""
from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import Any

from search.config.convert import _build, _dotted_problem
from search.config.errors import ConfigError, _describe
from search.config.loading import _read_mapping, load_config, unread_overrides
from search.config.schema import ExperimentConfig


def load_experiment(path: str | Path) -> ExperimentConfig:
    """Load and validate an experiment file; every config it names is loaded once to check it.

    Raises:
        ConfigError: for the experiment file or any config it names. A problem that an override
        value causes names ``overrides.KEY`` of the experiment file.
    """
    path = Path(path)
    data, fail = _read_mapping(path, "a mapping of keys at the top level")
    if "overrides" in data and data["overrides"] is None:  # `overrides:` with nothing under it
        data = {k: v for k, v in data.items() if k != "overrides"}
    data.setdefault("name", path.stem)
    experiment = _build(ExperimentConfig, data, "", fail)
    written = experiment.configs
    experiment = dataclasses.replace(
        experiment, overrides=experiment.overrides or {},
        configs=tuple(str((path.parent / c).resolve()) for c in experiment.configs))
    if not experiment.configs:
        raise fail("configs", "needs at least one config")
    for index, seed in enumerate(experiment.seeds):
        if seed < 0:
            raise fail(f"seeds[{index}]", f"must be at least 0, got {seed}")
        if seed in experiment.seeds[:index]:
            raise fail(f"seeds[{index}]", f"seed {seed} is given twice; seeds must be distinct")
    for key, values in experiment.overrides.items():
        problem = _dotted_problem(key)
        if problem:
            raise fail(f"overrides.{key}", problem)
        if not values:
            raise fail(f"overrides.{key}", "needs at least one value")
    names: dict[str, int] = {}
    for index, config in enumerate(experiment.configs):
        if not Path(config).is_file():
            raise fail(f"configs[{index}]", f"config file {written[index]} not found "
                                            f"(paths are relative to the experiment file)")
        for combination in override_grid(experiment.overrides):
            try:
                name = load_config(config, shared=combination)[0].name
            except ConfigError as error:
                values = dict(combination)
                if error.override in values:
                    bare = error.message.removesuffix(f" (from override {error.override})")
                    raise fail(f"overrides.{error.override}",
                               f"value {_describe(values[error.override])} in "
                               f"{written[index]}: {error.key}: {bare}") from None
                context = ", ".join(f"{k}={v!r}" for k, v in combination)
                raise ConfigError(error.file, error.key, f"{error.message} (in experiment "
                                  f"{path}, configs[{index}]"
                                  + (f", with {context}" if context else "") + ")",
                                  error.line) from None
        if names.setdefault(name, index) != index:
            raise fail(f"configs[{index}]", f"{written[index]} is named '{name}' like "
                       f"{written[names[name]]}: their runs would share one directory; give one "
                       f"a `name:`")
    unread, everywhere = _unread(experiment)
    for key in everywhere:
        which = "; ".join(f"{written[experiment.configs.index(config)]}: {keys[key]}"
                          for config, keys in unread.items())
        raise fail(f"overrides.{key}", f"no config of the experiment reads it ({which}); "
                                       f"remove it")
    return experiment


def unread_by_config(experiment: ExperimentConfig) -> dict[str, dict[str, str]]:
    """The overrides each config of a loaded experiment does not read, under some combination
    of the grid: config path -> {dotted key: who does not read it, e.g. ``algorithm cmaes``}.
    The batch leaves them out of that config's runs (see ``load_config``'s ``shared``)."""
    return _unread(experiment)[0]


def _unread(experiment: ExperimentConfig) -> tuple[dict[str, dict[str, str]], list[str]]:
    """:func:`unread_by_config`, and the override keys that no config reads in any
    combination."""
    found: dict[str, dict[str, list[str]]] = {}
    grid = override_grid(experiment.overrides)
    count = dict.fromkeys(experiment.overrides, 0)
    for config in experiment.configs:
        for combination in grid:
            for key, reader in unread_overrides(config, combination).items():
                count[key] += 1
                readers = found.setdefault(config, {}).setdefault(key, [])
                if reader not in readers:
                    readers.append(reader)
    everywhere = [key for key, n in count.items() if n == len(experiment.configs) * len(grid)]
    return ({config: {key: " or ".join(readers) for key, readers in keys.items()}
             for config, keys in found.items()}, everywhere)


def override_grid(overrides: dict[str, tuple[Any, ...]]) -> list[list[tuple[str, Any]]]:
    """Every combination of the override values, as lists of (key, value)."""
    keys = list(overrides)
    return [list(zip(keys, values)) for values in itertools.product(*overrides.values())]
