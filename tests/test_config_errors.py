"""Config validation: every bad input ends in one clear line (file, key, line), exit status 2.

Most cases go through ``search.cli.main`` in-process (fast); a few through a real subprocess, to
see the exit status and that no traceback reaches stderr.
"""
import atexit
import dataclasses
import math
import shutil
import tempfile
import typing
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from search import cli
from search.config import (ConfigError, ExperimentConfig, RunConfig, describe_keys, load_config, load_experiment)

from conftest import ROOT, run_cli

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
EXPERIMENTS = sorted((ROOT / "experiments").glob("*.yaml"))
ROBOT = ROOT / "configs" / "robots" / "paper.yaml"
GA, NSGA2, RANDOM, TABLE1 = ("paper_ga_multisegment.yaml", "paper_nsga2.yaml",
                             "paper_random_bilinear.yaml", "paper_table1.yaml")


def setup_case(tmp_path: Path, base: str | None, old: str = "", new: str = "",
               robot: tuple[str, str] | None = None) -> Path:
    """tmp_path/run.yaml: configs/BASE with ``old`` replaced by ``new`` (or the text ``new``
    when base is None), beside robots/paper.yaml (edited by ``robot`` = (old, new))."""
    (tmp_path / "robots").mkdir(exist_ok=True)
    robot_text = ROBOT.read_text()
    if robot is not None:
        assert robot[0] in robot_text, robot[0]
        robot_text = robot_text.replace(robot[0], robot[1], 1)
    (tmp_path / "robots" / "paper.yaml").write_text(robot_text)
    if base is None:
        text = new
    else:
        text = (ROOT / "configs" / base).read_text()
        assert old in text, f"{old!r} not in {base}"
        text = text.replace(old, new, 1)
    path = tmp_path / "run.yaml"
    path.write_text(text)
    return path


def line_of(path: Path, at: str | int | None) -> int | None:
    """The 1-based line of the first occurrence of text ``at`` in the file (ints pass through)."""
    if at is None or isinstance(at, int):
        return at
    text = path.read_text()
    assert at in text, f"{at!r} not in {path}"
    return text[:text.index(at)].count("\n") + 1


def check_one_line(stderr: str, file: str, key: str | None, line: int | None,
                   words: tuple[str, ...]) -> None:
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    message = lines[0]
    assert message.startswith("search: error: "), message
    assert file in message, message
    if key is not None:
        assert f": {key}: " in message, message
    if line is not None:
        assert f"{file}:{line}:" in message, message
    for word in words:
        assert word in message, message


#: The shipped configs' blend bounds, as fractions of T, and the seconds they are on the paper's
#: task: written in s, a coarser grid refuses them (fractions it would not).
BLEND_FRACTIONS = "blend_fractions: [0.005, 0.5]"
BLEND_IN_SECONDS = (BLEND_FRACTIONS, "blend_bounds: [0.1, 10.0]")

