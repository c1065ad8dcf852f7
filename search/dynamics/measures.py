"""Energy and effort measures of a motion, from per-sample joint torques and speeds.

All sums run over the samples k where torques exist (for the paper's forward differences,
k = 0..N-2; see :mod:`search.dynamics.inverse`), per joint i, on a uniform grid of step dt (s):

* absolute work (the paper's): W_i = sum_k |Gamma_ik qd_ik| dt, in J. Every joule a drive
  delivers or absorbs counts: drives that pay for braking as for pushing.
* positive work: W+_i = sum_k max(0, Gamma_ik qd_ik) dt, in J. Only the energy a drive delivers
  to the arm counts; braking is free (drives that cannot regenerate but brake without cost, e.g.
  a mechanical brake or a dissipative damper). W+_i <= W_i, and 2 W+_i - W_i = sum_k Gamma_ik
  qd_ik dt is joint i's net work: summed over joints, the change of K + V (to first order in
  dt), so 0 for a rest-to-rest motion in the horizontal plane.
* squared torque integral: Q_i = sum_k Gamma_ik^2 dt, in N^2 m^2 s. For a DC motor the copper
  loss is R i^2 = R Gamma^2 / k_t^2, so Q_i times R_i / k_t,i^2 (ohm / (N m / A)^2) is the
  energy lost in the windings of joint i, in J: a proxy for electrical losses.
* peak torque: max_k |Gamma_ik|, in Nm.

A run's config selects two of them as its objectives (``objectives: [FIRST, SECOND]``, names in
:data:`OBJECTIVES`): the totals over joints W = sum_i W_i (``absolute_work``, the default first),
W+ = sum_i W+_i (``positive_work``), Q = sum_i Q_i (``squared_torque``), and
max_i max_k |Gamma_ik| (``peak_torque``, the default second). The first must be one of the
three energy measures: it is what the single-objective searches minimise.

Shapes are batch first: torques and speeds (P, K, J) for P trajectories of K samples and J
joints (a leading batch axis may be left out); every measure has the shape without the sample
axis, (P, J). NaN propagates: a NaN torque or speed gives NaN measures in its own row only.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from search.dynamics.evaluation import Evaluation

#: The measures, by field of :class:`Measures`, and their units.
MEASURE_UNITS = {"work": "J", "positive_work": "J", "squared_torque": "N^2 m^2 s",
                 "peak_torque": "Nm"}

#: The paper's pair, the default: absolute work against peak torque.
DEFAULT_OBJECTIVES = ("absolute_work", "peak_torque")


@dataclass(frozen=True)
class Measures:
    """Every measure of a batch of P trajectories, per joint (see the module docstring).

    Attributes:
        work: absolute work W_i = sum_k |Gamma_ik qd_ik| dt in J, shape (P, J).
        positive_work: W+_i = sum_k max(0, Gamma_ik qd_ik) dt in J, shape (P, J).
        squared_torque: Q_i = sum_k Gamma_ik^2 dt in N^2 m^2 s, shape (P, J).
        peak_torque: max_k |Gamma_ik| in Nm, shape (P, J).
    """

    work: np.ndarray
    positive_work: np.ndarray
    squared_torque: np.ndarray
    peak_torque: np.ndarray

    def total(self, name: str) -> np.ndarray:
        """One measure summed over joints (a maximum for ``peak_torque``), shape (P,).

        Args:
            name: a key of :data:`MEASURE_UNITS`.
        """
        if name not in MEASURE_UNITS:
            raise ValueError(f"unknown measure {name!r}; known: {', '.join(MEASURE_UNITS)}")
        values = getattr(self, name)
        return values.max(axis=-1) if name == "peak_torque" else values.sum(axis=-1)

    def objective(self, name: str) -> np.ndarray:
        """The value of an objective of :data:`OBJECTIVES` (``absolute_work``...), shape (P,)."""
        if name not in OBJECTIVES:
            raise ValueError(f"unknown objective {name!r}; known: {', '.join(OBJECTIVES)}")
        return OBJECTIVES[name].compute(self)

    def evaluation(self) -> Evaluation:
        """The paper's two objectives, absolute work and peak torque, as an :class:`Evaluation`."""
        return Evaluation(work=self.work, peak_torque=self.peak_torque)


@dataclass(frozen=True)
class Objective:
    """An objective a config may select (``objectives: [FIRST, SECOND]``).

    Attributes:
        name: its name in configs.
        column: its column in ``pareto.csv`` (``work`` for the paper's W).
        label: its name in table headers (``W``, ``peak torque``).
        unit: its unit (``J``, ``Nm``).
        noun: what a sentence calls it (``work``).
        title: what an axis calls it (``total work W``).
        compute: its value per trajectory from the :class:`Measures` of a batch, shape (P,).
        energy: whether it may come first: an energy measure a run minimises (GA, CMA-ES, DE
            and random search minimise it alone; NSGA-II's front puts it against the second).
        description: what it is, for ``search keys``.
    """

    name: str
    column: str
    label: str
    unit: str
    compute: Callable[[Measures], np.ndarray]
    energy: bool = False
    description: str = ""
    noun: str = ""
    title: str = ""

    def header(self) -> str:
        """A table header: ``W (J)``."""
        return f"{self.label} ({self.unit})"

    def axis(self) -> str:
        """An axis label: ``total work W (J)``."""
        return f"{self.title or self.label} ({self.unit})"


#: The objectives a config may select, name -> entry. ``absolute_work`` is the paper's W.
OBJECTIVES: dict[str, Objective] = {}


