"""Where a batch's runs execute: worker processes on this machine (joblib's loky) or a Dask
cluster.

Either way each run of the plan (a ``search.runs.batch.BatchRun``: config path, overrides, seed,
folder; plain data, no arrays) is one call of the batch's ``work`` function (``run_one``), and
the results come back as the runs finish. This module knows nothing of what a run does. A run's files depend only on its config and seed, never
on which worker ran it, in what order or how often it was started.

Dask: the workers write the run folders themselves, so the batch folder must be on a file
system every worker sees at the same path (a shared file system: NFS and the like). Results
do not travel back to the client, because a run folder is more than its results: it holds the
checkpoint that a rerun continues from when a worker dies mid-run. The ownership and locking
rules are those of a local batch: the client process holds the batch folder's lock, and each
worker holds the lock (``flock`` on ``.lock``) of the run folder it writes, which the kernel
frees when that worker dies; Dask then runs the task again on a live worker (its
``allowed-failures``, 3 by default, bounds how often), and the rerun continues the run from
its last checkpoint, or starts it afresh: the same files either way.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import sys
from typing import Any, Callable, Iterable, Iterator, Sequence

from search.config import ConfigError

BACKENDS = ("loky", "dask")
INSTALL_HINT = "pip install -e '.[distributed]'"

#: One run: (run, evaluator threads, the pid whose death ends a local worker, or None) -> its
#: result dict; never raises for a run's own failure.
Work = Callable[[Any, int, "int | None"], dict]
#: The result of a run whose task never came back: (run, error) -> its result dict.
Lost = Callable[[Any, BaseException], dict]
#: Runs a plan: (runs, work, lost, progress, desc) -> result dicts, as the runs finish.
Runner = Callable[[Sequence[Any], Work, Lost, bool, str], Iterator[dict]]


def cores() -> int:
    """Cores this process may use, capped by numba's thread limit (NUMBA_NUM_THREADS)."""
    count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        import numba
        return max(1, min(count or 1, numba.config.NUMBA_NUM_THREADS))
    except ImportError:
        return max(1, count or 1)


@contextlib.contextmanager
def executor(backend: str = "loky", jobs: int = 1,
             scheduler: str | None = None) -> Iterator[Runner]:
    """Start a backend (connect to the cluster, or start one) and yield its runner.

    Args:
        backend: ``loky`` (``jobs`` local worker processes) or ``dask``.
        jobs: local worker processes; for ``dask`` without ``scheduler``, the workers of the
            LocalCluster started here (one thread each); ignored with ``scheduler``.
        scheduler: the address of a running Dask scheduler, ``tcp://HOST:PORT``.

    Raises:
        ConfigError: an unknown backend, a scheduler without ``dask``, dask not installed, or
            a scheduler address that is malformed or where no scheduler answers.
    """
    if backend not in BACKENDS:
        raise ConfigError(None, "--backend", f"unknown backend {backend!r}; one of "
                          f"{', '.join(BACKENDS)}")
    if backend == "loky":
        if scheduler is not None:
            raise ConfigError(None, "--scheduler", "needs --backend dask")
        yield lambda runs, work, lost, progress, desc: _run_loky(runs, work, jobs, progress,
                                                                 desc)
        return
    with _dask_client(jobs, scheduler) as (client, threads):
        yield lambda runs, work, lost, progress, desc: _run_dask(client, threads, runs, work,
                                                                 lost, progress, desc)


