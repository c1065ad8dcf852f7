"""The Table 1 job (``job: table1``): the paper's four techniques computed on its task
(:mod:`search.trajectories.paper_table`), written beside the published values as CSV and
Markdown into a results folder."""
from __future__ import annotations

import numpy as np

from search.dynamics import paper
from search.results.folder import RunDirectory
from search.results.files import atomic_write_text, csv_dicts, write_csv
from search.results.reader import Table1Run, curated
from search.trajectories.paper_table import compute_table1


def _heading(column: str) -> str:
    """A Table 1 column as the paper prints it: ``max_G1`` is max Γ1."""
    return column.replace("max_G", "max Γ")


def table1_markdown(rows: dict[str, tuple[float, ...]], blend_duration: float,
                    steps: int) -> str:
    """Ours, the paper's and the relative deviation, cell by cell, each figure to three
    significant digits in one notation (the paper's), so columns compare at a glance."""
    columns = paper.TABLE1_COLUMNS
    lines = [
        "# Table 1 of Dumitriu et al. (2018), reproduced",
        "",
        f"Computed by `search` with the paper's forward differences on N = {steps} steps; linear "
        f"and bilinear blends of {blend_duration} s. Works in J, torques in Nm. Each cell: ours / "
        "paper's (relative deviation).",
        "",
        "| technique | " + " | ".join(_heading(column) for column in columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    notes = []
    for technique, ours in rows.items():
        cells = []
        published = paper.TABLE1.get(technique)
        for column, value in zip(columns, ours):
            if published is None:
                cells.append(f"{value:.2e}")
                continue
            reference = published[columns.index(column)]
            cell = f"{value:.2e} / {reference:.2e} ({(value - reference) / reference:+.1%})"
            note = paper.TABLE1_NOTES.get((technique, column))
            if note:
                notes.append(note)
                cell += f" [{len(notes)}]"
            cells.append(cell)
        lines.append(f"| {technique} | " + " | ".join(cells) + " |")
    lines.append("")
    for number, note in enumerate(notes, 1):
        lines.append(f"[{number}] {note[0].upper()}{note[1:]}.")
    return "\n".join(lines) + "\n"


def run_table1(config, resolved: dict, run_dir: RunDirectory) -> Table1Run:
    """The ``job: table1`` run: writes table1.csv and table1.md into ``run_dir``; returns the
    folder's model, made of what was written."""
    robot, task = config.robot_model(), config.task_model()
    midpoint = np.radians(config.table1.bilinear_midpoint_deg)
    run_dir.start(resolved, config.seed)
    rows = compute_table1(robot, task, config.table1.blend_duration, midpoint)
    text = write_csv(run_dir.file("table1.csv"), ("technique",) + paper.TABLE1_COLUMNS,
                     [(technique,) + values for technique, values in rows.items()])
    markdown = table1_markdown(rows, config.table1.blend_duration, task.steps)
    atomic_write_text(run_dir.file("table1.md"), markdown)
    run_dir.finish()
    return Table1Run(run_dir.path, config, csv_dicts(text), markdown,
                     curated=curated(run_dir.path), manifest=run_dir.manifest())