# (id, base config, old text, new text, extra CLI args, key, where, words). ``where`` is the text
# (in the edited run.yaml) whose line the message must carry, a line number, or None for no line
# (the value is not from the file). Anchors rather than numbers: the shipped configs get edited.
INLINE_ROBOT = "robot: {masses: [0.1, 0.1, 0.05], lengths: [0.08, 0.07, 0.03]}"
RUN_CASES = [
    # unknown keys
    ("unknown-top-key", GA, "seed: 1", "sed: 1", [], "sed", "sed:", ("did you mean 'seed'",)),
    ("unknown-nested-key", GA, "  steps: 2000", "  step: 2000", [], "task.step", "step:",
     ("did you mean 'steps'",)),
    ("unknown-operator-key", GA, "crossover: {name: sbx", "crossover: {etta: 2, name: sbx", [],
     "algorithm.crossover.etta", "crossover:", ("did you mean 'eta'",)),
    # wrong types
    ("string-for-int", GA, "generations: 150", "generations: many", [],
     "algorithm.generations", "generations:", ("expected an integer",)),
    ("float-for-int", GA, "population: 100", "population: 100.5", [],
     "algorithm.population", "population:", ("expected an integer",)),
    ("bool-for-float", GA, "duration: 20.0", "duration: true", [], "task.duration", "duration:",
     ("expected a number", "true")),
    ("bool-in-list", GA, "start_deg: [-60, 100, -20]", "start_deg: [-60, yes, -20]", [],
     "task.start_deg[1]", "start_deg:", ("expected a number",)),
    ("yaml-1e-4-is-text", NSGA2, "  mutation:", "  torque_limit: [4e-4, 2.0e-4, 2.0e-5]\n  mutation:",
     [], "algorithm.torque_limit[0]", "torque_limit:", ("1.0e-4",)),
    ("scalar-for-section", GA, "seed: 1", "seed: 1\ntable1: 5", [], "table1", "table1:",
     ("expected a mapping",)),
    ("list-for-bool", TABLE1, "job: table1", "job: table1\nplots: [1]", [], "plots", "plots:",
     ("expected true or false",)),
    ("null-for-string", GA, "name: ga", "name: null", [], "algorithm.name", "name: null",
     ("expected a string",)),
    # missing keys
    ("missing-robot-lengths", GA, "robot: robots/paper.yaml", "robot: {masses: [0.1, 0.1, 0.05]}",
     [], "robot.lengths", "robot:", ("required key is missing",)),
    ("missing-operator-name", GA, "crossover: {name: sbx,", "crossover: {", [],
     "algorithm.crossover.name", "crossover:", ("required key is missing",)),
    # out of range
    ("zero-mass", GA, "robot: robots/paper.yaml", INLINE_ROBOT.replace("0.1, 0.1", "0.1, 0"), [],
     "robot.masses", "robot:", ("must be positive",)),
    ("negative-duration", GA, "duration: 20.0", "duration: -20.0", [], "task.duration",
     "duration:", ("must be positive",)),
    ("two-steps", GA, "steps: 2000", "steps: 2", [], "task.steps", "steps:", ("at least 3",)),
    ("negative-K", GA, "via_points: 3", "via_points: -1", [], "family.via_points", "via_points:",
     ("at least 0",)),
    ("via-bounds-reversed", GA, "via_bounds: [-1.0, 2.0]", "via_bounds: [2.0, -1.0]", [],
     "family.via_bounds", "via_bounds:", ("must be below",)),
    ("blend-bounds-equal", NSGA2, BLEND_FRACTIONS, "blend_bounds: [5.0, 5.0]", [],
     "family.blend_bounds", "blend_bounds:", ("must be below",)),
    ("population-1", GA, "population: 100", "population: 1", [], "algorithm.population",
     "population:", ("at least 2",)),
    ("crossover-probability-1.5", GA, "probability: 0.9", "probability: 1.5", [],
     "algorithm.crossover.probability", "crossover:", ("[0, 1]",)),
    ("mutation-probability-negative", GA, "probability: 1.0", "probability: -0.1", [],
     "algorithm.mutation.probability", "mutation:", ("[0, 1]",)),
    ("gene-probability-2", NSGA2, "eta: 20}", "eta: 20, gene_probability: 2}", [],
     "algorithm.mutation.gene_probability", "mutation:", ("[0, 1]",)),
    ("elites-whole-population", GA, "elites: 2", "elites: 100", [], "algorithm.elites",
     "elites:", ("below algorithm.population",)),
    ("nsga2-population-not-4k", NSGA2, "population: 100", "population: 102", [],
     "algorithm.population", "population:", ("multiple of 4",)),
    ("bad-run-name", GA, "seed: 1", "seed: 1\nname: a/b", [], "name", "name: a/b",
     ("directory",)),
    # unknown names
    ("unknown-family", GA, "name: multisegment", "name: trilinear", [], "family.name",
     "name: trilinear", ("choose one of bilinear, multisegment",)),
    ("unknown-algorithm", GA, "name: ga", "name: cma-es", [], "algorithm.name", "name: cma-es",
     ("choose one of random, ga, nsga2, cmaes", "did you mean 'cmaes'")),
    ("unknown-job", TABLE1, "job: table1", "job: table2", [], "job", "job:",
     ("did you mean 'table1'",)),
    ("unknown-selection", GA, "name: tournament", "name: tournement", [],
     "algorithm.selection.name", "selection:", ("did you mean 'tournament'",)),
    ("unknown-crossover", GA, "name: sbx", "name: sbxx", [], "algorithm.crossover.name",
     "crossover:", ("did you mean 'sbx'", "sbx, blend, uniform")),
    ("unknown-mutation", NSGA2, "name: polynomial", "name: gauss", [],
     "algorithm.mutation.name", "mutation:", ("did you mean 'gaussian'",)),
    # blends too short for the grid, bilinear's K
    ("blend-bound-under-10-steps", GA, BLEND_FRACTIONS, "blend_bounds: [0.05, 10.0]",
     [], "family.blend_bounds[0]", "blend_bounds:", ("10 time steps", "forward differences")),
    ("blend-bound-under-10-steps-after-set", NSGA2, *BLEND_IN_SECONDS,
     ["--set", "task.steps=400"], "family.blend_bounds[0]", "blend_bounds:", ("0.5 s",)),
    ("fixed-blend-under-10-steps", RANDOM, "blend_fraction: 0.032", "blend_duration: 0.05", [],
     "family.blend_duration", "blend_duration:", ("10 time steps",)),
    ("blend-bound-over-half", GA, BLEND_FRACTIONS, "blend_bounds: [0.1, 10.5]", [],
     "family.blend_bounds[1]", "blend_bounds:", ("T/2",)),
    ("bilinear-with-K-3", GA, "name: multisegment", "name: bilinear", [], "family.via_points",
     "via_points:", ("K = 1",)),
    # NaN / inf, wrong lengths
    ("nan-angle", GA, "start_deg: [-60, 100, -20]", "start_deg: [-60, .nan, -20]", [],
     "task.start_deg[1]", "start_deg:", ("finite",)),
    ("inf-duration", GA, "duration: 20.0", "duration: .inf", [], "task.duration", "duration:",
     ("finite",)),
    ("huge-int-for-float", GA, "duration: 20.0", "duration: " + "9" * 400, [], "task.duration",
     "duration:", ("finite",)),
    ("two-end-angles", GA, "end_deg: [75, 60, 20]", "end_deg: [75, 60]", [], "task.end_deg",
     "end_deg:", ("needs 3 angles",)),
    ("short-reference", NSGA2, "  mutation:", "  hypervolume_reference: [1.25e-4]\n  mutation:",
     [], "algorithm.hypervolume_reference",
     "hypervolume_reference:", ("list of 2",)),
    ("two-torque-limits", NSGA2, "  mutation:", "  torque_limit: [1.0, 2.0]\n  mutation:", [],
     "algorithm.torque_limit", "torque_limit:", ("needs 3 values",)),
    ("empty-list", GA, "start_deg: [-60, 100, -20]", "start_deg: []", [], "task.start_deg",
     "start_deg:", ("non-empty",)),
    ("two-links-three-angles", GA, "robot: robots/paper.yaml",
     "robot: {masses: [0.1, 0.1], lengths: [0.08, 0.07]}", [], "task.start_deg", "start_deg:",
     ("needs 2 angles",)),
    # YAML itself
    ("yaml-syntax", GA, "seed: 1", "seed: [1", [], None, "task:", ("YAML syntax error",)),
    ("yaml-tab-indent", GA, "  duration: 20.0", "\tduration: 20.0", [], None, None,
     ("YAML syntax error",)),
    ("duplicate-key", GA, "seed: 1", "seed: 1\nseed: 2", [], "seed", "seed: 2",
     ("duplicate key", "first given on line")),
    ("top-level-list", None, "", "- 1\n- 2\n", [], None, None, ("mapping", "top level")),
    ("top-level-scalar", None, "", "just text\n", [], None, None, ("top level",)),
    ("two-documents", None, "", "seed: 1\n---\nseed: 2\n", [], None, "---",
     ("YAML syntax error",)),
    ("missing-robot-file", GA, "robots/paper.yaml", "robots/none.yaml", [], "robot", "robot:",
     ("none.yaml", "not found")),
    # --set and --seed
    ("set-bool-for-int", GA, "seed: 1", "seed: 1", ["--set", "algorithm.population=true"],
     "algorithm.population", None, ("expected an integer", "override")),
    ("set-unknown-key", GA, "seed: 1", "seed: 1", ["--set", "algoritm.generations=5"],
     "algoritm", None, ("did you mean 'algorithm'",)),
    ("set-out-of-range", GA, "seed: 1", "seed: 1", ["--set", "task.steps=2"], "task.steps",
     None, ("at least 3", "override task.steps")),
    ("set-robot-file-key", GA, "seed: 1", "seed: 1", ["--set", "robot.masses=[1, 0, 1]"],
     "robot.masses", None, ("positive",)),
    ("set-missing-robot-file", GA, "seed: 1", "seed: 1", ["--set", "robot=nope.yaml"],
     "robot", None, ("nope.yaml", "not found")),
    ("set-empty-key-part", GA, "seed: 1", "seed: 1", ["--set", "task..steps=3"], "override",
     None, ("empty part",)),
    ("negative-seed", GA, "seed: 1", "seed: 1", ["--seed", "-1"], "seed", None,
     ("at least 0", "--seed")),
]


