"""The least peak torque a dense family itself can reach from a start: IPOPT (CasADi) on its genes.

``tests/collocation.py`` gives the task's optima over all motions (piecewise-linear accelerations
on a fine mesh, free to jump). This gives the optimum within the family a front config searches,
from one start, so that a search's lowest peak can be split into what the family cannot do and
what the search did not find:

    minimise t  subject to  -t <= Gamma_s,i(x) / P0 <= t  at every node s of the family's
    quadrature and joint i, the arm's torque limits |Gamma_s,i| <= L_i and joint limits at the
    same nodes, and the genes x within the problem's bounds (``Problem.bounds``, normalised),

with the states (q, qd, qdd) at the nodes affine in the genes (the family's own map, taken from
``DenseSpline.states`` on the unit genomes) and the torques the symbolic recursive Newton-Euler of
``tests/collocation.py``; P0 is the start's peak. IPOPT uses the exact Hessian of this smooth
epigraph form. The joint limits hold at the nodes only (the problem checks them on the task's
grid too), so a result can break them slightly between nodes.

Measured (IPOPT, default options of ``tests/collocation.py``), against the collocation minimum
peaks of ``tests/data/optima``:

* vertical paper arm (``paper_vertical_front``, min peak 0.0511 Nm): 0.0579 Nm (1.13x) from the
  family's trapezoid start, 0.0701 Nm (1.37x) from the smooth (quintic) start: several basins;
* 4-link arm with limits (``four_link_front``, 0.2707 Nm): 0.2764 Nm (1.02x) from the smooth
  start, where slp's peak stage ends at 1.23x (these with 24 knots; with the 32 of
  ``configs/paper_spline_front.yaml``: 0.3137 Nm, 1.16x, in 102 iterations, 351 s on a busy
  core, where slp's peak stage from the same start is at 1.21x after 148 programs and 1.14x
  after 400).

Command (from the repository's root):

    python tests/dense_peak_oracle.py CONFIG [--smooth] [--set key=value ...]

prints the start's peak and the optimum's (peak, W and violation by ``Problem.evaluate``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import collocation  # noqa: E402  (tests/collocation.py, beside this file)


def least_peak(problem, start: np.ndarray, max_iter: int = 3000) -> tuple[np.ndarray, dict]:
    """The genome (D,) of the least peak torque IPOPT reaches from ``start`` (D,), and IPOPT's
    statistics; ``problem`` a :class:`search.problem.problem.Problem` of a dense family."""
    family, task, arm = problem.family, problem.task, problem.robot
    low, high = problem.bounds()
    span = np.where(high > low, high - low, 1.0)
    n_genes, n_joints = problem.n_genes, task.n_joints
    times, _ = family.quadrature(np.zeros((1, n_genes)), task)
    n_nodes = times.size
    unit = np.vstack([np.zeros(n_genes), np.eye(n_genes)])
    x = ca.MX.sym("x", n_genes)
    genes = ca.DM(low) + ca.DM(span) * x
    states = []
    for values in family.states(unit, times, task):           # each (D + 1, S, J), affine
        offset = values[0].ravel()
        slope = (values[1:] - values[0]).reshape(n_genes, -1).T  # (S J, D)
        states.append(ca.reshape(ca.DM(offset) + ca.DM(slope) @ genes, n_joints, n_nodes))
    torque = collocation.torque_function(arm).map(n_nodes)(*states)   # (J, S)
    scale = float(np.abs(problem.node_values(start[None]).torque).max())
    flat = ca.vec(torque)
    t = ca.MX.sym("t")
    rows = [t - flat / scale, t + flat / scale]
    if problem.torque_limits is not None:
        limits = np.tile(problem.torque_limits, n_nodes)
        kept = np.flatnonzero(np.isfinite(limits)).tolist()
        relative = flat[kept] / ca.DM(limits[kept])
        rows += [1 - relative, 1 + relative]
    if arm.joint_limits is not None:
        bounds = np.array(arm.joint_limits, dtype=float)
        angles = ca.vec(states[0])
        for column, sign in ((0, 1.0), (1, -1.0)):
            edge = np.tile(bounds[:, column], n_nodes)
            kept = np.flatnonzero(np.isfinite(edge)).tolist()
            rows.append(sign * (angles[kept] - ca.DM(edge[kept])))
    solver = ca.nlpsol("dense_peak", "ipopt", {"x": ca.vertcat(x, t), "f": t,
                                                "g": ca.vertcat(*rows)},
                       {**collocation.IPOPT_OPTIONS, "ipopt.max_iter": max_iter, "expand": True})
    begin = np.clip((start - low) / span, 0.0, 1.0)
    result = solver(x0=np.append(begin, 1.0), lbx=np.append(np.zeros(n_genes), 0.0),
                    ubx=np.append(np.ones(n_genes), np.inf), lbg=0.0, ubg=np.inf)
    best = np.array(result["x"]).ravel()[:n_genes]
    return low + best * span, solver.stats()


def main(argv: list[str] | None = None) -> int:
    from search.config import load_config
    from search.config.build import build_problem
    from search.trajectories.dense import DenseSpline
    parser = argparse.ArgumentParser(prog="tests/dense_peak_oracle.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("config")
    parser.add_argument("--smooth", action="store_true",
                        help="start from Problem.initial_genome(smooth=True)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    overrides = [tuple(text.split("=", 1)) for text in args.set]
    problem = build_problem(load_config(args.config, overrides)[0])
    if not isinstance(problem.family, DenseSpline):
        parser.error("the config's family must be dense")
    start = problem.initial_genome(smooth=args.smooth)
    began = time.perf_counter()
    genome, stats = least_peak(problem, start)
    both = problem.evaluate(np.vstack([start, genome]))
    print(f"start peak {both.second[0]:.6g} Nm; optimum peak {both.second[1]:.6g} Nm, "
          f"W {both.first[1]:.6g} J, violation {both.violation[1]:.3g}; "
          f"{stats['return_status']}, {stats['iter_count']} iterations, "
          f"{time.perf_counter() - began:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
