"""Reading a user's trajectory from CSV: columns t, theta1..thetaJ (s, rad), uniform time step."""
from __future__ import annotations

import array
from pathlib import Path

import numpy as np


class InputError(ValueError):
    """A trajectory file that cannot be evaluated; the message names the file and the problem."""


def _limit():
    """The most of a trajectory CSV read: that of a run's ``best_trajectory.csv`` (bytes, and
    samples as rows), whose samples are held in memory several times over."""
    from search.results.files import READ_LIMITS
    return READ_LIMITS["best_trajectory.csv"]


def read_trajectory_csv(path: str | Path, n_joints: int = 3) -> tuple[np.ndarray, float]:
    """Read a trajectory CSV, one row at a time (within the limits of ``_limit``).

    Args:
        path: a CSV with a header holding ``t`` and ``theta1``..``theta{n_joints}``.
        n_joints: J.

    Returns:
        (q, dt): angles in rad of shape (N + 1, J), and the time step in s.

    Raises:
        InputError: missing file or columns, non-numeric or non-finite values, fewer than 3
            samples, a non-uniform time step, or over the limits.
    """
    from search.results.files import csv_rows
    path = Path(path)
    wanted = ["t"] + [f"theta{i + 1}" for i in range(n_joints)]
    values = array.array("d")
    try:
        rows = csv_rows(path, _limit(), error=InputError, follow_symlinks=True)
        header = [name.strip() for name in next(rows, [])]
        missing = [name for name in wanted if name not in header]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)}; "
                             f"expected a header with {','.join(wanted)}")
        columns = [header.index(name) for name in wanted]
        for row in rows:
            try:
                values.extend([float(row[c]) for c in columns])
            except (ValueError, IndexError) as error:
                raise InputError(f"{path}: non-numeric or missing value ({error})") from None
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a CSV file") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error.strerror or error}") from None
    except ValueError as error:   # a NUL in the path
        if isinstance(error, InputError):
            raise
        raise InputError(f"{path}: cannot read: {error}") from None
    values = np.frombuffer(values, dtype=float).reshape(-1, len(wanted))
    if values.shape[0] < 3:
        raise InputError(f"{path}: needs at least 3 samples, got {values.shape[0]}")
    if not np.isfinite(values).all():
        row = int(np.argwhere(~np.isfinite(values))[0, 0]) + 2
        raise InputError(f"{path}: line {row}: NaN or infinite value")
    t = values[:, 0]
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.diff(t)
        dt = (t[-1] - t[0]) / (len(t) - 1)
    if not np.isfinite(dt) or not np.isfinite(steps).all():
        raise InputError(f"{path}: times too far apart to compute a time step (overflow)")
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        worst = int(np.argmax(np.abs(steps - dt)))
        raise InputError(f"{path}: the time step must be uniform: step {worst + 1} is "
                         f"{steps[worst]:.6g} s, the mean is {dt:.6g} s")
    return values[:, 1:], float(dt)


def write_trajectory_csv(path: str | Path, t: np.ndarray, q: np.ndarray) -> str:
    """CSV text of one trajectory (t in s, shape (N + 1,); q in rad, shape (N + 1, J))."""
    header = "t," + ",".join(f"theta{i + 1}" for i in range(q.shape[1]))
    lines = [header] + [",".join(repr(float(v)) for v in (ti, *qi)) for ti, qi in zip(t, q)]
    text = "\n".join(lines) + "\n"
    if path is not None:
        from search.results.files import atomic_write_text
        atomic_write_text(Path(path), text)
    return text


#: Quantities of a time-history CSV: (history key, column stem, unit).
HISTORY_COLUMNS = (("q", "theta", "rad"), ("qd", "omega", "rad/s"), ("qdd", "alpha", "rad/s^2"),
                   ("torque", "torque", "Nm"), ("power", "power", "W"))


def history_csv_text(history: dict) -> str:
    """CSV text of one trajectory's time histories, units in the header: ``t [s]``, then per
    joint the angle, speed, acceleration, torque and power.

    Args:
        history: as ``search.problem.problem.Problem.history`` (or ``search.dynamics.inverse.sampled_history``
            for a trajectory CSV) gives it, for one trajectory: ``t`` of shape (S,), and ``q``,
            ``qd``, ``qdd``, ``torque``, ``power`` of shape (S, J) (or (1, S, J)).
    """
    arrays = [np.asarray(history["t"], dtype=float)[:, None]]
    header = ["t [s]"]
    for key, stem, unit in HISTORY_COLUMNS:
        values = np.asarray(history[key], dtype=float)
        values = values[0] if values.ndim == 3 else values
        arrays.append(values)
        header += [f"{stem}{j + 1} [{unit}]" for j in range(values.shape[1])]
    table = np.concatenate(arrays, axis=1)
    lines = [",".join(header)] + [",".join(map(repr, row)) for row in table.tolist()]
    return "\n".join(lines) + "\n"
