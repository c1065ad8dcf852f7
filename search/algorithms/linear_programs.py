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
    """A solved program: the step ``d`` (D,), the model's objective at x + d (scaled, elastic
    penalty included) and the solver's basis (plain integers)."""

    d: np.ndarray
    predicted: float
    basis: tuple[list[int], list[int]] | None


def _highs():
    import highspy
    solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    solver.setOptionValue("threads", 1)
    solver.setOptionValue("random_seed", 0)
    return highspy, solver


def solve_step(objective: str, value: np.ndarray, jacobian: np.ndarray, weights: np.ndarray,
               box_low: np.ndarray, box_high: np.ndarray, constraints: Rows | None,
               basis: tuple[list[int], list[int]] | None = None) -> Step:
    """The step d in [box_low, box_high] minimising the linearised objective.

    Args:
        objective: ``"sum"``: minimise sum_r weights_r |value_r + jacobian_r d| (the work);
            ``"max"``: minimise max_r |value_r + jacobian_r d| (the peak).
        value, jacobian: the objective's terms at x (R,) and their derivatives (R, D), scaled
            so the objective at x is about 1.
        weights: (R,) for ``"sum"`` (ignored for ``"max"``).
        box_low, box_high: the trust region intersected with the gene bounds, (D,) each.
        constraints: rows to keep within their bounds (elastic), or None.
        basis: the basis of the previous program of the same shape, or None.

    Returns:
        The :class:`Step`.
    """
    highspy, solver = _highs()
    inf = highspy.kHighsInf
    n_terms, n_genes = jacobian.shape
    columns, costs, lower, upper = [], [], [], []   # per block of variables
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
        c = constraints
        finite_high, finite_low = np.isfinite(c.high), np.isfinite(c.low)
        if finite_high.any():
            row_blocks.append((rows(c.jacobian[finite_high], {elastic: -c.scale[finite_high]}),
                               np.full(int(finite_high.sum()), -inf),
                               (c.high - c.value)[finite_high]))
        if finite_low.any():
            row_blocks.append((rows(c.jacobian[finite_low], {elastic: c.scale[finite_low]}),
                               (c.low - c.value)[finite_low],
                               np.full(int(finite_low.sum()), inf)))
    matrix = sparse.vstack([m for m, _, _ in row_blocks], format="csc")
    matrix.eliminate_zeros()
    row_low = np.concatenate([lo for _, lo, _ in row_blocks])
    row_high = np.concatenate([hi for _, _, hi in row_blocks])

    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = n_columns, matrix.shape[0]
    lp.col_cost_ = np.concatenate(costs)
    lp.col_lower_ = np.concatenate(lower)
    lp.col_upper_ = np.concatenate(upper)
    lp.row_lower_, lp.row_upper_ = row_low, row_high
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = matrix.indptr.astype(np.int32)
    lp.a_matrix_.index_ = matrix.indices.astype(np.int32)
    lp.a_matrix_.value_ = matrix.data
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n_columns, matrix.shape[0]
    solver.passModel(lp)
    if basis is not None and len(basis[0]) == n_columns and len(basis[1]) == matrix.shape[0]:
        warm = highspy.HighsBasis()
        warm.col_status = [highspy.HighsBasisStatus(v) for v in basis[0]]
        warm.row_status = [highspy.HighsBasisStatus(v) for v in basis[1]]
        solver.setBasis(warm)
    solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return Step(d=np.zeros(n_genes), predicted=float("nan"), basis=None)
    solution = solver.getSolution()
    found = solver.getBasis()
    return Step(d=np.array(solution.col_value[:n_genes]),
                predicted=float(solver.getInfo().objective_function_value),
                basis=([int(s) for s in found.col_status], [int(s) for s in found.row_status]))
