"""``search reproduce``: the curated results in ``results/paper/``, from one command.

Runs the Table 1 job and the ``experiments/paper_algorithms.yaml`` batch (random search, GA and
NSGA-II on the paper's task, 5 seeds each), draws their figures and writes an index. Only the
small files (tables, reports, PNG figures) are meant to be committed; ``.gitignore`` leaves out
the per-run directories.
"""
from __future__ import annotations

import sys
from pathlib import Path

from search.runs.batch import run_batch
from search.config import ConfigError, load_config, load_experiment
from search.results.folder import RunDirectory
from search.results.files import atomic_write_text

ROOT = Path(__file__).resolve().parents[2]
TABLE1_CONFIG = ROOT / "configs" / "paper_table1.yaml"
NSGA2_CONFIG = ROOT / "configs" / "paper_nsga2.yaml"
EXPERIMENT = ROOT / "experiments" / "paper_algorithms.yaml"


def reproduce(out: Path, jobs: int = 2, force: bool = False, progress: bool = True,
              resume: bool = False) -> Path:
    """Regenerate the curated paper results into ``out``; returns the index file.

    ``out`` is a folder of kind ``reproduce``: ``--force`` replaces it only when everything in
    it was written by this project (see ``results.RunDirectory``); ``resume`` continues an
    earlier, unfinished one: finished parts are kept, the Table 1 run and the NSGA-II run
    resumed from their checkpoints, the batch as ``search batch --resume`` does.

    Raises:
        ConfigError: ``force`` and ``resume`` together.
    """
    from search.figures.draw import draw
    from search.figures.style import say_stderr
    from search.runs.runner import Interrupted, run

    if force and resume:
        raise ConfigError(None, "--resume", "and --force exclude each other: --resume keeps "
                          "what is there, --force replaces it")
    with RunDirectory(out, kind="reproduce", force=force, resume=resume) as folder:
        folder.start(None, None)
        config, _ = load_config(TABLE1_CONFIG)
        try:
            # it says what it does
            run(config, folder.path / "table1", progress=progress, resume=folder.resumed)
            # One NSGA-II run with its own figures and front explorer (report.html).
            run(NSGA2_CONFIG, folder.path / "nsga2", progress=progress, resume=folder.resumed)
        except Interrupted as error:
            folder.finish(status="interrupted")
            raise Interrupted(f"{str(error).partition('; continue')[0]}; continue with "
                              f"`search reproduce --out {folder.path} --resume`") from None
        summaries = run_batch(load_experiment(EXPERIMENT), folder.path / "algorithms",
                              jobs=jobs, progress=progress, resume=folder.resumed)
        if progress:
            print(f"search: the batch of {len(summaries)} runs is done", file=sys.stderr,
                  flush=True)
        draw(folder.path / "algorithms", say=say_stderr if progress else None)
        index = folder.path / "README.md"
        atomic_write_text(index, "\n".join([
            "# Curated results: the paper's task",
            "",
            "Regenerate with `search reproduce --force` (under a minute on 2 cores).",
            "",
            "* [Table 1, reproduced](table1/report.md): the paper's four techniques, ours beside "
            "the published values.",
            "* [NSGA-II, one run](nsga2/report.md) of `configs/paper_nsga2.yaml`, and its "
            "[front explorer](nsga2/report.html) (open it in a browser: hover and click the "
            "front).",
            f"* [Random search, GA and NSGA-II](algorithms/report.md): {len(summaries)} runs of "
            "`experiments/paper_algorithms.yaml`, with the Pareto fronts and convergence "
            "figures.",
            "",
        ]))
        failed = [str(Path(s["out"]).relative_to(folder.path)) for s in summaries
                  if s["status"] != "completed"]
        folder.finish(**({"status": "failed", "failed": failed} if failed else {}))
    return index
