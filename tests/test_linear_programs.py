"""The trust-region programs of slp (``algorithms.linear_programs``): every program's optimum
equals an independent solve of its full form (scipy's ``linprog``, every row in it), from a
cold start and warm-started from the last program's basis, also when rows that bound the last
optimum are free in the next (the basis maps them by their positions in the layout)."""
import numpy as np
import pytest
from scipy.optimize import linprog

from search.algorithms.linear_programs import (PENALTY, LinearProgramSolver, Rows,
                                               solve_step)


def reference(objective, value, jacobian, weights, box_low, box_high, constraints, binding,
              fixed=None):
    """The same program written out in full: variables d, then t_r >= |term_r| (sum) or one
    t >= |term_r| (max), then the elastic e; every row, the free ones as none."""
    n_terms, n_genes = jacobian.shape
    rows, bounds_high = [], []

    def row(d_part, extra_column, coefficient):
        r = np.zeros(n_columns)
        r[:n_genes] = d_part
        if extra_column is not None:
            r[extra_column] += coefficient
        return r

    n_t = n_terms if objective == "sum" else 1
    n_columns = n_genes + n_t + (constraints is not None)
    e = n_genes + n_t
    for k in range(n_terms):
        if objective == "max" and binding is not None and not binding[k]:
            continue
        t = n_genes + (k if objective == "sum" else 0)
        for sign in (1.0, -1.0):          # sign (value + J d) <= t
            r = row(sign * jacobian[k], t, -1.0)
            rows.append(r)
            bounds_high.append(-sign * value[k])
    if constraints is not None:
        c = constraints
        for k in range(c.value.size):
            if np.isfinite(c.high[k]):    # v + J d - e scale <= high
                rows.append(row(c.jacobian[k], e, -c.scale[k]))
                bounds_high.append(c.high[k] - c.value[k])
            if np.isfinite(c.low[k]):     # -(v + J d) - e scale <= -low
                rows.append(row(-c.jacobian[k], e, -c.scale[k]))
                bounds_high.append(c.value[k] - c.low[k])
    if fixed is not None:                 # low <= v + J d <= high, no elastic
        for k in range(fixed.value.size):
            rows.append(row(fixed.jacobian[k], None, 0.0))
            bounds_high.append(fixed.high[k] - fixed.value[k])
            rows.append(row(-fixed.jacobian[k], None, 0.0))
            bounds_high.append(fixed.value[k] - fixed.low[k])
    cost = np.zeros(n_columns)
    cost[n_genes:n_genes + n_t] = weights if objective == "sum" else 1.0
    if constraints is not None:
        cost[e] = PENALTY
    bounds = list(zip(box_low, box_high)) + [(0, None)] * (n_columns - n_genes)
    result = linprog(cost, A_ub=np.array(rows), b_ub=np.array(bounds_high), bounds=bounds,
                     method="highs")
    assert result.status == 0
    return result.fun


def program(rng, n_terms=30, n_genes=6, n_rows=40, free_share=0.5):
    value = rng.normal(size=n_terms)
    jacobian = rng.normal(size=(n_terms, n_genes))
    weights = rng.uniform(0.5, 1.5, n_terms)
    c_value = rng.uniform(-0.8, 0.8, n_rows)
    free = rng.uniform(size=n_rows) < free_share
    high = np.where(free, np.inf, 1.0)
    low = np.where(free, -np.inf, -1.0)
    constraints = Rows(c_value, rng.normal(size=(n_rows, n_genes)), low, high,
                       rng.uniform(0.5, 2.0, n_rows))
    return value, jacobian, weights, constraints