@pytest.mark.parametrize("case", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_bad_run_config(tmp_path, capsys, case):
    """`search run` of a bad config: status 2 and one line naming file, key and line."""
    _, base, old, new, args, key, where, words = case
    path = setup_case(tmp_path, base, old, new)
    status = cli.main(["run", str(path), "--out", str(tmp_path / "out"), *args])
    assert status == 2
    check_one_line(capsys.readouterr().err, str(path), key, line_of(path, where), words)
    assert not (tmp_path / "out").exists()


ROBOT_CASES = [
    # (id, old, new, key, where in robots/paper.yaml, words)
    ("robot-negative-length", "lengths: [0.08, 0.07, 0.03]", "lengths: [0.08, -0.07, 0.03]",
     "robot.lengths", "lengths:", ("positive",)),
    ("robot-unknown-key", "masses:", "mass:", "robot.mass", "mass:", ("did you mean 'masses'",)),
    ("robot-lengths-count", "lengths: [0.08, 0.07, 0.03]", "lengths: [0.08, 0.07]",
     "robot.lengths", "lengths:", ("2 values for 3 masses",)),
    ("robot-syntax", "name: paper", "name: [paper", "robot", "masses:", ("YAML syntax error",)),
]


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c[0] for c in ROBOT_CASES])
def test_bad_robot_file(tmp_path, capsys, case):
    """An error inside the robot file names that file, the robot.* key and its line."""
    _, old, new, key, where, words = case
    path = setup_case(tmp_path, GA, robot=(old, new))
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    robot = tmp_path / "robots" / "paper.yaml"
    check_one_line(capsys.readouterr().err, str(robot), key, line_of(robot, where), words)


