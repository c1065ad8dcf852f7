"""The trust-region linear programs of sequential linear programming (``algorithms.slp``).

The objectives are integrals and maxima over nodes, W = sum_s w_s |p_s| and
peak = max_s |Gamma_s|, of values that are smooth in the genes: linearised around a genome x
(p ~ p0 + dP d, Gamma ~ g0 + dG d for a step d), minimising W or the peak over a box
|d_j| <= r is a linear program, the absolute values and the maximum becoming variables and rows
(the L1 and L-infinity fits). Constraints (torque limits, a peak limit, joint limits) are rows
of the same program, each with one elastic variable e >= 0 priced at ``PENALTY`` per unit of
relative excess, so the program always has a solution, even from an infeasible x.

Every array is scaled before it reaches the solver (powers by their largest magnitude, torques
by their limits, angles by the joints' ranges), so the program is the same in any units and
HiGHS's absolute tolerances (1e-7) mean the same thing on every arm.

HiGHS (``highspy``, the project's own bindings of the solver scipy also ships) solves each
program by the dual simplex; its basis is handed from one program to the next (they differ
only in their coefficients), which makes a solve 3 to 5 times faster than from scratch, and is
plain integer data for checkpoints, so a resumed run solves the same programs to the same bits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

#: Price of one unit of an elastic variable (relative constraint excess) against one unit of
#: the scaled objective (the objective at x is 1): a feasible step is always worth more than
#: any gain in the objective a violation could buy.
PENALTY = 100.0


@dataclass(frozen=True)
class Rows:
    """Linearised values v ~ v0 + dV d that must stay within [low, high] (scaled: a row's
    excess beyond its bounds counts in units of ``scale``).

    Attributes:
        value: v0, shape (R,).
        jacobian: dV, shape (R, D).
        low, high: bounds, shape (R,) (-inf / inf for none).
        scale: the unit of excess of each row, shape (R,), > 0.
    """

    value: np.ndarray
    jacobian: np.ndarray
    low: np.ndarray
    high: np.ndarray
    scale: np.ndarray

    @staticmethod
    def stack(parts: list["Rows"]) -> "Rows | None":
        parts = [part for part in parts if part.value.size]
        if not parts:
            return None
        return Rows(*(np.concatenate([getattr(p, name) for p in parts])
                      for name in ("value", "jacobian", "low", "high", "scale")))


@dataclass(frozen=True)
class Step:
    """A solved program: the step ``d`` (D,) and the model's objective at x + d (scaled, elastic
    penalty included; NaN when the solver found no optimum)."""

    d: np.ndarray
    predicted: float


#: Dual simplex iterations after which a program counts as not solved (a zero step, as any
#: program HiGHS does not solve to optimality). A warm-started program of the UR5 example
#: (configs/ur5_front.yaml, 144 genes) cycled for over 8 minutes; the others of that run took a
#: median of 1 900 iterations, and none of the planar examples' comes near the cap. An
#: iteration count, not a time limit, so that runs stay the same on every machine.
SIMPLEX_ITERATION_LIMIT = 50_000


class LinearProgramSolver:
    """One HiGHS instance for a sequence of programs, and the basis it last ended in.

    The basis warm-starts the next program of the same shape; :meth:`basis_state` and
    :meth:`restore_basis` give and take it as plain integers for checkpoints.
    """

    def __init__(self) -> None:
        import highspy
        self._highspy = highspy
        self._solver = highspy.Highs()
        for name, value in (("output_flag", False), ("threads", 1), ("random_seed", 0),
                            ("simplex_iteration_limit", SIMPLEX_ITERATION_LIMIT)):
            self._solver.setOptionValue(name, value)
        self._basis = None          # a highspy.HighsBasis, or None
        self._shape: tuple[int, int] | None = None

    def basis_state(self) -> list[list[int]] | None:
        if self._basis is None:
            return None
        return [[int(v) for v in self._basis.col_status],
                [int(v) for v in self._basis.row_status]]

    def restore_basis(self, state: list | None) -> None:
        if state is None:
            self._basis, self._shape = None, None
            return
        columns, rows = ([int(v) for v in part] for part in state)
        basis = self._highspy.HighsBasis()
        status = self._highspy.HighsBasisStatus
        basis.col_status = [status(v) for v in columns]
        basis.row_status = [status(v) for v in rows]
        basis.valid = True
        self._basis, self._shape = basis, (len(columns), len(rows))

    def solve(self, objective: str, value: np.ndarray, jacobian: np.ndarray,
              weights: np.ndarray, box_low: np.ndarray, box_high: np.ndarray,
              constraints: Rows | None) -> Step:
        """:func:`solve_step` with this solver's basis."""
        return solve_step(objective, value, jacobian, weights, box_low, box_high, constraints,
                          self)


