"""``search reproduce``: the curated results in ``results/paper/``, from one command.

Runs the Table 1 job and the ``experiments/paper_algorithms.yaml`` batch (random search, GA and
NSGA-II on the paper's task, 5 seeds each), draws their figures and writes an index. Only the
small files (tables, reports, PNG figures) are meant to be committed; ``.gitignore`` leaves out
the per-run directories.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from .batch import run_batch
from .config import load_config, load_experiment
from .results import ResultsExistError, RunDirectory, atomic_write_text
from .table1 import run_table1

ROOT = Path(__file__).resolve().parents[1]
TABLE1_CONFIG = ROOT / "configs" / "paper_table1.yaml"
EXPERIMENT = ROOT / "experiments" / "paper_algorithms.yaml"


def reproduce(out: Path, jobs: int = 2, force: bool = False, progress: bool = True) -> Path:
    """Regenerate the curated paper results into ``out``; returns the index file."""
    mine = [out / "table1", out / "algorithms", out / "README.md"]
    if any(path.exists() for path in mine):
        if not force:
            raise ResultsExistError(f"{out}: results exist already; pass --force to replace "
                                    f"them, or choose another --out")
        for path in mine:  # only what reproduce writes, never anything else in OUT
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
    from .plots import plot_batch, plot_table1

    config, resolved = load_config(TABLE1_CONFIG)
    run_table1(config, resolved, RunDirectory(out / "table1"))
    plot_table1(out / "table1")
    summaries = run_batch(load_experiment(EXPERIMENT), out / "algorithms", jobs=jobs,
                          progress=progress)
    plot_batch(out / "algorithms")
    index = out / "README.md"
    atomic_write_text(index, "\n".join([
        "# Curated results: the paper's task",
        "",
        "Regenerate with `search reproduce --force` (under a minute on 2 cores).",
        "",
        "* [Table 1, reproduced](table1/report.md): the paper's four techniques, ours beside "
        "the published values.",
        f"* [Random search, GA and NSGA-II](algorithms/report.md): {len(summaries)} runs of "
        "`experiments/paper_algorithms.yaml`, with the Pareto fronts and convergence "
        "figures.",
        "",
    ]))
    return index
