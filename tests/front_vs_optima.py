"""How near the optimum a front config is on the reference tasks: run it with only ``robot`` and
``task`` changed and divide its front by the collocation optima of ``tests/data/optima/``.

For each case (a reference JSON written by ``tests/collocation.py --json``, whose ``config``
names the robot and task) the front config (default ``configs/paper_spline_front.yaml``) is
written with that robot and task into a temporary folder, run with ``search run``, and its
``pareto.csv`` compared with the reference:

* lowest W / the reference's min W (``min_work.work_J``, the mesh's value);
* lowest peak / the reference's min peak torque;
* at each of the reference's peak limits P_k: the least W of the front within P_k, divided by
  the optimum there (``inf``: no front point within P_k);
* the same against the reference motions' exact re-evaluations (``exact_work_J`` at
  ``exact_peak_Nm``: what those motions achieve between the mesh's points too), printed as a
  second line "exact": where a motion's torque overshoots between the mesh's points (with
  gravity, by up to 7.5 %), the mesh values are no motion's, and a front is judged against
  both.

A third line, "between nodes", says how far the front's torques pass its peaks between the
family's nodes: every front point's motion on the run's finer grid (``refine_factor`` times the
task's, exact states: ``Problem.evaluate(..., refine=...)``, as the run's own
``lowest_peak_fine_grid``), the largest of (sampled peak / the front's peak) over the points,
and the lowest sampled peak over the reference's min peak.

The reference values are the collocation mesh's, best local optima found: upper bounds on the
true optima, within about 1-4 % of their grid-refined values (see ``tests/collocation.py``). The
wall time is the whole ``search run`` (search, figures, report), so say the load with it.

Command (from the repository's root):

    python tests/front_vs_optima.py [CASE ...] [--front CONFIG] [--set key=value ...]
                                    [--keep DIR] [--json]

CASE: a name in ``tests/data/optima`` (``paper_spline_cmaes``, ``two_link_front``, ...; default:
all of them) or in ``tests/data/optima/unconverged`` (``paper_vertical_front``: see its README),
or the path of any reference JSON (a held-out case of your own).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from search.runs.bench_slp import with_case

ROOT = Path(__file__).resolve().parent.parent
OPTIMA = ROOT / "tests" / "data" / "optima"


def case_config(front: dict, reference: dict) -> dict:
    """The front config with the robot and task of the reference's config (paths absolute)."""
    return with_case(front, ROOT / reference["config"])


def ratios(front: np.ndarray, reference: dict, exact: bool = False) -> dict:
    """Ratios of a front (F, 2) of (W J, peak Nm) to the reference optima: their mesh values,
    or (``exact``) their motions' exact re-evaluations."""
    work, peak = ("exact_work_J", "exact_peak_Nm") if exact else ("work_J", "peak_Nm")
    at_peak = []
    for point in reference["front"]:
        if not point.get("success", True):
            continue
        limit = point[peak] if exact else point["peak_limit_Nm"]
        inside = front[front[:, 1] <= limit * (1 + 1e-9), 0]
        at_peak.append(float(inside.min() / point[work]) if inside.size else math.inf)
    return {"lowest_work": float(front[:, 0].min() / reference["min_work"][work]),
            "lowest_peak": float(front[:, 1].min() / reference["min_peak"][peak]),
            "at_peak": at_peak, "points": int(len(front))}


def between_nodes(run_folder: Path, reference: dict) -> dict:
    """The front's torques between the family's nodes (see the module): ``overshoot``, the
    largest sampled peak / front peak - 1 over the front's points, and ``lowest_peak``, the
    lowest sampled peak over the reference's min peak (mesh)."""
    from search.results.reader import load_run
    run = load_run(run_folder)
    sampled = run.problem.evaluate(run.front_genes, refine=run.config.refine_factor)
    sampled = sampled.evaluation.max_peak_torque
    return {"overshoot": float(np.max(sampled / run.front[:, 1]) - 1),
            "lowest_peak": float(sampled.min() / reference["min_peak"]["peak_Nm"])}


def reference_path(name: str) -> Path:
    """A case's reference JSON: a path, or a name in ``OPTIMA`` or its ``unconverged``."""
    for path in (OPTIMA / f"{name}.json", OPTIMA / "unconverged" / f"{name}.json", Path(name)):
        if path.is_file():
            return path
    raise SystemExit(f"front_vs_optima: no reference {name!r} (a name in {OPTIMA} or a path)")


def run_case(name: str, front_config: dict, overrides: list[str], keep: str | None) -> dict:
    path = reference_path(name)
    name = path.stem
    reference = json.loads(path.read_text())
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(keep or scratch)
        folder.mkdir(parents=True, exist_ok=True)
        config = folder / f"{name}.yaml"
        config.write_text(yaml.safe_dump(case_config(front_config, reference), sort_keys=False))
        out = folder / f"{name}_run"
        command = [sys.executable, "-m", "search", "run", str(config), "--out", str(out),
                   "--quiet"]
        for text in overrides:
            command += ["--set", text]
        began = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
        seconds = time.perf_counter() - began
        if done.returncode:
            return {"case": name, "error": done.stderr.strip().splitlines()[-1:]}
        front = np.loadtxt(out / "pareto.csv", delimiter=",", skiprows=1, usecols=(0, 1),
                           ndmin=2)
        between = between_nodes(out, reference)
    return {"case": name, **ratios(front, reference), "seconds": round(seconds, 1),
            "load": float(os.getloadavg()[0]), "exact": ratios(front, reference, exact=True),
            "between_nodes": between}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tests/front_vs_optima.py", description=__doc__.split(
        "\n\n")[0])
    parser.add_argument("cases", nargs="*", help="reference names (default: all)")
    parser.add_argument("--front", default="configs/paper_spline_front.yaml")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--keep", help="write the case configs and runs into this folder")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    names = args.cases or sorted(path.stem for path in OPTIMA.glob("*.json"))
    front_config = yaml.safe_load((ROOT / args.front).read_text())
    for name in names:
        row = run_case(name, front_config, args.set, args.keep)
        if args.json or "error" in row:
            print(json.dumps(row), flush=True)
            continue
        for label, part, tail in ((row["case"], row, f"  {row['points']} points, "
                                   f"{row['seconds']:.0f} s, load {row['load']:.1f}"),
                                  ("  exact", row["exact"], "")):
            worst = max(part["at_peak"], default=math.nan)
            print(f"{label:20s} lowest W {part['lowest_work']:.3f}  lowest peak "
                  f"{part['lowest_peak']:.3f}  W at peak "
                  + " ".join(f"{x:.3f}" for x in part["at_peak"])
                  + f"  (worst {worst:.3f}){tail}", flush=True)
        between = row["between_nodes"]
        print(f"  between nodes      torques up to {100 * between['overshoot']:.1f} % over the "
              f"front's peaks; lowest peak sampled {between['lowest_peak']:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
