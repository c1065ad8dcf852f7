"""The ``search`` command line: run, batch, evaluate, plot, bench, keys.

Bad input (config, trajectory file, existing results) ends with a one-line message and exit
status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from search.config import ConfigError, load_config, parse_override
from search.dynamics.bound import BoundNotApplicable
from search.results.reader import ResultsDirError
from search.runs.checkpoint import CheckpointError
from search.results.files import DamagedFileError, finite_json, read_text, tool_version
from search.results.folder import ResultsExistError
from search.results.trajectory_csv import InputError

USAGE_ERRORS = (ConfigError, InputError, ResultsExistError, ResultsDirError, CheckpointError,
                DamagedFileError, BoundNotApplicable)


def _cmd_run(args: argparse.Namespace) -> int:
    from search.runs.runner import run
    try:
        overrides = [parse_override(text) for text in args.set or []]
    except ConfigError as error:
        raise ConfigError(args.config, error.key, error.message) from None
    config, resolved = load_config(args.config, overrides, seed=args.seed)
    out = Path(args.out) if args.out else None
    result = run(config, out, force=args.force, resume=args.resume, progress=not args.quiet,
                 plots=False if args.no_plots else None, source=args.config, resolved=resolved)
    if result.job == "table1":
        print(result.markdown)
    else:
        print(json.dumps(finite_json(result.summary), indent=2))
    print(f"results in {result.path}")
    return 0


#: Figure formats ``search evaluate --plot`` writes, by the name's suffix (none: png).
PLOT_FORMATS = ("png", "svg", "pdf")


def _new_file(text: str, option: str) -> Path:
    """The file an output option names, refused unless it can be made new: never an existing
    file (a symlink, dangling or not, counts), a folder, or a name in a missing folder.

    Raises:
        InputError: naming the option, the file and why.
    """
    if not text.strip():
        raise InputError(f"{option}: an empty file name")
    path = Path(text)
    if text.endswith(("/", os.sep)) or path.is_dir():
        raise InputError(f"{option} {text}: is a folder; give a file name")
    if os.path.lexists(path):
        what = "a symlink" if path.is_symlink() else "a file"
        raise InputError(f"{option} {path}: exists already ({what}); remove it or choose "
                         f"another name")
    if not path.parent.is_dir():
        raise InputError(f"{option} {path}: the folder {path.parent} does not exist")
    return path


def _plot_file(text: str) -> tuple[Path, str]:
    """The file ``--plot`` writes, and its format: the name's suffix (png, svg, pdf, any case),
    or ``.png`` added when it has none."""
    if not text.strip() or text.endswith(("/", os.sep)) or Path(text).is_dir():
        return _new_file(text, "--plot"), "png"      # which refuses it
    suffix = Path(text).suffix.lower().lstrip(".")
    if not suffix:
        return _new_file(text + ".png", "--plot"), "png"
    if suffix not in PLOT_FORMATS:
        raise InputError(f"--plot {text}: unknown figure format '.{suffix}'; the name must end "
                         f"in {', '.join('.' + f for f in PLOT_FORMATS)} (none: .png is added)")
    return _new_file(text, "--plot"), suffix


def _create(target: Path, write) -> None:
    """Make the new file ``target``: ``write(folder)`` writes it into a private folder beside
    it and returns its path; it is then linked into place, which never replaces a file that
    appeared meanwhile.

    Raises:
        InputError: when ``target`` exists by then.
    """
    import errno
    import shutil
    import tempfile
    scratch = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name[:64]}.",
                                    suffix=".tmp"))
    try:
        made = write(scratch)
        try:
            try:
                os.link(made, target)
            except OSError as error:  # a file system without hard links: an exclusive create
                if isinstance(error, FileExistsError) or error.errno not in (
                        errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS):
                    raise
                with open(target, "xb") as stream:
                    stream.write(made.read_bytes())
        except FileExistsError:
            raise InputError(f"{target}: exists already; remove it or choose another "
                             f"name") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from search.config import load_robot
    from search.dynamics.inverse import evaluate
    from search.dynamics.arm import Arm
    from search.results.trajectory_csv import read_trajectory_csv

    # Every output as the file it will be: checked before anything is computed.
    history = _new_file(args.history, "--history") if args.history is not None else None
    plot, plot_format = _plot_file(args.plot) if args.plot is not None else (None, None)
    if history is not None and plot is not None and (
            os.path.realpath(history) == os.path.realpath(plot)):
        raise InputError(f"--history and --plot name the same file {plot}; give two names")
    robot = load_robot(args.robot) if args.robot else Arm.paper()
    q, dt = read_trajectory_csv(args.trajectory, robot.n_joints)
    from search.dynamics import rne_kernels
    from search.figures.style import say_stderr
    rne_kernels.prepare(robot, say_stderr)   # a spatial arm's first compile is announced
    result = evaluate(q[None], dt, robot)
    report = {f"W{i + 1}": float(w) for i, w in enumerate(result.work[0])}
    report["W"] = float(result.total_work[0])
    report.update({f"max_G{i + 1}": float(p) for i, p in enumerate(result.peak_torque[0])})
    report.update({"dt": dt, "samples": int(q.shape[0])})
    if not all(math.isfinite(v) for v in report.values()):
        bad = ", ".join(k for k, v in report.items() if not math.isfinite(v))
        raise InputError(f"{args.trajectory}: {bad} not finite (time step {dt:.3g} s): the "
                         f"trajectory is outside what double precision can evaluate")
    if np.abs(q).max() > 4 * math.pi:
        print(f"search: warning: {args.trajectory}: angles up to {np.abs(q).max():.4g}: the "
              f"columns are read in rad; were they written in degrees?", file=sys.stderr)
    if history is not None or plot is not None:
        from search.dynamics.inverse import sampled_history
        histories = sampled_history(q[None], dt, robot)
    if history is not None:
        from search.results.files import atomic_write_text
        from search.results.trajectory_csv import history_csv_text

        def write_history(folder: Path) -> Path:
            atomic_write_text(folder / "history.csv", history_csv_text(histories))
            return folder / "history.csv"
        _create(history, write_history)
    if plot is not None:
        from search.figures import Solution, plot_history
        solution = Solution("trajectory", Path(args.trajectory).name, q, report["W"],
                            max(float(p) for p in result.peak_torque[0]), "#000000",
                            history=histories, peaks=result.peak_torque[0])
        _create(plot, lambda folder: plot_history(solution, robot, dt, folder, "figure",
                                                  (plot_format,), Path(args.trajectory).name)[0])
    print(json.dumps(report, indent=2, allow_nan=False))
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from search.runs.batch import run_batch
    from search.config import load_experiment

    experiment = load_experiment(args.experiment)
    out = Path(args.out) if args.out else (Path("results") / experiment.name)
    summaries = run_batch(experiment, out, jobs=args.jobs, resume=args.resume, force=args.force,
                          progress=not args.quiet, backend=args.backend, scheduler=args.scheduler)
    out = out.resolve()
    if args.no_plots:
        print(read_text(out / "summary.md"))
    else:
        from search.figures.draw import draw
        from search.figures.style import say_stderr
        from search.results.reader import load_batch
        batch = load_batch(out)
        draw(batch, say=None if args.quiet else say_stderr)
        print(batch.summary_markdown)
    print(f"{len(summaries)} runs; results in {out}")
    failed = [s for s in summaries if s["status"] != "completed"]
    if failed:
        names = ", ".join(f"{Path(s['out']).relative_to(out)} ({s['message']})" for s in failed)
        print(f"search: {len(failed)} of {len(summaries)} runs did not complete: {names}; "
              f"`search batch {args.experiment} --resume` retries them"
              [:2000], file=sys.stderr)
        return 1
    return 0


def _check_writable_folder(folder) -> None:
    """Refuse to draw into a folder that is not a results folder of ours, or whose ``plots/``
    is not a folder of its own (a symlink would send the figures elsewhere).

    Args:
        folder: the folder's model (``search.results.reader``), its manifest read once.

    Raises:
        ResultsDirError: naming the folder.
    """
    from search.results.files import TOOL, is_own_manifest
    path = folder.path
    if path.is_symlink() or not is_own_manifest(folder.manifest):
        raise ResultsDirError(f"{path}: not a results folder of {TOOL}'s (no manifest.json "
                              f"of ours); search plot writes only into its own folders")
    plots = path / "plots"
    if plots.is_symlink() or (os.path.lexists(plots) and not plots.is_dir()):
        raise ResultsDirError(f"{plots}: not a folder of figures (a symlink or a file); "
                              f"search plot never writes through it: move it away")


def _cmd_plot(args: argparse.Namespace) -> int:
    from search.figures.draw import draw
    from search.figures.registry import written_summary
    from search.figures.style import say_stderr
    from search.results.reader import load

    results = Path(args.results)
    folder = _loaded(results, load)
    kind = folder.kind
    # Everything drawn is written into the folder (plots/, report.md, report.html), and, with
    # --runs, into each run's: only into folders of ours.
    _check_writable_folder(folder)
    if kind == "batch" and args.runs:
        for run in folder.runs:
            _check_writable_folder(run)
    say = None if args.quiet else say_stderr
    if args.solution:
        from search.figures.draw import plot_solution
        if kind != "run":
            raise ResultsDirError(f"{results}: --solution needs a run directory, not a {kind}")
        paths = plot_solution(folder, args.solution, args.format,
                              animate=not args.no_animation, say=say)
        print("\n".join(str(p) for p in paths))
        return 0
    paths = _loaded(results, draw, folder, args.format, runs=args.runs,
                    animate=not args.no_animation, say=say)
    # Counted where they are: with --runs, the runs' figures are in their own plots/ folders.
    print(f"{kind} directory: {written_summary(results, paths)}")
    return 0


def _loaded(results: Path, function, *args, **kwargs):
    """``function(*args, **kwargs)``, what a damaged saved file raises turned into one error
    naming the folder."""
    try:
        return function(*args or (results,), **kwargs)
    except (KeyError, ValueError, TypeError, IndexError) as error:
        if isinstance(error, USAGE_ERRORS):
            raise
        raise DamagedFileError(f"{results}: a saved file is damaged or of another version "
                               f"({type(error).__name__}: {error})") from None


def _cmd_bench(args: argparse.Namespace) -> int:
    from search.runs.bench import format_table, run_benchmark, run_large
    if args.slp is not None:
        from search.figures.style import say_stderr
        from search.runs.bench_slp import CASE_CONFIG, format_slp_benchmark, run_slp_benchmark
        case = Path(args.slp_case) if args.slp_case else CASE_CONFIG
        if not case.is_file():
            print(f"search: error: --slp-case: no such file: {case}", file=sys.stderr)
            return 2
        result = run_slp_benchmark(args.slp, case=case, say=say_stderr)
        print(json.dumps(result, indent=2) if args.json else format_slp_benchmark(result),
              end="\n" if args.json else "")
        return 0
    if args.large:
        result = run_large(args.large, args.samples)
        print(json.dumps(result, indent=2) if args.json else
              f"{result['count']} trajectories x {result['samples']} samples in one "
              f"Problem.evaluate: {result['seconds']:.2f} s, peak resident memory "
              f"{result['peak_rss_mb']:.0f} MB")
        return 0
    try:
        result = run_benchmark(tuple(args.sizes), args.samples, args.repeats)
    except ValueError as error:
        print(f"search: error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2) if args.json else format_table(result), end="")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from search.runs.reproduce import reproduce
    from search.results.files import read_manifest
    index = reproduce(Path(args.out), jobs=args.jobs, force=args.force, progress=not args.quiet,
                      resume=args.resume)
    print(f"curated results: {index}")
    failed = (read_manifest(index.parent) or {}).get("failed") or []
    if failed:
        print(f"search: {len(failed)} runs did not complete: {', '.join(failed)}; "
              f"`search reproduce --out {index.parent} --resume` retries them"[:2000],
              file=sys.stderr)
        return 1
    return 0


def _cmd_bound(args: argparse.Namespace) -> int:
    from search.dynamics.bound import NET_WORK_FLOOR, bound_summary
    config, _ = load_config(args.config)
    summary = bound_summary(config.robot_model(), config.task_model())
    if not args.path:
        summary.pop("path_deg", None)
    print(json.dumps(finite_json(summary), indent=2, allow_nan=False))
    if summary["kind"] == NET_WORK_FLOOR:   # the JSON says so too ("kind", "note")
        print(f"search: note: bound_J = {summary['bound_J']:.4g} J is the net work "
              f"|V(end) - V(start)|, a weaker floor than d^2/T^2, which needs gravity 0",
              file=sys.stderr)
    return 0


def _cmd_keys(args: argparse.Namespace) -> int:
    from search.config import describe_keys
    print(describe_keys(), end="")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``search`` command line: its options and one sub-command per ``_add_*``."""
    parser = argparse.ArgumentParser(
        prog="search", description="Low-work trajectories for planar arms by evolutionary search.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {tool_version()}")
    commands = parser.add_subparsers(dest="command", required=True)
    _add_run(commands)
    _add_batch(commands)
    _add_evaluate(commands)
    _add_plot(commands)
    _add_bench(commands)
    _add_reproduce(commands)
    _add_bound(commands)
    _add_keys(commands)
    return parser