def _run_loky(runs: Sequence[Any], work: Work, jobs: int, progress: bool,
              desc: str) -> Iterator[dict]:
    from joblib import Parallel, delayed
    threads = max(1, cores() // max(1, jobs))  # no oversubscription
    parent = os.getpid()  # the workers end when this process dies
    tasks = (delayed(work)(run, threads, parent) for run in runs)
    results = Parallel(n_jobs=jobs, return_as="generator_unordered")(tasks)
    yield from _progress(results, len(runs), progress, desc)


def _distributed():
    """The ``distributed`` module, or a one-line ConfigError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ConfigError(None, "--backend dask",
                          f"needs dask's distributed scheduler, which is not installed: "
                          f"{INSTALL_HINT}") from None
    return distributed


#: Schemes of a scheduler address a client of another process can use.
SCHEMES = ("tcp", "tls", "ws", "wss")
#: Seconds to wait for the scheduler to answer: an address where nothing listens fails at
#: once, one where something else listens within this time.
CONNECT_TIMEOUT = 10


def check_scheduler(address: str) -> str:
    """A Dask scheduler's address, checked: ``SCHEME://HOST:PORT`` (``HOST:PORT`` is tcp) with
    a scheme of :data:`SCHEMES`, and something listening there.

    Raises:
        ConfigError: naming ``--scheduler``, the address and what is wrong with it.
    """
    import socket

    def refuse(why: str) -> ConfigError:
        return ConfigError(None, "--scheduler", f"{address!r}: {why}; expected an address "
                           f"like tcp://HOST:8786")

    text = address.strip()
    if not text:
        raise refuse("an empty address")
    scheme, _, location = text.rpartition("://") if "://" in text else ("tcp", "", text)
    if scheme not in SCHEMES:
        raise refuse(f"unknown scheme {scheme!r}, not one of {', '.join(SCHEMES)}")
    host, _, port = location.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host   # [::1]
    if not host or any(c in host for c in "/[]@") or not port.isdigit() \
            or not 0 < int(port) < 65536:
        raise refuse("not HOST:PORT with a port from 1 to 65535")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT) as probe:
            # A scheduler speaks first over tcp (its handshake); Dask's own client would wait
            # for it without a time limit. Over tls and websockets the client speaks first.
            answer = probe.recv(1) if scheme == "tcp" else b"-"
    except socket.timeout:
        answer = b""
    except (OSError, UnicodeError) as error:
        raise ConfigError(None, "--scheduler", f"cannot reach {text}: "
                          f"{getattr(error, 'strerror', None) or error}; is the scheduler "
                          f"running (dask scheduler) and the port open?") from None
    if not answer:
        raise ConfigError(None, "--scheduler", f"{text}: something listens there but does not "
                          f"answer as a Dask scheduler within {CONNECT_TIMEOUT} s")
    return text


@contextlib.contextmanager
def _dask_client(jobs: int, scheduler: str | None):
    """A client of the cluster at ``scheduler``, or of a LocalCluster of ``jobs`` single-thread
    worker processes on the loopback interface; with the evaluator threads a task may use."""
    distributed = _distributed()
    if scheduler is not None:
        address = check_scheduler(scheduler)
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT)
        except Exception as error:  # noqa: BLE001 - whatever answered is not a scheduler
            raise ConfigError(None, "--scheduler", f"cannot connect to a Dask scheduler at "
                              f"{address}: {type(error).__name__}: {error}") from None
        # A remote worker's cores are its own business: one evaluator thread a task, and the
        # cluster's parallelism is its worker threads (`dask worker --nthreads`).
        with client:
            yield client, 1
        return
    with distributed.LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0") as cluster, \
            distributed.Client(cluster) as client:
        yield client, max(1, cores() // max(1, jobs))


def task_key(run: Any) -> str:
    """The Dask key of a run's task: the same for the same run folder, unique across folders."""
    digest = hashlib.sha1(run.out.encode("utf-8", "surrogatepass")).hexdigest()[:16]
    return f"search-run-{digest}"


def _run_dask(client, threads: int, runs: Sequence[Any], work: Work, lost: Lost,
              progress: bool, desc: str) -> Iterator[dict]:
    distributed = _distributed()
    if progress:
        print(describe(client), file=sys.stderr)
    # Each task ships only its run (plain data); `work` is found by name on the worker, which
    # has the project installed. It never raises for a run's own failure: retries are for the
    # rest (a worker lost mid-task).
    futures = {client.submit(work, run, threads, None, key=task_key(run), pure=False,
                             retries=2): run for run in runs}
    for future in _progress(distributed.as_completed(futures), len(runs), progress, desc):
        run = futures.pop(future)
        try:
            result = future.result()
        except Exception as error:  # noqa: BLE001 - KilledWorker: its workers died too often
            result = lost(run, error)
        future.release()
        yield result


def describe(client) -> str:
    """One line: the scheduler, its workers and threads, and the dashboard's address."""
    threads = client.nthreads()
    line = (f"dask: scheduler {client.scheduler.address}, {len(threads)} workers, "
            f"{sum(threads.values())} threads")
    if "dashboard" in client.scheduler_info().get("services", {}):
        line += f"; dashboard {client.dashboard_link}"
    return line


def _progress(results: Iterable, total: int, progress: bool, desc: str) -> Iterable:
    """``results``, behind a finished / total progress bar when ``progress``."""
    if not progress:
        return results
    from tqdm import tqdm
    return tqdm(results, total=total, desc=desc, unit="run")
