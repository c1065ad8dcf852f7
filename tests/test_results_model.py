"""One results model: a command reads each file of a results folder at most once.

An audit hook (``sys.addaudithook``, event ``open``) counts every opening for reading of a file
under the folder a command writes or draws. Hooks cannot be removed, so one is installed for
the session and counts only inside :func:`reads_under`.
"""
from __future__ import annotations

import contextlib
import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from search import cli

ROOT = Path(__file__).resolve().parents[1]

_WATCH: list[tuple[Path, Counter]] = []
_LAST: list[tuple] = [()]


def _read_only(mode, flags) -> bool:
    if isinstance(mode, str):       # io.open / FileIO: "r", "rb", ...
        return not any(c in mode for c in "wax+")
    if isinstance(flags, int):      # os.open: a mode of None
        return flags & (os.O_WRONLY | os.O_RDWR) == 0
    return False


def _hook(event: str, args: tuple) -> None:
    if event != "open" or not _WATCH or not args or args[0] is None:
        return
    path, mode, flags = (tuple(args) + (None, None))[:3]
    if isinstance(path, int):
        return
    try:
        path = Path(os.fsdecode(path)).absolute()
    except (TypeError, ValueError):
        return
    previous, _LAST[0] = _LAST[0], (path, mode)
    # open(path, opener=os.open) audits twice: FileIO's event, then os.open's (mode None).
    if mode is None and previous and previous[0] == path and previous[1] is not None:
        return
    if not _read_only(mode, flags):
        return
    for root, counts in _WATCH:
        if root in path.parents and path.is_file():
            counts[path.relative_to(root).as_posix()] += 1


sys.addaudithook(_hook)


@contextlib.contextmanager
def reads_under(root: Path):
    """Within the block, count the files under ``root`` opened for reading, by relative path."""
    counts: Counter = Counter()
    entry = (Path(root).absolute(), counts)
    _WATCH.append(entry)
    try:
        yield counts
    finally:
        _WATCH.remove(entry)


def _twice(counts: Counter) -> dict[str, int]:
    return {name: n for name, n in counts.items() if n > 1}


def test_the_hook_counts_a_second_read(tmp_path):
    """The hook sees both kinds of opening the project uses (pathlib and os.open)."""
    from search.results.files import read_text
    (tmp_path / "a.txt").write_text("x")
    with reads_under(tmp_path) as counts:
        read_text(tmp_path / "a.txt")
        (tmp_path / "a.txt").read_text()
        with open(tmp_path / "a.txt", "a"):
            pass
    assert counts == {"a.txt": 2}


SMALL = ["--set", "task.steps=400", "--set", "algorithm.population=8", "--quiet"]


@pytest.mark.parametrize("config, budget", [
    ("paper_ga_multisegment.yaml", ["--set", "algorithm.generations=2",
                                    "--set", "family.blend_bounds=[0.5,10.0]"]),
    ("paper_cmaes_spline.yaml", ["--set", "algorithm.evaluations=48",
                                 "--set", "plots=false"]),
])
def test_a_run_reads_each_of_its_files_at_most_once(tmp_path, capsys, config, budget):
    out = tmp_path / "run"
    with reads_under(tmp_path) as counts:
        assert cli.main(["run", str(ROOT / "configs" / config), "--out", str(out),
                         *SMALL, *budget]) == 0
    assert _twice(counts) == {}, counts
    assert (out / "report.html").exists() == ("plots=false" not in budget)

    with reads_under(out) as counts:
        assert cli.main(["plot", str(out), "--quiet", "--no-animation"]) == 0
    assert (out / "plots" / "pareto.png").exists() and (out / "report.html").exists()
    assert counts["pareto.csv"] == counts["config.yaml"] == counts["best.json"] == 1
    assert _twice(counts) == {}, counts


def test_a_table1_run_reads_each_of_its_files_at_most_once(tmp_path, capsys):
    out = tmp_path / "t1"
    with reads_under(tmp_path) as counts:
        assert cli.main(["run", str(ROOT / "configs" / "paper_table1.yaml"), "--out", str(out),
                         "--set", "task.steps=400", "--quiet"]) == 0
    assert (out / "report.md").exists()
    assert _twice(counts) == {}, counts
    assert "| linear |" in capsys.readouterr().out     # table1.md, printed from memory


def test_a_batch_reads_each_file_at_most_once(tmp_path, capsys):
    experiment = tmp_path / "tiny.yaml"
    experiment.write_text(
        f"configs:\n  - {ROOT / 'configs' / 'paper_ga_multisegment.yaml'}\n"
        "seeds: [1, 2]\noverrides:\n  task.steps: [400]\n  family.blend_bounds: [[0.5, 10.0]]\n"
        "  algorithm.generations: [2]\n  algorithm.population: [8]\n"
        "  plots: [false]\n")
    out = tmp_path / "batch"
    with reads_under(tmp_path) as counts:
        assert cli.main(["batch", str(experiment), "--out", str(out), "--quiet"]) == 0
    assert (out / "plots" / "batch_pareto.png").exists()
    assert counts["summary.md"] <= 1 and _twice(counts) == {}, counts

    with reads_under(tmp_path) as counts:
        assert cli.main(["plot", str(out), "--runs", "--quiet", "--no-animation"]) == 0
    runs = [p for p in counts if p.endswith("/pareto.csv")]
    assert len(runs) == 2
    assert _twice(counts) == {}, counts


def test_the_run_returns_the_model_the_figures_use(tmp_path):
    """search.run's result is the folder's model: the same arrays as the folder read back."""
    import search
    from search.results.reader import Run, load_run
    out = tmp_path / "run"
    result = search.run(ROOT / "configs" / "paper_ga_multisegment.yaml", out, progress=False,
                        plots=False, overrides={"task.steps": 400, "algorithm.population": 8,
                                                "algorithm.generations": 2,
                                                "family.blend_bounds": [0.5, 10.0]})
    assert isinstance(result, Run)
    again = load_run(out)
    np.testing.assert_array_equal(result.front_objectives, again.front)
    np.testing.assert_array_equal(result.front_genomes, again.front_genes)
    np.testing.assert_array_equal(result.best_genome, again.best_genome)
    assert result.best == again.best and result.manifest == again.manifest
    assert result.config == again.config and result.config_text == again.config_text
    assert result.convergence.keys() == again.convergence.keys()
    for column, values in result.convergence.items():
        np.testing.assert_array_equal(values, again.convergence[column])
    assert result.summary["best_work"] == result.best["total_work"] > 0


def test_a_run_builds_its_family_and_parses_its_config_once(tmp_path, monkeypatch):
    """One `search run`: the config is loaded once and the family built once (the size check,
    the problem and the figures share it)."""
    import dataclasses

    from search.config import loading
    from search.trajectories import registry

    builds = []
    entry = registry.FAMILIES["multisegment"]

    def counted(section):
        builds.append(section)
        return entry.build(section)

    monkeypatch.setitem(registry.FAMILIES, "multisegment", dataclasses.replace(entry,
                                                                              build=counted))
    loads = []
    load_config = loading.load_config
    from search.runs import runner
    for module in (cli, runner):
        monkeypatch.setattr(module, "load_config",
                            lambda *args, **kwargs: loads.append(1) or load_config(*args, **kwargs))
    assert cli.main(["run", str(ROOT / "configs" / "paper_ga_multisegment.yaml"),
                     "--out", str(tmp_path / "run"), "--quiet",
                     "--set", "algorithm.population=8", "--set", "algorithm.generations=1",
                     ]) == 0
    assert len(builds) == 1 and len(loads) == 1
