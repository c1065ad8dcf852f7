"""Run configurations: YAML in, frozen dataclasses out, validated once here.

Every key a config may hold is a field of the dataclasses in :mod:`.schema`, with its meaning,
unit and default in the field's ``doc``; ``search keys`` prints them all (that page is generated
from these classes, so the two cannot drift). The core never sees a raw dict.

Angles are given in degrees in YAML (``*_deg`` keys) and held in radians from here on.

The package, one job per module (each imports only those above it):

========================  =================================================================
``errors``                :class:`ConfigError` (file, key path, line) and how messages describe
                          YAML values
``source``                reading one YAML file: file:line of every key, duplicate keys, size
                          and regular-file checks
``convert``               YAML values to typed dataclasses (``_build``, ``_coerce``) and the
                          ``KEY=VALUE`` overrides (:func:`parse_override`, :func:`set_key`)
``schema``                the dataclasses (:class:`RunConfig` and its sections), their field
                          docs and per-value checks, the limits, :func:`robot_model`
``loading``               :func:`load_config`: overrides, then the checks across keys and of keys
                          the job or algorithm never reads; :func:`load_robot`,
                          :func:`load_saved_config`
``experiments``           :func:`load_experiment`, :func:`override_grid` and
                          :func:`unread_by_config` (``search batch``)
``docs``                  :func:`describe_keys`, the generated key reference (``search keys``)
========================  =================================================================

Import from ``search.config``: the names below are its interface.
"""
from search.config.convert import parse_override, set_key
from search.config.docs import describe_keys
from search.config.errors import ConfigError
from search.config.experiments import load_experiment, override_grid, unread_by_config
from search.config.loading import load_config, load_robot, load_saved_config
from search.config.schema import (DT_RANGE, MIN_BLEND_STEPS, OPERATORS, AlgorithmConfig, ExperimentConfig, FamilyConfig, OperatorConfig, RobotConfig, RunConfig, Table1Config, TaskConfig, robot_model)
from search.config.source import MAX_YAML_BYTES

__all__ = [
    "ConfigError",
    "RunConfig", "RobotConfig", "TaskConfig", "FamilyConfig", "AlgorithmConfig",
    "OperatorConfig", "Table1Config", "ExperimentConfig", "robot_model",
    "MAX_YAML_BYTES", "DT_RANGE", "MIN_BLEND_STEPS", "OPERATORS",
    "load_config", "load_robot", "load_saved_config", "load_experiment", "override_grid",
    "unread_by_config",
    "parse_override", "set_key", "describe_keys",
]