def _add_run(commands) -> None:
    """``search run``: its sub-parser, arguments and handler."""
    run = commands.add_parser("run", help="run one config")
    run.add_argument("config", help="a run YAML (see configs/)")
    run.add_argument("--seed", type=int, help="replace the config's seed")
    run.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a config key, dotted (repeatable): "
                          "--set algorithm.generations=5")
    run.add_argument("--out", help="results directory (default: results/NAME, never overwritten)")
    run.add_argument("--force", action="store_true", help="replace an existing results directory")
    run.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(handler=_cmd_run)


def _add_batch(commands) -> None:
    """``search batch``: its sub-parser, arguments and handler."""
    batch = commands.add_parser("batch", help="run an experiment: configs x seeds x overrides")
    batch.add_argument("experiment", help="an experiment YAML (see experiments/)")
    batch.add_argument("--jobs", type=_positive_int, default=1, help="parallel worker processes")
    batch.add_argument("--out", help="batch directory (default: results/NAME)")
    batch.add_argument("--force", action="store_true", help="replace existing runs")
    batch.add_argument("--resume", action="store_true",
                       help="skip finished runs and resume unfinished ones")
    batch.add_argument("--quiet", action="store_true", help="no progress bar")
    batch.add_argument("--no-plots", action="store_true", help="skip the batch figures")
    batch.add_argument("--backend", choices=("loky", "dask"), default="loky",
                       help="where the runs execute: local worker processes (loky, the default) "
                            "or a Dask cluster (needs pip install -e '.[distributed]')")
    batch.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="with --backend dask: a running scheduler (the batch folder must be "
                            "on a file system its workers share); without it, a LocalCluster of "
                            "--jobs workers on this machine")
    batch.set_defaults(handler=_cmd_batch)