def solve_step(objective: str, value: np.ndarray, jacobian: np.ndarray, weights: np.ndarray,
               box_low: np.ndarray, box_high: np.ndarray, constraints: Rows | None,
               solver: LinearProgramSolver | None = None) -> Step:
    """The step d in [box_low, box_high] minimising the linearised objective.

    Args:
        objective: ``"sum"``: minimise sum_r weights_r |value_r + jacobian_r d| (the work);
            ``"max"``: minimise max_r |value_r + jacobian_r d| (the peak).
        value, jacobian: the objective's terms at x (R,) and their derivatives (R, D), scaled
            so the objective at x is about 1.
        weights: (R,) for ``"sum"`` (ignored for ``"max"``).
        box_low, box_high: the trust region intersected with the gene bounds, (D,) each.
        constraints: rows to keep within their bounds (elastic), or None.
        solver: the solver to use and keep the basis in (warm-starting a program of the same
            shape as its last); None: a new one.

    Returns:
        The :class:`Step`.
    """
    solver = solver if solver is not None else LinearProgramSolver()
    highspy = solver._highspy
    inf = highspy.kHighsInf
    n_terms, n_genes = jacobian.shape
    costs, lower, upper = [], [], []               # per block of variables
    row_blocks = []                                 # (matrix (rows, all columns), low, high)

    def block(cost, low, high):
        start = sum(len(c) for c in costs)
        costs.append(np.asarray(cost, dtype=float))
        lower.append(np.asarray(low, dtype=float))
        upper.append(np.asarray(high, dtype=float))
        return start

    block(np.zeros(n_genes), box_low, box_high)                     # d
    if objective == "sum":
        plus = block(weights, np.zeros(n_terms), np.full(n_terms, inf))
        minus = block(weights, np.zeros(n_terms), np.full(n_terms, inf))
    elif objective == "max":
        bound = block([1.0], [0.0], [inf])
    else:
        raise ValueError(f"objective must be 'sum' or 'max', not {objective!r}")
    if constraints is not None:
        elastic = block([PENALTY], [0.0], [inf])
    n_columns = sum(len(c) for c in costs)

    def rows(d_part, extra):
        """Sparse rows over all columns: d_part (R, D), then {first column: coefficients}
        where the coefficients are (R,) (one column) or "eye"/"-eye" (R columns)."""
        n_rows = d_part.shape[0]
        parts = [sparse.csr_matrix(d_part)]
        placed = n_genes
        for column, coefficients in sorted(extra.items()):
            if column > placed:
                parts.append(sparse.csr_matrix((n_rows, column - placed)))
            if isinstance(coefficients, str):
                sign = -1.0 if coefficients.startswith("-") else 1.0
                parts.append(sign * sparse.identity(n_rows, format="csr"))
                placed = column + n_rows
            else:
                parts.append(sparse.csr_matrix(np.asarray(coefficients, dtype=float)[:, None]))
                placed = column + 1
        if n_columns > placed:
            parts.append(sparse.csr_matrix((n_rows, n_columns - placed)))
        return sparse.hstack(parts, format="csr")

    if objective == "sum":   # value + J d = s+ - s-
        row_blocks.append((rows(jacobian, {plus: "-eye", minus: "eye"}), -value, -value))
    else:                    # -t <= value + J d <= t
        ones = np.ones(n_terms)
        row_blocks.append((rows(jacobian, {bound: -ones}), np.full(n_terms, -inf), -value))
        row_blocks.append((rows(jacobian, {bound: ones}), -value, np.full(n_terms, inf)))
    if constraints is not None:   # low - e scale <= v0 + dV d <= high + e scale
        # Every row, an infinite bound making it free, so that programs with the same
        # constraints have one shape (and a basis to warm-start from).
        c = constraints
        n_rows = c.value.size
        row_blocks.append((rows(c.jacobian, {elastic: -c.scale}), np.full(n_rows, -inf),
                           c.high - c.value))
        row_blocks.append((rows(c.jacobian, {elastic: c.scale}), c.low - c.value,
                           np.full(n_rows, inf)))
    matrix = sparse.vstack([m for m, _, _ in row_blocks], format="csc")
    matrix.eliminate_zeros()
    row_low = np.concatenate([lo for _, lo, _ in row_blocks])
    row_high = np.concatenate([hi for _, _, hi in row_blocks])

    n_rows = matrix.shape[0]
    highs = solver._solver
    highs.passModel(n_columns, n_rows, matrix.nnz, int(highspy.MatrixFormat.kColwise),
                    int(highspy.ObjSense.kMinimize), 0.0, np.concatenate(costs),
                    np.concatenate(lower), np.concatenate(upper), row_low, row_high,
                    matrix.indptr.astype(np.int32), matrix.indices.astype(np.int32),
                    matrix.data, np.zeros(n_columns, dtype=np.int32))
    if solver._basis is not None and solver._shape == (n_columns, n_rows):
        highs.setBasis(solver._basis)
    highs.run()
    if highs.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        solver._basis, solver._shape = None, None
        return Step(d=np.zeros(n_genes), predicted=float("nan"))
    solver._basis, solver._shape = highs.getBasis(), (n_columns, n_rows)
    solution = highs.getSolution()
    return Step(d=np.array(solution.col_value[:n_genes]),
                predicted=float(highs.getInfo().objective_function_value))