def test_missing_config_file(tmp_path, capsys):
    path = tmp_path / "nope.yaml"
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, str(path), None, None, ("file not found",))


def test_config_is_a_directory(tmp_path, capsys):
    assert cli.main(["run", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, str(tmp_path), None, None, ("directory",))


def test_binary_config(tmp_path, capsys):
    path = tmp_path / "run.yaml"
    path.write_bytes(b"\xff\xfe\x00seed: 1")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, str(path), None, None, ("UTF-8",))


def test_newline_in_a_key_stays_on_one_line(tmp_path, capsys):
    path = setup_case(tmp_path, GA, "seed: 1", 'seed: 1\n"bad\\nkey": 3')
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, str(path), None, line_of(path, '"bad'),
                   ("unknown key",))


@pytest.mark.parametrize("setting, key", [("task.start_deg=[1,2", "--set task.start_deg"),
                                          ("task.steps", "--set")])
def test_unreadable_set(tmp_path, capsys, setting, key):
    """--set text that is not KEY=VALUE, or whose value is not YAML."""
    path = setup_case(tmp_path, GA)
    assert cli.main(["run", str(path), "--set", setting, "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, "", key, None, ())


def test_unreadable_set_names_the_config_file(tmp_path, capsys):
    path = setup_case(tmp_path, GA)
    assert cli.main(["run", str(path), "--set", "task.start_deg=[1,2",
                     "--out", str(tmp_path / "out")]) == 2
    check_one_line(capsys.readouterr().err, str(path), "--set task.start_deg", None, ())


def experiment(tmp_path: Path, text: str) -> Path:
    """tmp_path/batch.yaml holding ``text``, beside run.yaml: the GA config, its blend bounds
    in s."""
    setup_case(tmp_path, GA, *BLEND_IN_SECONDS)
    path = tmp_path / "batch.yaml"
    path.write_text(text)
    return path


# (id, experiment text, file named: "batch" or "run", key, line in it (or anchor text), words)
BATCH_CASES = [
    ("unknown-key", "configs: [run.yaml]\nseed: [1, 2]\n", "batch", "seed", 2,
     ("did you mean 'seeds'",)),
    ("missing-configs", "seeds: [1]\n", "batch", "configs", None, ("required key is missing",)),
    ("missing-config-file", "configs: [run.yaml, nope.yaml]\n", "batch", "configs[1]", 1,
     ("nope.yaml", "not found")),
    ("negative-seed", "configs: [run.yaml]\nseeds: [1, -2]\n", "batch", "seeds[1]", 2,
     ("at least 0",)),
    ("repeated-seed", "configs: [run.yaml]\nseeds: [1, 1]\n", "batch", "seeds[1]", 2,
     ("distinct",)),
    ("override-not-a-list", "configs: [run.yaml]\noverrides:\n  task.steps: 400\n", "batch",
     "overrides.task.steps", 3, ("expected a list",)),
    ("override-empty", "configs: [run.yaml]\noverrides:\n  task.steps: []\n", "batch",
     "overrides.task.steps", 3, ("non-empty",)),
    ("override-bad-value", "configs: [run.yaml]\noverrides:\n  algorithm.population: [100, 1]\n",
     "batch", "overrides.algorithm.population", 3, ("value 1", "at least 2")),
    ("override-unknown-key", "configs: [run.yaml]\noverrides:\n  algoritm.generations: [5]\n",
     "batch", "overrides.algoritm.generations", 3, ("did you mean 'algorithm'",)),
    ("override-makes-blend-too-short", "configs: [run.yaml]\noverrides:\n  task.steps: [400]\n",
     "run", "family.blend_bounds[0]", "blend_bounds:",
     ("10 time steps", "batch.yaml", "task.steps=400")),
    ("empty-file", "", "batch", None, None, ("top level", "null")),
    ("yaml-syntax", "configs: [run.yaml\n", "batch", None, 2, ("YAML syntax error",)),
]


@pytest.mark.parametrize("case", BATCH_CASES, ids=[c[0] for c in BATCH_CASES])
def test_bad_experiment(tmp_path, capsys, case):
    """`search batch` of a bad experiment file: status 2, one line, nothing run."""
    _, text, named, key, where, words = case
    path = experiment(tmp_path, text)
    status = cli.main(["batch", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert status == 2
    file = path if named == "batch" else tmp_path / "run.yaml"
    check_one_line(capsys.readouterr().err, str(file), key, line_of(file, where), words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command, key, where, words", [
    ("run-unknown-key", "algorithm.crossover.etta", "crossover:", ("did you mean 'eta'",)),
    ("run-set", "task.steps", None, ("at least 3",)),
    ("run-missing", None, None, ("file not found",)),
    ("batch", "overrides.task.steps", 3, ("expected a list",)),
])
def test_real_cli(tmp_path, command, key, where, words):
    """The installed entry point: exit status 2, one line on stderr, no traceback."""
    out = tmp_path / "out"
    if command == "run-unknown-key":
        file = setup_case(tmp_path, GA, "crossover: {name: sbx", "crossover: {etta: 2, name: sbx")
        result = run_cli("run", file, "--out", out)
    elif command == "run-set":
        file = setup_case(tmp_path, GA)
        result = run_cli("run", file, "--set", "task.steps=2", "--out", out)
    elif command == "run-missing":
        file = tmp_path / "missing.yaml"
        result = run_cli("run", file, "--out", out)
    else:
        file = experiment(tmp_path, "configs: [run.yaml]\noverrides:\n  task.steps: 400\n")
        result = run_cli("batch", file, "--out", out)
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    check_one_line(result.stderr, str(file), key, line_of(file, where) if file.exists() else None,
                   words)


# ----------------------------------------------------------------------------- shipped files


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_shipped_configs_load(path):
    config, resolved = load_config(path)
    assert config.name == path.stem and resolved["name"] == path.stem


# Shipped experiments that the validation rejects, with why (an edit outside this file's reach).
KNOWN_BAD_EXPERIMENTS: dict[str, str] = {}


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=pytest.mark.xfail(strict=True, raises=ConfigError,
                                            reason=KNOWN_BAD_EXPERIMENTS[p.name]))
    if p.name in KNOWN_BAD_EXPERIMENTS else p for p in EXPERIMENTS],
    ids=[p.name for p in EXPERIMENTS])