def _add_evaluate(commands) -> None:
    """``search evaluate``: its sub-parser, arguments and handler."""
    evaluate = commands.add_parser("evaluate", help="work and peak torques of a trajectory CSV")
    evaluate.add_argument("trajectory", help="CSV with columns t,theta1..thetaJ, one per joint of the robot (s, rad)")
    evaluate.add_argument("--robot", help="robot YAML (default: the paper's arm)")
    evaluate.add_argument("--history", metavar="OUT.csv",
                          help="also write t, angles, speeds, accelerations, torques and power "
                               "per joint (units in the header)")
    evaluate.add_argument("--plot", metavar="OUT.png",
                          help="also draw those histories (png, svg or pdf)")
    evaluate.set_defaults(handler=_cmd_evaluate)


def _add_plot(commands) -> None:
    """``search plot``: its sub-parser, arguments and handler."""
    plot = commands.add_parser(
        "plot", help="draw the figures and report.md of a run, Table 1 or batch directory")
    plot.add_argument("results", help="a results directory (run, Table 1 run or batch)")
    plot.add_argument("--format", nargs="+", choices=("png", "pdf", "svg"), default=["png"],
                      help="figure formats (default: png; the report embeds png, else svg)")
    plot.add_argument("--runs", action="store_true",
                      help="for a batch, also draw every run's own figures and report")
    plot.add_argument("--no-animation", action="store_true", help="skip the GIF animations")
    plot.add_argument("--quiet", action="store_true",
                      help="no progress lines (what each long phase is doing) on stderr")
    plot.add_argument("--solution", metavar="WHICH",
                      help="only the time histories, stick figure and GIF of one solution of a "
                           "run: best_work, knee, lowest_peak, a+a-, cos_var, linear, bilinear")
    plot.set_defaults(handler=_cmd_plot)


