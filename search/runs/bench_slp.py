"""Timings of slp's linear programs (``search bench --slp N``).

The front method (``configs/paper_spline_front.yaml``: the dense family, ``slp``) on another
config's arm and task (by default the 4-link example's, ``configs/four_link_front.yaml``: 4 links,
a payload, joint and torque limits), as ``tests/front_vs_optima.py`` runs it: its first N
programs (each one generation: a candidate and its forward differences, grouped), from
the lowest-work stage on. Each program's time is split into the linear program (building it and
HiGHS's dual simplex, :func:`search.algorithms.linear_programs.solve_step`), the evaluation of its
generation (``Problem.evaluate_with_nodes``: the compiled states, dynamics and node values) and
the rest of ``tell`` (the linearisation, the merit, the stage machine). slp draws nothing at
random: the merit it ends on is the same on every machine and is printed as a check that two
timings compare the same work.

The first programs of a run are the costliest (the first is solved from no basis): compare
timings of the same N only.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import yaml
from threadpoolctl import threadpool_limits

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: The method timed, and the config whose robot and task it is timed on.
FRONT_CONFIG, CASE_CONFIG = CONFIGS / "paper_spline_front.yaml", CONFIGS / "four_link_front.yaml"


def with_case(method: dict, case: Path) -> dict:
    """A config (as data) with the ``robot`` and ``task`` of the config file ``case``, the
    robot's file paths made absolute (they are relative to the case's folder)."""
    other = yaml.safe_load(Path(case).read_text())
    robot = other["robot"]
    if isinstance(robot, str):
        robot = str((Path(case).parent / robot).resolve())
    elif isinstance(robot, dict) and "urdf" in robot:
        robot = {**robot, "urdf": str((Path(case).parent / robot["urdf"]).resolve())}
    return {**method, "robot": robot, "task": other["task"]}


def slp_config(front: Path = FRONT_CONFIG, case: Path = CASE_CONFIG, overrides: tuple = ()):
    """The front config with the case's ``robot`` and ``task``, as a validated run config.

    Raises:
        ConfigError: either file is not a valid config (named, with its key).
    """
    from search.config import load_config
    load_config(case)                         # a bad case is refused by name, with its key
    text = yaml.safe_dump(with_case(yaml.safe_load(Path(front).read_text()), case))
    return load_config(front, list(overrides), text=text)[0]


def run_slp_benchmark(programs: int = 120, front: Path = FRONT_CONFIG, case: Path = CASE_CONFIG,
                      overrides: tuple = (), say: Callable[[str], None] | None = None) -> dict:
    """Time slp's first ``programs`` programs on the case's arm and task (see the module).

    Returns:
        ``programs`` (run), ``genes`` D, ``seconds`` (wall, all of it), ``lp_seconds``,
        ``evaluation_seconds`` and ``rest_seconds`` (their sum is ``seconds``, to the timer's
        grain), ``simplex_iterations`` (all programs), ``stages`` finished, ``merit`` (the
        stage's objective at its x, the check value) and ``case`` (the case config's name).
    """
    from search.algorithms import ALGORITHMS
    from search.config.build import build_problem
    from search.runs.runner import direction_arguments, evaluate_for
    config = slp_config(front, case, overrides)
    problem = build_problem(config)
    algorithm = ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                  problem.initial_genome(smooth=True),
                                  **direction_arguments(problem))
    solver, lp = algorithm.solver, {"seconds": 0.0, "iterations": 0}
    solve = solver.solve

    def timed_solve(*args, **kwargs):   # this instance's solver only: no global patch
        began = time.perf_counter()
        try:
            return solve(*args, **kwargs)
        finally:
            lp["seconds"] += time.perf_counter() - began
            lp["iterations"] += int(solver._solver.getInfo().simplex_iteration_count)

    solver.solve = timed_solve
    evaluate_for(algorithm, problem, algorithm.ask()[:2])   # compile or load the kernels first
    if say is not None:
        say(f"bench: {programs} slp programs on {Path(case).name}'s arm and task "
            f"({problem.n_genes} genes)...")
    evaluation, told, began = 0.0, 0, time.perf_counter()
    # BLAS on one thread, as in a run's loop (``runner``): on 2 cores its threads made the
    # joint-limit check's small products 20 times slower (4 against 0.2 ms)
    with threadpool_limits(limits=1, user_api="blas"):
        while told < programs and not algorithm.done:
            genomes = algorithm.ask()
            start = time.perf_counter()
            objectives = evaluate_for(algorithm, problem, genomes)
            evaluation += time.perf_counter() - start
            algorithm.tell(genomes, objectives)
            told += 1
    seconds = time.perf_counter() - began
    value = algorithm.model["work" if algorithm.stage.kind == "work" else "peak"]
    return {"programs": told, "genes": problem.n_genes, "seconds": seconds,
            "lp_seconds": lp["seconds"], "evaluation_seconds": evaluation,
            "rest_seconds": seconds - lp["seconds"] - evaluation,
            "simplex_iterations": lp["iterations"], "stages": len(algorithm.results),
            "merit": float(value), "case": Path(case).name}


def format_slp_benchmark(result: dict) -> str:
    """The result as a few lines of text."""
    n = max(result["programs"], 1)
    per = {name: 1e3 * result[f"{name}_seconds"] / n for name in ("lp", "evaluation", "rest")}
    return (f"slp on {result['case']}'s arm and task, {result['genes']} genes: "
            f"{result['programs']} programs in {result['seconds']:.2f} s "
            f"({result['programs'] / result['seconds']:.1f} programs/s)\n"
            f"  per program: linear program {per['lp']:.1f} ms "
            f"({result['simplex_iterations'] / n:.0f} simplex iterations), "
            f"evaluation {per['evaluation']:.1f} ms, rest {per['rest']:.1f} ms\n"
            f"  {result['stages']} stages finished; check value {result['merit']:.12g}\n")