def test_shipped_experiments_load(path):
    experiment = load_experiment(path)
    assert experiment.configs and all(Path(c).is_file() for c in experiment.configs)


@pytest.mark.parametrize("path", CONFIGS, ids=[p.name for p in CONFIGS])
def test_resolved_config_loads_back_the_same(tmp_path, path):
    """The resolved config saved beside results is itself a valid config, of the same run."""
    config, resolved = load_config(path)
    again = tmp_path / f"{path.stem}.yaml"
    again.write_text(yaml.safe_dump(resolved))
    assert load_config(again)[0] == config


def test_bilinear_holds_its_one_via_point():
    config, resolved = load_config(ROOT / "configs" / RANDOM)
    assert config.family.via_points == 1 and resolved["family"]["via_points"] == 1
    assert load_config(ROOT / "configs" / RANDOM, [("family.via_points", 1)])[0] == config


# ----------------------------------------------------------------------------- the key reference


def field_paths(cls: type, prefix: str) -> list[str]:
    """Every key path of a config dataclass, as describe_keys writes them."""
    hints = typing.get_type_hints(cls)
    paths = []
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}" if prefix else f.name
        paths.append(path)
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            # the three operators share one table
            nested = "algorithm.<operator>" if hint.__name__ == "OperatorConfig" else path
            paths += field_paths(hint, nested)
    return paths