def _add_bench(commands) -> None:
    """``search bench``: its sub-parser, arguments and handler."""
    bench = commands.add_parser("bench", help="time the evaluators: naive loop, numpy, fused")
    bench.add_argument("--sizes", type=int, nargs="+", default=[20, 200, 1000],
                       help="batch sizes P (default: 20 200 1000)")
    bench.add_argument("--samples", type=int, default=2001, help="samples per trajectory, N + 1")
    bench.add_argument("--repeats", type=int, default=5,
                       help="timed calls per measurement (median)")
    bench.add_argument("--json", action="store_true", help="print the raw result as JSON")
    bench.add_argument("--large", type=int, metavar="P",
                       help="instead: time and peak memory of P random genomes in one "
                            "Problem.evaluate (e.g. 100000)")
    bench.add_argument("--slp", type=_positive_int, metavar="N",
                       help="instead: time the first N linear programs of the front method "
                            "(configs/paper_spline_front.yaml) on the 4-link example's arm and "
                            "task (e.g. 120)")
    bench.add_argument("--slp-case", metavar="CONFIG",
                       help="with --slp: the config whose robot and task are used (default: "
                            "configs/four_link_front.yaml)")
    bench.set_defaults(handler=_cmd_bench)


def _add_reproduce(commands) -> None:
    """``search reproduce``: its sub-parser, arguments and handler."""
    again = commands.add_parser("reproduce",
                                help="regenerate results/paper/: Table 1 and the algorithm batch")
    again.add_argument("--out", default="results/paper", help="where (default: results/paper)")
    again.add_argument("--jobs", type=_positive_int, default=2, help="parallel worker processes")
    again.add_argument("--force", action="store_true", help="replace existing results")
    again.add_argument("--resume", action="store_true",
                       help="continue an interrupted reproduce: keep finished runs, resume "
                            "the others")
    again.add_argument("--quiet", action="store_true", help="no progress bar")
    again.set_defaults(handler=_cmd_reproduce)