def register(objective: Objective) -> Objective:
    """Make ``objective`` selectable by its name; returns it.

    Raises:
        ValueError: if another objective has its name or its column.
    """
    if OBJECTIVES.get(objective.name, objective) is not objective:
        raise ValueError(f"objective {objective.name!r} is registered already")
    if any(o.column == objective.column and o is not objective for o in OBJECTIVES.values()):
        raise ValueError(f"another objective writes the column {objective.column!r}")
    OBJECTIVES[objective.name] = objective
    return objective


def unregister(name: str) -> None:
    """Forget the objective registered as ``name`` (a test's or a plugin's)."""
    del OBJECTIVES[name]


def objective_columns(names) -> list[str]:
    """The ``pareto.csv`` columns of a pair of objectives: ``work, peak_torque`` for the
    paper's."""
    return [OBJECTIVES[name].column for name in names]


for _objective in (
        Objective("absolute_work", "work", "W", "J", lambda m: m.total("work"), energy=True,
                  description="the paper's W = sum_i sum_k abs(Gamma_i thetadot_i) dt",
                  noun="work", title="total work W"),
        Objective("positive_work", "positive_work", "W+", "J",
                  lambda m: m.total("positive_work"), energy=True,
                  description="sum_i sum_k max(0, Gamma_i thetadot_i) dt, only what the drives "
                              "deliver", noun="positive work", title="total positive work W+"),
        Objective("squared_torque", "squared_torque", "Q", "N^2 m^2 s",
                  lambda m: m.total("squared_torque"), energy=True,
                  description="sum_i sum_k Gamma_i^2 dt, a proxy for copper losses",
                  noun="squared torque", title="squared-torque integral Q"),
        Objective("peak_torque", "peak_torque", "peak torque", "Nm",
                  lambda m: m.total("peak_torque"), description="max_i max_t abs(Gamma_i)",
                  noun="peak torque", title="peak torque max$_i$ max$_t$ |Γ$_i$|")):
    register(_objective)


def absolute_work(torque: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
    """W_i = sum_k |Gamma_ik qd_ik| dt in J, shape (..., J), from (..., K, J) Nm and rad/s."""
    return np.abs(torque * qd).sum(axis=-2) * dt


def positive_work(torque: np.ndarray, qd: np.ndarray, dt: float) -> np.ndarray:
    """W+_i = sum_k max(0, Gamma_ik qd_ik) dt in J, shape (..., J); NaN stays NaN."""
    return np.maximum(torque * qd, 0.0).sum(axis=-2) * dt


def squared_torque(torque: np.ndarray, dt: float) -> np.ndarray:
    """Q_i = sum_k Gamma_ik^2 dt in N^2 m^2 s, shape (..., J), from (..., K, J) torques in Nm."""
    return (torque * torque).sum(axis=-2) * dt


def peak_torque(torque: np.ndarray) -> np.ndarray:
    """max_k |Gamma_ik| in Nm, shape (..., J); NaN if any sample is NaN (as np.max)."""
    return np.abs(torque).max(axis=-2)


def energy_measures(torque: np.ndarray, qd: np.ndarray, dt: float) -> Measures:
    """Every measure at once.

    Args:
        torque: Gamma in Nm, shape (P, K, J).
        qd: joint speeds in rad/s at the same samples, shape (P, K, J).
        dt: time step in s.

    Returns:
        :class:`Measures` with arrays of shape (P, J).
    """
    torque = np.asarray(torque, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if torque.shape != qd.shape or torque.ndim < 2:
        raise ValueError(f"torque and qd must have one shape (..., K, J), got {torque.shape} "
                         f"and {qd.shape}")
    with np.errstate(invalid="ignore", over="ignore"):
        return Measures(work=absolute_work(torque, qd, dt),
                        positive_work=positive_work(torque, qd, dt),
                        squared_torque=squared_torque(torque, dt),
                        peak_torque=peak_torque(torque))


def weighted_measures(torque: np.ndarray, qd: np.ndarray, weights: np.ndarray) -> Measures:
    """Every measure with quadrature weights instead of a uniform dt (analytic states).

    W_i = sum_s w_s |Gamma_is qd_is|, W+_i = sum_s w_s max(0, Gamma_is qd_is), Q_i = sum_s w_s
    Gamma_is^2 and peak_i = max_s |Gamma_is| over every node (zero-weight ones included), as
    :func:`search.dynamics.quadrature.evaluate_states` computes W and the peaks.

    Args:
        torque: Gamma in Nm, shape (P, S, J).
        qd: joint speeds in rad/s at the same nodes, shape (P, S, J).
        weights: quadrature weights in s, shape (S,), (1, S) or (P, S).

    Returns:
        :class:`Measures` with arrays of shape (P, J).
    """
    torque = np.asarray(torque, dtype=float)
    qd = np.asarray(qd, dtype=float)
    weights = np.asarray(weights, dtype=float)
    weights = weights[None] if weights.ndim == 1 else weights
    if torque.shape != qd.shape or torque.ndim != 3 or weights.shape[-1] != torque.shape[1] \
            or weights.shape[0] not in (1, torque.shape[0]):
        raise ValueError(f"need torque and qd of one shape (P, S, J) and weights (S,) or (P, S); "
                         f"got {torque.shape}, {qd.shape} and {weights.shape}")
    w = weights[:, :, None]
    with np.errstate(invalid="ignore", over="ignore"):
        power = torque * qd
        return Measures(work=(np.abs(power) * w).sum(axis=1),
                        positive_work=(np.maximum(power, 0.0) * w).sum(axis=1),
                        squared_torque=(torque * torque * w).sum(axis=1),
                        peak_torque=np.abs(torque).max(axis=1))