def test_describe_keys_mentions_every_field():
    text = describe_keys()
    paths = field_paths(RunConfig, "") + field_paths(ExperimentConfig, "experiment")
    assert len(paths) > 50
    missing = [p for p in paths if f"`{p}`" not in text]
    assert not missing, f"describe_keys() lacks {missing}"


# ----------------------------------------------------------------------------- property test


def _all_keys(cls: type, prefix: str = "") -> list[str]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}" if prefix else f.name
        out.append(path)
        if dataclasses.is_dataclass(hints[f.name]):
            out += _all_keys(hints[f.name], path)
    return out


DOTTED = _all_keys(RunConfig)
NAMES = sorted({p.rsplit(".", 1)[-1] for p in DOTTED})
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10), st.integers(-10**6, 10**6),
    st.integers(min_value=2**64, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=10),
    st.sampled_from(["robots/paper.yaml", "tournament", "best", "sbx", "blend", "uniform",
                     "gaussian", "polynomial", "bilinear", "multisegment", "random", "ga",
                     "nsga2", "search", "table1", "", "1e-4", "nope.yaml", ".", "a/b"]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(NAMES) | st.text(max_size=6), inner,
                                            max_size=3)),
    max_leaves=8)


def _slots(node, out):
    """(container, key) of every value, and every mapping (key None), under node."""
    if isinstance(node, dict):
        out.append((node, None))
        for key, value in node.items():
            out.append((node, key))
            _slots(value, out)
    elif isinstance(node, list):
        for index, value in enumerate(node):
            out.append((node, index))
            _slots(value, out)
    return out


def _mutate(doc, draw):
    slots = _slots(doc, [])
    kind = draw(st.sampled_from(["delete", "insert", "replace", "replace", "root"]))
    values = [s for s in slots if s[1] is not None]
    if kind == "root" or not slots:
        return draw(VALUES)
    if kind == "insert" or not values:
        mapping = draw(st.sampled_from([s[0] for s in slots if s[1] is None] or [{}]))
        mapping[draw(st.sampled_from(NAMES) | st.text(max_size=8))] = draw(VALUES)
        return doc
    container, key = draw(st.sampled_from(values))
    if kind == "delete":
        del container[key]
    else:
        container[key] = draw(VALUES)
    return doc


WORK = Path(tempfile.mkdtemp(prefix="config-errors-"))
(WORK / "robots").mkdir()
shutil.copy(ROBOT, WORK / "robots" / "paper.yaml")
atexit.register(shutil.rmtree, WORK, ignore_errors=True)


@settings(max_examples=200, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_configs_load_or_raise_config_error(data):
    """Any mutation of a shipped config loads, or raises ConfigError; nothing else escapes."""
    source = data.draw(st.sampled_from(CONFIGS), label="config")
    doc = yaml.safe_load(source.read_text())
    if data.draw(st.booleans(), label="inline robot"):
        doc["robot"] = yaml.safe_load(ROBOT.read_text())
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        doc = _mutate(doc, data.draw)
    overrides = data.draw(st.lists(st.tuples(st.sampled_from(DOTTED) | st.text(max_size=8),
                                             VALUES), max_size=2), label="overrides")
    path = WORK / "mutated.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        config, resolved = load_config(path, overrides)
    except ConfigError as error:
        assert "\n" not in str(error)
        return
    assert isinstance(config, RunConfig) and isinstance(resolved, dict)
    assert all(math.isfinite(v) for v in config.task.start_deg + config.task.end_deg)