def _add_bound(commands) -> None:
    """``search bound``: its sub-parser, arguments and handler."""
    bound = commands.add_parser(
        "bound", help="the physical lower bound on the work of a config's task (d^2 / T^2; "
                      "with gravity the weaker net work |V(end) - V(start)|)")
    bound.add_argument("config", help="a run YAML (its robot and task are used)")
    bound.add_argument("--path", action="store_true",
                       help="also print the geodesic's vertices (deg)")
    bound.set_defaults(handler=_cmd_bound)


def _add_keys(commands) -> None:
    """``search keys``: its sub-parser, arguments and handler."""
    keys = commands.add_parser("keys", help="print the reference of every config key")
    keys.set_defaults(handler=_cmd_keys)


def _os_error_text(error: OSError) -> str:
    """One line for an OSError: the file, and what the system said."""
    where = error.filename if error.filename is not None else ""
    if error.filename2 is not None:
        where = f"{where} -> {error.filename2}"
    what = error.strerror or str(error)
    return f"{where}: {what}" if where else what


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: list[str] | None = None) -> int:
    """The ``search`` command; returns the exit status (0 ok, 1 failed runs, 2 bad input or
    unusable files, 130 interrupted)."""
    from search.runs.runner import Interrupted
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except USAGE_ERRORS as error:
        print(f"search: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except Interrupted as error:
        print(f"search: {_one_line(error)}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("search: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as error:  # a full disk, a read-only folder, a name too long, ...
        print(f"search: error: {_one_line(_os_error_text(error))}", file=sys.stderr)
        return 2
    except MemoryError:
        print("search: error: out of memory; lower algorithm.population, task.steps or the "
              "batch's --jobs", file=sys.stderr)
        return 2