@pytest.mark.parametrize("objective", ["sum", "max"])
def test_a_sequence_of_programs_matches_their_full_forms(objective):
    rng = np.random.default_rng(7)
    solver = LinearProgramSolver()
    value, jacobian, weights, constraints = program(rng)
    radius = 0.5
    last = np.zeros(jacobian.shape[1])      # the last program's optimal step
    for k in range(12):
        # Each program moves its data a little, as slp's do, and frees or binds some rows:
        # every third one frees every row the last optimum held at a bound.
        value = value + 0.05 * rng.normal(size=value.size)
        jacobian = jacobian + 0.05 * rng.normal(size=jacobian.shape)
        c = constraints
        low, high = c.low.copy(), c.high.copy()
        flip = rng.uniform(size=low.size) < 0.2
        low[flip] = np.where(np.isfinite(low[flip]), -np.inf, -1.0)
        high[flip] = np.where(np.isfinite(high[flip]), np.inf, 1.0)
        if k % 3 == 2:
            active = np.abs(c.value + c.jacobian @ last) >= 1.0 - 1e-7
            low[active], high[active] = -np.inf, np.inf
        constraints = Rows(c.value + 0.02 * rng.normal(size=c.value.size), c.jacobian,
                           low, high, c.scale)
        binding = np.abs(value) >= 0.5 * np.abs(value).max() if objective == "max" else None
        box = np.full(jacobian.shape[1], radius)
        step = solver.solve(objective, value, jacobian, weights, -box, box, constraints,
                            binding)
        expected = reference(objective, value, jacobian, weights, -box, box, constraints,
                             binding)
        assert step.predicted == pytest.approx(expected, rel=1e-7, abs=1e-9)
        cold = solve_step(objective, value, jacobian, weights, -box, box, constraints,
                          binding=binding)
        assert cold.predicted == pytest.approx(expected, rel=1e-7, abs=1e-9)
        last = step.d


def test_the_basis_round_trips_through_plain_data():
    rng = np.random.default_rng(3)
    value, jacobian, weights, constraints = program(rng)
    box = np.full(jacobian.shape[1], 0.3)
    solver = LinearProgramSolver()
    solver.solve("sum", value, jacobian, weights, -box, box, constraints)
    state = solver.basis_state()
    again = LinearProgramSolver()
    again.restore_basis(state)
    assert again.basis_state() == state
    moved = value + 0.01
    a = solver.solve("sum", moved, jacobian, weights, -box, box, constraints)
    b = again.solve("sum", moved, jacobian, weights, -box, box, constraints)
    np.testing.assert_array_equal(a.d, b.d)


@pytest.mark.parametrize("objective", ["sum", "max"])
def test_fixed_rows_hold_exactly_where_crossing_them_would_pay(objective):
    """Rows given as ``fixed`` (slp's trust region on combinations of its variables) have no
    elastic variable: the optimum is the full form's, and it stays within them though every
    program would gain by leaving them (they are far tighter than the box)."""
    rng = np.random.default_rng(11)
    solver = LinearProgramSolver()
    value, jacobian, weights, constraints = program(rng)
    n_genes = jacobian.shape[1]
    box = np.full(n_genes, 10.0)
    for k in range(6):
        value = value + 0.05 * rng.normal(size=value.size)
        mix = rng.normal(size=(8, n_genes))
        fixed = Rows(0.01 * rng.normal(size=8), mix, np.full(8, -0.05), np.full(8, 0.05),
                     np.ones(8))
        binding = np.abs(value) >= 0.5 * np.abs(value).max() if objective == "max" else None
        step = solver.solve(objective, value, jacobian, weights, -box, box, constraints,
                            binding, fixed)
        expected = reference(objective, value, jacobian, weights, -box, box, constraints,
                             binding, fixed)
        assert step.predicted == pytest.approx(expected, rel=1e-7, abs=1e-9)
        combination = fixed.value + mix @ step.d
        assert np.all(np.abs(combination) <= 0.05 + 1e-9)
        free = solve_step(objective, value, jacobian, weights, -box, box, constraints,
                          binding=binding)
        assert free.predicted < step.predicted - 1e-6    # leaving them would pay
