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
program by the dual simplex, with only the rows that can bind (a bound is infinite where a
constraint cannot matter); its basis is handed from one program to the next (they differ
mostly in their coefficients), which makes a solve 3 to 5 times faster than from scratch, and
is plain integer data for checkpoints, so a resumed run solves the same programs to the same
bits.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse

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
        jacobian: dV, shape (R, D): a SciPy sparse array (slp's, mostly zeros) or a dense one.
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
        return Rows(
            np.concatenate([p.value for p in parts]),
            scipy.sparse.vstack([sparse_rows(p.jacobian) for p in parts], format="csr"),
            *(np.concatenate([getattr(p, name) for p in parts])
              for name in ("low", "high", "scale")))


def _rows_of(matrix: scipy.sparse.csr_array, rows: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR parts (columns, values, pointers) of a CSR matrix's ``rows`` (an index array,
    increasing): what ``matrix[rows, :]`` holds, without SciPy's general indexing and
    stacking (about 1 ms of a 45 ms program on the 4-link example)."""
    starts, ends = matrix.indptr[rows], matrix.indptr[rows + 1]
    counts = ends - starts
    pointers = np.concatenate([[0], np.cumsum(counts)])
    entries = np.repeat(starts - pointers[:-1], counts) + np.arange(pointers[-1])
    return matrix.indices[entries], matrix.data[entries], pointers


def sparse_rows(matrix) -> scipy.sparse.csr_array:
    """A matrix (dense or sparse) as a CSR array, its explicit zeros dropped."""
    if scipy.sparse.issparse(matrix):
        matrix = scipy.sparse.csr_array(matrix)
        matrix.eliminate_zeros()
        return matrix
    return scipy.sparse.csr_array(np.asarray(matrix, dtype=float))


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
#: HiGHS's basis statuses (``highspy.HighsBasisStatus``) as plain integers.
BASIC, ZERO = 1, 3


def _objects(statuses) -> np.ndarray:
    """HiGHS's basis statuses as an object array (kept as they are: converting every
    program's basis to integers and back cost about 5 ms a program on the 4-link example)."""
    array = np.empty(len(statuses), dtype=object)
    array[:] = statuses
    return array


def _codes(statuses: np.ndarray) -> np.ndarray:
    """The integer codes of an object array of HiGHS basis statuses."""
    return np.array([int(v) for v in statuses], dtype=np.int64)


@functools.lru_cache(maxsize=1)
def _statuses() -> np.ndarray:
    """HiGHS's basis statuses by integer code, an object array (highspy is imported lazily)."""
    import highspy
    return _objects([highspy.HighsBasisStatus(code) for code in range(5)])


class LinearProgramSolver:
    """One HiGHS instance for a sequence of programs, and the basis it last ended in.

    A program's rows are those of its full layout (:func:`solve_step`) that can bind: a row
    with no finite bound is left out (on the 4-link example about two thirds of them: a
    program took half the time with them out). The basis is kept with
    the layout positions of its rows, and warm-starts the next program of the same layout:
    a row in both keeps its status, a new one starts basic (its slack), and a row the last
    basis held at a bound stays in the program (free, its status ``kZero``), so the basis keeps
    as many basic variables as rows. :meth:`basis_state` and :meth:`restore_basis` give and
    take it as plain integers for checkpoints.
    """

    def __init__(self) -> None:
        import highspy
        self._highspy = highspy
        self._solver = highspy.Highs()
        # Scaling off: every array is scaled before it comes here (see the module). Dantzig's
        # pricing: the programs are small and warm-started, and the steepest edge's weights
        # cost more than they save (with both, 100 programs of the 4-link example took 6.7
        # instead of 11.4 s in the solver, the same solutions to 6 digits).
        for name, value in (("output_flag", False), ("threads", 1), ("random_seed", 0),
                            ("simplex_iteration_limit", SIMPLEX_ITERATION_LIMIT),
                            ("simplex_scale_strategy", 0),
                            ("simplex_dual_edge_weight_strategy", 0)):
            self._solver.setOptionValue(name, value)
        # The last optimal basis: HiGHS's own (its column statuses stay in it, C of them,
        # from one program to the next: reading them out and back cost about 1 ms a program),
        # its row statuses (R,) and which are not basic (R,), the rows' positions in the full
        # layout (R,), and the layout (columns, full rows); or None.
        self._basis = None
        self._rows: np.ndarray | None = None
        self._nonbasic: np.ndarray | None = None
        self._positions: np.ndarray | None = None
        self._layout: tuple[int, int] | None = None

    def basis_state(self) -> list | None:
        if self._basis is None:
            return None
        return [_codes(_objects(self._basis.col_status)).tolist(), _codes(self._rows).tolist(),
                [int(v) for v in self._positions], [int(v) for v in self._layout]]

    def restore_basis(self, state: list | None) -> None:
        self.forget()
        if state is None or len(state) != 4:      # none, or a layout this version cannot map
            return
        columns, rows, positions, layout = (np.asarray(part, dtype=np.int64) for part in state)
        if rows.shape != positions.shape or layout.shape != (2,):
            raise ValueError("solver basis of the wrong shape")
        if columns.size and (columns.min() < 0 or columns.max() >= len(_statuses())) or \
                rows.size and (rows.min() < 0 or rows.max() >= len(_statuses())):
            raise ValueError("solver basis with an unknown status")
        basis = self._highspy.HighsBasis()
        basis.col_status = _statuses()[columns].tolist()
        self._keep(basis, _statuses()[rows], positions, (int(layout[0]), int(layout[1])))

    def forget(self) -> None:
        """Drop the basis (after a program HiGHS did not solve): the next starts cold."""
        self._basis = self._rows = self._nonbasic = self._positions = self._layout = None

    def keep_rows(self, layout: tuple[int, int], binding: np.ndarray) -> np.ndarray:
        """The full layout's rows to put in the program: the binding ones (``binding``, a mask
        over the full rows) and those the last basis of the same layout held at a bound."""
        keep = binding.copy()
        if self._layout == layout:
            keep[self._positions[self._nonbasic]] = True
        return keep

    def warm_basis(self, layout: tuple[int, int], positions: np.ndarray, free: np.ndarray):
        """The last basis mapped onto a program of the same layout with rows at ``positions``
        (a row free now, ``free``, that the last basis held at a bound: nonbasic at zero), or
        None."""
        if self._layout != layout:
            return None
        status = np.full(layout[1], _statuses()[BASIC], dtype=object)
        status[self._positions] = self._rows
        nonbasic = np.zeros(layout[1], dtype=bool)
        nonbasic[self._positions] = self._nonbasic
        rows = status[positions]
        rows[nonbasic[positions] & free] = _statuses()[ZERO]
        basis = self._basis                   # its columns' statuses, as they were
        basis.row_status = rows.tolist()
        basis.valid = True
        basis.alien = basis.was_alien = True   # rows of another program: HiGHS checks it
        return basis

    def remember(self, layout: tuple[int, int], positions: np.ndarray) -> None:
        """Keep HiGHS's optimal basis of the program just solved, its rows at ``positions``
        of ``layout``."""
        basis = self._solver.getBasis()
        self._keep(basis, _objects(basis.row_status), positions.astype(np.int64), layout)

    def _keep(self, basis, rows: np.ndarray, positions: np.ndarray,
              layout: tuple[int, int]) -> None:
        self._basis, self._rows, self._positions, self._layout = basis, rows, positions, layout
        self._nonbasic = rows != _statuses()[BASIC]

    def solve(self, objective: str, value: np.ndarray, jacobian: np.ndarray,
              weights: np.ndarray, box_low: np.ndarray, box_high: np.ndarray,
              constraints: Rows | None, binding: np.ndarray | None = None,
              fixed: Rows | None = None) -> Step:
        """:func:`solve_step` with this solver's basis."""
        return solve_step(objective, value, jacobian, weights, box_low, box_high, constraints,
                          self, binding, fixed)


def solve_step(objective: str, value: np.ndarray, jacobian: np.ndarray, weights: np.ndarray,
               box_low: np.ndarray, box_high: np.ndarray, constraints: Rows | None,
               solver: LinearProgramSolver | None = None, binding: np.ndarray | None = None,
               fixed: Rows | None = None) -> Step:
    """The step d in [box_low, box_high] minimising the linearised objective.

    Args:
        objective: ``"sum"``: minimise sum_r weights_r |value_r + jacobian_r d| (the work);
            ``"max"``: minimise max_r |value_r + jacobian_r d| (the peak).
        value, jacobian: the objective's terms at x (R,) and their derivatives (R, D; dense
            or a SciPy sparse array), scaled so the objective at x is about 1.
        weights: (R,) for ``"sum"`` (ignored for ``"max"``).
        box_low, box_high: the trust region intersected with the gene bounds, (D,) each.
        constraints: rows to keep within their bounds (elastic), or None.
        solver: the solver to use and keep the basis in (warm-starting a program of the same
            layout as its last); None: a new one.
        binding: for ``"max"``, the terms (R,) that may set the maximum (the others are left
            out of the program); None: all.
        fixed: rows that hold exactly, with no elastic variable (low <= value + J d <= high),
            or None: a trust region and bounds on combinations of the variables.

    Returns:
        The :class:`Step`.

    The full layout of a program is its columns (d, then s+ and s- per term for ``"sum"`` or
    the bound t for ``"max"``, then one elastic variable) and its rows: per term the equality
    value + J d = s+ - s- (``"sum"``) or the two rows -t <= value + J d <= t (``"max"``), then
    per constraint a row for its upper bound and one for its lower. Rows with no finite bound
    are left out of the program (see :class:`LinearProgramSolver`).
    """
    solver = solver if solver is not None else LinearProgramSolver()
    highspy = solver._highspy
    jacobian = sparse_rows(jacobian)
    if constraints is not None:
        constraints = Rows(constraints.value, sparse_rows(constraints.jacobian),
                           constraints.low, constraints.high, constraints.scale)
    if fixed is not None:
        fixed = Rows(fixed.value, sparse_rows(fixed.jacobian), fixed.low, fixed.high,
                     fixed.scale)
    inf = highspy.kHighsInf
    n_terms, n_genes = jacobian.shape
    if objective not in ("sum", "max"):
        raise ValueError(f"objective must be 'sum' or 'max', not {objective!r}")
    # Columns: d, then s+ and s- (sum) or t (max), then the elastic variable.
    if objective == "sum":
        costs = [np.zeros(n_genes), weights, weights]
        lower = [box_low, np.zeros(2 * n_terms)]
        upper = [box_high, np.full(2 * n_terms, inf)]
    else:
        costs, lower, upper = [np.zeros(n_genes), [1.0]], [box_low, [0.0]], [box_high, [inf]]
    n_extra = 2 * n_terms if objective == "sum" else 1
    if constraints is not None:
        costs.append([PENALTY])
        lower.append([0.0])
        upper.append([inf])
    n_columns = n_genes + n_extra + (constraints is not None)

    # Rows of the full layout, as blocks: (jacobian (R, D), the block's one extra column and
    # its coefficients (R,) there, or None for s+ / s- of each row's own term, low, high).
    blocks = []
    if objective == "sum":   # value + J d = s+ - s-
        blocks.append((jacobian, None, None, -value, -value))
    else:                    # -t <= value + J d <= t
        on = np.ones(n_terms, dtype=bool) if binding is None else np.asarray(binding, bool)
        ones = np.ones(n_terms)
        blocks.append((jacobian, n_genes, -ones, np.full(n_terms, -inf),
                       np.where(on, -value, inf)))
        blocks.append((jacobian, n_genes, ones, np.where(on, -value, -inf),
                       np.full(n_terms, inf)))
    if constraints is not None:   # low - e scale <= v0 + dV d <= high + e scale
        c, elastic = constraints, n_columns - 1
        n_rows = c.value.size
        blocks.append((c.jacobian, elastic, -c.scale, np.full(n_rows, -inf), c.high - c.value))
        blocks.append((c.jacobian, elastic, c.scale, c.low - c.value, np.full(n_rows, inf)))
    if fixed is not None:        # low <= v0 + dV d <= high, no elastic
        blocks.append((fixed.jacobian, None, None, fixed.low - fixed.value,
                       fixed.high - fixed.value))
    row_low = np.concatenate([block[3] for block in blocks])
    row_high = np.concatenate([block[4] for block in blocks])
    layout = (n_columns, row_low.size)
    free = ~(np.isfinite(row_low) | np.isfinite(row_high))
    if objective == "sum":
        free[:n_terms] = False      # the terms' rows, always (their columns index them)
    keep = solver.keep_rows(layout, ~free)
    positions = np.flatnonzero(keep)
    row_low, row_high = row_low[positions], row_high[positions]

    # The constraint matrix, column by column (CSC): the d columns' nonzero entries over the
    # kept rows (a Jacobian in local directions is mostly zeros), then the extra columns'.
    kept_parts, extra = [], {}     # extra: {column: [(rows, coefficients)] in row order}
    start = placed = 0
    for d_part, column, coefficients, _, _ in blocks:
        kept = np.flatnonzero(keep[start:start + d_part.shape[0]])
        start += d_part.shape[0]
        kept_parts.append(_rows_of(d_part, kept))
        if column is not None:
            extra.setdefault(column, []).append((placed + np.arange(kept.size),
                                                 np.asarray(coefficients, float)[kept]))
        placed += kept.size
    n_rows = placed
    pointers = np.concatenate([[0], np.cumsum([part[0].size for part in kept_parts])])
    by_column = scipy.sparse.csr_array(
        (np.concatenate([part[1] for part in kept_parts]),
         np.concatenate([part[0] for part in kept_parts]),
         np.concatenate([[0]] + [part[2][1:] + start for part, start
                                 in zip(kept_parts, pointers[:-1])])),
        shape=(placed, n_genes)).tocsc()                          # (rows, D)
    by_column.sort_indices()                                     # by column, then row
    counts = [np.diff(by_column.indptr)]
    indices = [by_column.indices]
    data = [by_column.data]
    if objective == "sum":      # s+_k (-1) and s-_k (+1) in the row of term k (all kept)
        for sign in (-1.0, 1.0):
            counts.append(np.ones(n_terms, dtype=np.int64))
            indices.append(np.arange(n_terms))
            data.append(np.full(n_terms, sign))
    for column in sorted(extra):     # t (max), then e: one column each
        rows_of = np.concatenate([rows for rows, _ in extra[column]])
        counts.append([rows_of.size])
        indices.append(rows_of)
        data.append(np.concatenate([values for _, values in extra[column]]))
    indptr = np.concatenate([[0], np.cumsum(np.concatenate(counts))]).astype(np.int32)
    indices = np.concatenate(indices).astype(np.int32)
    data = np.concatenate(data)

    highs = solver._solver
    highs.passModel(n_columns, n_rows, data.size, int(highspy.MatrixFormat.kColwise),
                    int(highspy.ObjSense.kMinimize), 0.0,
                    np.concatenate([np.asarray(c, dtype=float) for c in costs]),
                    np.concatenate([np.asarray(c, dtype=float) for c in lower]),
                    np.concatenate([np.asarray(c, dtype=float) for c in upper]),
                    row_low, row_high, indptr, indices, data,
                    np.zeros(n_columns, dtype=np.int32))
    basis = solver.warm_basis(layout, positions, free[positions])
    if basis is not None:
        highs.setBasis(basis)
    highs.run()
    if highs.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        solver.forget()
        return Step(d=np.zeros(n_genes), predicted=float("nan"))
    solver.remember(layout, positions)
    solution = highs.getSolution()
    return Step(d=np.array(solution.col_value[:n_genes]),
                predicted=float(highs.getInfo().objective_function_value))
