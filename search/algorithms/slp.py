"""Sequential linear programming (SLP) with a trust region: the lowest-work motion, the
lowest-peak motion and the front of work against peak torque between them, with no unit in
its settings.

Each step linearises the objectives' integrands at the nodes they sum over
(:meth:`search.problem.problem.Problem.node_values`: W = sum_s w_s |p_s|, peak = max_s |Gamma_s|)
around the current genome x by forward differences, in one generation (one vectorized
evaluation; see "Forward differences" below), and solves the linear program of
``algorithms.linear_programs`` for a step within a box of half-width r (in normalised genes, a
fraction of each gene's range). The
step is taken when the true merit improves by at least a tenth of what the model predicted
(r doubles when the model was good, else it shrinks); a stage ends when r falls below
``MIN_RADIUS`` or after ``stage_steps`` programs.

Stages:

1. the lowest total work W (the first objective), from the run's smooth start (the straight
   line under a quintic time law, ``Algorithm.smooth_start``: its peak acceleration is a
   quarter of the trapezoid's, which on an arm with torque limits starts far outside them; on
   the 4-link example the lowest W went from 1.19 to 1.09 times the collocation optimum), then
   again from the geodesic start (``geodesic_start``: the same time law along the geodesic of
   the arm's kinetic-energy metric, the path of the lowest-work motion's coast; on arms
   without gravity), keeping the second's result where it is better by more than ``MERGED``
   (``_better_work``): on the held-out 3-link example of ``tests/data/optima`` (a large move)
   the lowest W went from 1.065 to 1.024 times the optimum, on the 4-link example from 1.039
   to 1.013;
2. the lowest peak torque P_min, from the first lowest-work result (skipped when
   ``front_points`` is 0);
3. a sweep of peak limits down from the lowest-work motion's peak P_W, each stage minimising
   W subject to peak <= P_k from the last stage's motion (the lowest-work one for the first;
   just outside its limit, the programs bring it inside): a continuation along the front from
   its low-work end, on while its stages reach their limits, past P_min too (on the 2-link
   example with 32 knots the lowest-peak stage stopped at 1.44 times the minimum, the sweep
   reached 1.02 times);
   - at ``front_points`` - 1 anchors, limits evenly spaced in log between P_W and P_min, a
     second stage starts again from the lowest-work motion (an extreme stage's budget), and
     the sweep goes on from the better of the two (``_anchors``): a continuation alone drifts
     onto poorer branches of the front (the 4-link example's middle was 1.12-1.18 times the
     optima, a stage there from the lowest-work motion 1.06 times);
   - where an anchor's motion beats the down sweep's by more than ``MERGED``, stages go back
     up the down sweep's limits from it, while they beat its results (``_plan_back``);
4. the lowest peak again, from the lowest-peak motion any stage found (the down sweep's
   tightest, often below the first lowest-peak stage's: on the 4-link example 0.297 against
   0.304 Nm, the minimum being 0.271);
5. a sweep up again from the lowest peak either found (1 + ``TIGHTEST``) (the least work among
   the lowest-peak motions, which are many), each stage from the best motion within its limit
   (its tighter neighbour's, of either sweep), until it meets the down sweep (``MERGED``): the
   front's tight end is steep, and the down sweep arrives there from far;
6. then, while the budget lasts, limits placed in the front's gaps: between the two
   neighbouring stage results whose works differ most, if by more than ``GAP`` times, a limit
   at the geometric mean of their peaks (at most ``MAX_REFINEMENTS`` x ``front_points`` such
   stages; never between peaks within ``NARROWEST`` of each other).

Each sweep places its next limit from the front's slope at its last two results, so that
neighbouring results differ by about ``WORK_STEP`` in work (wherever a user reads the front, a
point lies within about that much of it), or by more where the budget left would not pay for
such steps to the end of the sweep's range, in steps of at most (P_W / P_min)^(1 / front_points)
in peak. A peak-limited stage ends when it stalls (``STALL``): started from its neighbour's
motion, it is near its optimum within a few programs; one still gaining more than ``PROGRESS``
over its last ``stage_steps`` programs goes on, up to ``LIMIT_EXTENDED_STEPS`` x
``stage_steps``.

The two extreme stages may take ``EXTREME_STEPS`` times ``stage_steps`` programs: each end of
the front is a target of its own, and every other stage starts from one of them; while one still
gains more than ``PROGRESS`` of its merit over its last window of programs it goes on,
``stage_steps`` at a time, up to ``EXTENDED_STEPS`` x ``stage_steps`` (with gravity the
lowest-peak motion is far from the lowest-work one).
So every limit derives from the task (its own two extreme motions), nothing is in Nm or J, and a
config works on any arm. The runner's archive of every evaluated genome holds the front.

Constraints (the robot's and the run's torque limits, the robot's joint and velocity limits,
the stage's peak limit) are rows of the program with an elastic variable, aimed ``MARGIN``
inside their bounds; the joint and velocity limits hold on the task's grid, where the problem
checks them: each node's row carries its cell's extremes there at x
(``NodeValues.angle_range``, ``speed_range``; at the nodes alone, the Panda example's
lowest-peak stage ended 0.6 % over a speed limit between them, infeasible, at 19.2 Nm, and the
run's lowest peak was 35.5 Nm); the merit is the objective
(relative to its value at the stage's start) plus ``PENALTY`` times the largest relative excess.
A stage reports its last x, or where that has some excess, its best x without.

Variables: where the problem has local step directions (``Problem.step_directions``: the dense
family's rest-to-rest B-spline bumps, each changing the motion over four knot intervals only),
the programs' variables are the bumps' amplitudes z and the forward differences step along
them, so a node's rows depend on the few bumps over its interval: on the 4-link example 11% of
the linearisation's entries are not zero, against all of them in the genes, and a program
solves 2 to 5 times faster. The trust region stays the genes' box, as rows that hold exactly
(|directions z| <= radius, within the genes' bounds). Without directions the variables are the
genes.

Forward differences: with the genes as variables, x and one genome a gene (D + 1). With the
local directions, the problem says which nodes each bump changes (``direction_nodes``, measured
once), and bumps that share no node and no gene take their differences in one genome together
(:func:`difference_groups`), each node's change being its own bump's: the dense family's bumps
fall in 4 J groups whatever the knots, so a program costs 4 J + 1 genomes (17 instead of 129 on
the 4-link example, with 32 knots). The Jacobian is then exactly zero outside the bumps'
intervals, so HiGHS gets a sparse matrix (the rounding noise there had been entries): on that
example ``search bench --slp 120`` took 7.1 instead of 16.8 s, the linear program 46 instead of
113 ms and the evaluation 7 instead of 21 ms a program. The Jacobians are SciPy sparse arrays
whose pattern (which entries a bump changes) is built once a run (``_pattern``), and the
program's matrix is assembled from their kept rows as they are: a dense Jacobian and its
``nonzero`` had cost 4 ms of a 45 ms program (with HiGHS's basis kept as its own object and
the grid's spline bases built once, the 4-link front's search took 144 against 155 s, the same
programs but for the rounding of a correction's product).

Deterministic: no random draw; the solver's basis is carried from program to program and is in
the checkpointed state, so a resumed run solves the same programs to the same bits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse

from search.algorithms.base import Algorithm, parameter_keys
from search.algorithms.linear_programs import PENALTY, LinearProgramSolver, Rows
from search.dynamics.keys import at_least, key, non_negative
from search.problem.problem import NodeValues, Objectives

#: Forward-difference step in normalised genes (a fraction of each gene's range): the square
#: root of the machine epsilon, scaled down for the objectives' curvature.
DIFFERENCE_STEP = 1e-7
#: The first trust-region half-width, and its largest, in normalised genes.
FIRST_RADIUS, MAX_RADIUS = 0.05, 0.5
#: A stage ends when the trust region's half-width falls below this.
MIN_RADIUS = 1e-6
#: A step is taken when it gains at least this fraction of the predicted gain; the trust region
#: grows after a step gaining more than ``GOOD`` of it.
ACCEPT, GOOD = 0.1, 0.75
#: A refused step whose constraints the curvature took past their limits gets one second-order
#: correction (:meth:`SequentialLP._correct`): with ``PENALTY`` on the excess, the 4-link
#: example's stage at 0.60 Nm refused every step that took a torque a few 1e-5 past its limit
#: and crept in steps of 1e-3 of the genes' ranges (its work from 1.03 to 0.909 J in 100
#: programs; 0.852 J with the corrections, of which 2 in 3 were taken). So does every refused
#: step of a lowest-peak stage, whose objective is the torques themselves (the maximum of
#: their model is what the curvature spoils): on the 4-link example such a stage went from
#: 0.303 to 0.289 Nm in 200 programs, against 0.297 Nm without (its trust region 10 times
#: wider).
#: The stages of the sweeps (see ``SequentialLP._plan_sweep``).
SWEEPS = ("down", "anchor", "back", "tight", "up")
#: Gap refinement: neighbouring front points whose works differ by more than this factor get a
#: stage between them.
GAP = 1.04
#: The sweep's steps: each next limit is placed so that its work is about this fraction below
#: its tighter neighbour's (from the front's slope at the last two results), so that any peak
#: limit a user reads the front at has a point within about this much of its work; at most
#: (P_W / P_min)^(1 / front_points) above the last limit, at least ``NARROWEST``.
WORK_STEP = 0.03
#: ... or wider, where the budget left would not pay for the rest of the sweep's range in
#: such steps: each step is then that range in work (to the lowest-peak motion's work for the
#: down sweep, the lowest-work motion's for the up one) over the stages the budget left buys
#: at the sweep's recent cost per stage, so that the sweep reaches the end of its range
#: whatever the budget. (With ``WORK_STEP`` alone, the 4-link example's down sweep spent the
#: whole budget by 0.61 Nm of a range from 1.0 to 0.33 Nm, and the tight half of its front had
#: no point but the lowest-peak motion: 1.56 to 1.98x the optimum there, 1.26 to 1.56x with
#: the wider steps.) The recent cost is the mean over the sweep's last ``RECENT`` stages.
RECENT = 5
#: A peak-limited stage ends early when its merit gained less than this fraction over its last
#: ``STALL_STEPS`` programs: its neighbour's motion, which it starts from, is near its optimum.
STALL, STALL_STEPS = 1e-3, 5
#: The up sweep ends where its result gains less than this fraction of work on the down
#: sweep's best within the same limit: the two have met.
MERGED = 5e-3
#: The programs keep every constraint this much inside its bounds (a fraction of the limit, of
#: the joint's range): the problem's feasibility is exact, and a step that ends on a limit
#: overshoots it by the model's error (on the 4-link arm the lowest-work stage crawled along its
#: torque limits 1e-6 outside them, infeasible to the end).
MARGIN = 1e-4
#: ... and a torque's rows further inside, by the excess the torques' curvature gave the stage's
#: last refused step, scaled to the trust region (``AIM_SAFETY`` x excess / step^2 x radius^2,
#: at most ``MAX_AIM``): on the 4-link example a stage's steps along its torque limits each
#: overshot them by about 8e-4 and were refused, then corrected (two programs a step).
AIM_SAFETY, MAX_AIM = 1.5, 0.01
#: The linear programs hold a torque's rows (of a limit, or of the peak being minimised) only
#: where it is at least this fraction of its limit (of the peak) at the current genome.
ACTIVE = 0.5
#: The two extreme stages (lowest work, lowest peak) may take this many times ``stage_steps``:
#: every other stage starts from one of them, and the ends of the front are targets of their own.
EXTREME_STEPS = 3
#: An extreme stage that gained more than ``PROGRESS`` of its merit over its last window of
#: programs (its first ``EXTREME_STEPS`` x ``stage_steps``, then ``stage_steps`` at a time) goes
#: on for another ``stage_steps``, up to ``EXTENDED_STEPS`` x ``stage_steps`` in all.
PROGRESS, EXTENDED_STEPS = 0.02, 12
#: ... and a peak-limited stage, up to this many times ``stage_steps``: with gravity the front
#: bends where the lifting motions of least work give way to swinging ones, and there each
#: limit's motion lies far from its neighbour's. On a held-out 3-link arm lifting in a vertical
#: plane in 2 s (``tests/data/optima``' collocation: W at the net work down to 1.21 Nm) the
#: down sweep's stages ended on their budget, still gaining, and the front was up to 1.74 times
#: the optimum below 2.3 Nm, its lowest peak 1.55 times the minimum; with 2 times, 1.05 and
#: 1.36 (with 4, the same there, but the 4-link example's worst point 1.117 against 1.098).
LIMIT_EXTENDED_STEPS = 2
#: The tightest limit lies this fraction above the lowest peak: the lowest-peak stage minimises
#: the peak alone, and many motions share nearly that peak; this stage finds the least work
#: among them.
TIGHTEST = 1e-3
#: Gaps between points whose peaks differ by less than this factor are not refined further.
NARROWEST = 1.01
#: Gap refinement adds at most this many times ``front_points`` stages.
MAX_REFINEMENTS = 3
#: A stage's result counts as within a peak limit up to this relative excess (its own limit's
#: program ends within the solver's tolerances of it, not exactly on it).
LIMIT_SLACK = 1e-5


@dataclass(frozen=True)
class SLPParameters:
    """What SLP reads from ``algorithm``."""

    evaluations: int                    # the budget, every stage together
    front_points: int = key(
        "slp: the front of work against peak torque, its limits swept between the task's "
        "lowest-peak and lowest-work motions in at least this many steps (more where the "
        "front is steep), restarting from the lowest-work motion at this many less one "
        "anchors; 0: the lowest work alone", non_negative,
        default=8)
    stage_steps: int = key(
        "slp: linear programs per stage at most (each one generation of 4 J + 1 genomes "
        "with the dense family's local directions, else D + 1)",
        at_least(1), default=60)


@dataclass
class Stage:
    """One stage: what it minimises and under which peak limit (Nm, derived from the task)."""

    kind: str                 # "work" or "peak"
    limit: float | None       # the stage's peak limit (None: the robot's limits only)
    role: str = "extreme"     # "extreme"; the sweeps' (``SWEEPS``): "down", "anchor" (the
                              # down sweep restarted from the lowest-work motion), "back" (up
                              # again from an anchor), "tight" (the lowest peak again), "up";
                              # "gap" (refinement)


class SequentialLP(Algorithm):
    name = "slp"
    description = ("sequential linear programming on the objectives' nodes: the lowest-work "
                   "and lowest-peak motions and a front of peak limits between them")
    Parameters = SLPParameters
    keys = parameter_keys(SLPParameters)
    memory_what = "the linearisation, (nodes x joints) x genes"
    needs_nodes = True
    deterministic = True
    smooth_start = True
    geodesic_start = True
    uses_directions = True
    objectives = ("absolute_work", "peak_torque")
    modelled_limits = frozenset({"torque", "joint", "velocity"})

    @classmethod
    def budget_text(cls, config) -> str:
        return f"{config.evaluations} evaluations, {config.front_points} front points"

    @classmethod
    def generation_size(cls, config, largest: bool = True, genes: int = 0
                        ) -> tuple[int, str]:
        # x and its forward differences: at most D + 1 (fewer with grouped directions)
        return genes + 1, ""

    def __init__(self, low, high, config, seed, initial: np.ndarray | None = None, *,
                 directions: np.ndarray | None = None,
                 direction_nodes: np.ndarray | None = None,
                 work_start: np.ndarray | None = None):
        super().__init__(low, high, config, seed, initial)
        self._span, self._initial = self._normalised_start(initial)
        # The lowest-work stage's second start, or None (see the module's stage 1 and
        # ``_better_work``); the lowest-peak stage starts from the first's result, as without
        # it (from the geodesic's, the vertical example's lowest peak was 1.26x, not 1.12x).
        self._work_start = (None if work_start is None else
                            self._normalised_start(work_start)[1])
        self.straight_work: dict | None = None   # the first lowest-work result, while the
                                                  # geodesic start's is run or after it
        # The programs' variables: steps along these directions in normalised genes (D, K),
        # or None for steps in the genes themselves (see the module's "Variables").
        self._directions = None if directions is None else np.array(directions, dtype=float)
        if self._directions is not None and self._directions.shape[0] != self.n_genes:
            raise ValueError(f"directions must have {self.n_genes} rows, got "
                             f"{self._directions.shape}")
        # Which nodes each variable changes (K, S), and the variables' groups: one forward
        # difference a group (see the module's "Forward differences").
        variables = self.n_genes if self._directions is None else self._directions.shape[1]
        self._nodes = None
        if direction_nodes is not None and self._directions is not None:
            self._nodes = np.asarray(direction_nodes, dtype=bool)
            if self._nodes.shape[0] != variables:
                raise ValueError(f"direction_nodes must have {variables} rows, got "
                                 f"{self._nodes.shape}")
            self._group_of = difference_groups(self._nodes, self._directions != 0)
        else:
            self._group_of = np.arange(variables)
        self._groups = np.arange(self._group_of.max() + 1)[:, None] == self._group_of[None, :]
        self._patterns: dict = {}      # the Jacobians' sparsity by nodes used (``_pattern``)
        self.last_z: np.ndarray | None = None   # the last program's step (with directions)
        self._sparse_directions = (None if self._directions is None else
                                   scipy.sparse.csr_array(self._directions))
        self._inverse_norm = (None if self._directions is None else
                              float(np.abs(np.linalg.pinv(self._directions)).sum(axis=1).max()))
        self.torque_limits: np.ndarray | None = None    # from the problem's node values
        self.joint_limits: np.ndarray | None = None
        self.speed_limits: np.ndarray | None = None
        self.stages: list[Stage] = [Stage("work", None)]
        if self.parameters.front_points > 0:
            self.stages.append(Stage("peak", None))
        self.results: list[dict] = []      # per finished stage: x, work, peak, feasible
        self.refinements = 0
        self.solver = LinearProgramSolver()
        self._begin_stage(self._initial)

    # -- the stage machine
    def _begin_stage(self, start: np.ndarray) -> None:
        self.stage_index = len(self.results)
        self.stage_told = self.told   # evaluations when the stage began
        self.x = None                 # the current genome (normalised), once evaluated
        self.candidate = np.array(start, dtype=float)
        self.radius = FIRST_RADIUS
        self.steps = 0
        self.scale = None             # the objective at the stage's first genome
        self.merit_x = math.inf
        self.within: dict | None = None   # the stage's best x with no excess (its values)
        self.correcting = False           # whether the candidate is a corrected step
        self.curvature = 0.0              # the torques' last overshoot / step^2 (see AIM_SAFETY)
        self.window_merit = math.inf      # the merit when the extreme stage's last window began
        self.extra = 0                    # programs granted beyond the stage's first budget
        self.merits: list[float] = []     # the merit at x after each program (stall test)
        self.model: dict | None = None    # the linearisation at x
        self.predicted = math.nan
        self.finished = False

    @property
    def stage(self) -> Stage:
        return self.stages[self.stage_index]

    @property
    def done(self) -> bool:
        return self.finished or self.told >= self.parameters.evaluations

    @property
    def total_generations(self) -> None:
        # Not known: stages end when they stall and the plan where the sweeps meet, mostly long
        # before the budget (the 4-link front: about 3,050 of the 5,883 programs its budget
        # would pay for), so a bar with the budget's total stopped near half; it counts instead.
        return None

    @property
    def stencil_size(self) -> int:
        """Genomes a program's linearisation evaluates: x and one a group of variables."""
        return len(self._groups) + 1

    def ask(self) -> np.ndarray:
        y = self.candidate
        if self._directions is None:
            step = np.where(y + DIFFERENCE_STEP <= 1.0, DIFFERENCE_STEP, -DIFFERENCE_STEP)
            stencil = np.vstack([y, y + np.diag(step)])
        else:   # backwards along a direction that would leave the bounds
            moved = y[:, None] + DIFFERENCE_STEP * self._directions
            inside = np.all((moved >= 0.0) & (moved <= 1.0), axis=0)
            step = np.where(inside, DIFFERENCE_STEP, -DIFFERENCE_STEP)
            # a group's directions change disjoint genes: each keeps its own sign's bound
            stencil = np.vstack([y, y + ((self._directions * step) @ self._groups.T).T])
        return self.low + stencil * self._span

    def tell(self, genomes: np.ndarray, objectives: Objectives | None) -> None:
        nodes = objectives.nodes
        if nodes is None:
            raise ValueError("slp needs the objectives' node values (Problem.node_values)")
        self.torque_limits, self.joint_limits = nodes.torque_limits, nodes.joint_limits
        self.speed_limits = nodes.speed_limits if nodes.speed is not None else None
        y = self.candidate
        model = self._linearise(y, genomes, nodes)
        model["feasible"] = float(objectives.violation[0] == 0)
        merit = self._merit(model)
        if self.x is None:
            self.x, self.model, self.merit_x = y, model, merit
            self.window_merit = merit
        else:
            gain, promised = self.merit_x - merit, self.merit_x - self.predicted
            ratio = gain / promised if promised > 0 else -math.inf
            correcting, self.correcting = self.correcting, False
            if not correcting and math.isfinite(merit) and self.model["torque_excess"] <= MARGIN:
                # from (about) within the limits: the trial's excess is the curvature's overshoot
                step = float(np.abs(y - self.x).max())
                overshoot = model["torque_excess"] - self.model["torque_excess"]
                self.curvature = (overshoot / step ** 2 if step > 0 and overshoot > 0
                                  else self.curvature / 2)
            if math.isfinite(merit) and ratio >= ACCEPT:
                if ratio >= GOOD:
                    self.radius = min(2.0 * self.radius, MAX_RADIUS)
                self.x, self.model, self.merit_x = y, model, merit
            elif not correcting and math.isfinite(merit) \
                    and (model["excess"] > 0 or self.stage.kind == "peak") \
                    and self._correct(y, model):
                self._told(genomes)
                return
            else:
                step = float(np.abs(y - self.x).max())
                self.radius = max(min(self.radius, step) / 4.0, 0.0)
        if self.x is y and model["excess"] == 0 and (
                self.within is None or merit < self._merit(self.within["model"])):
            self.within = {"x": y, "model": {k: model[k] for k in ("work", "peak", "excess",
                                                                   "feasible")}}
        self._told(genomes)
        self._propose()

    def _correct(self, y: np.ndarray, trial: dict) -> bool:
        """A second-order correction of the refused step to y: the program at x again, with
        the constraints' values at x replaced by y's less the model's change, J (y - x), so
        that it sees what the step's curvature did to them (the objective's model stays x's,
        but for a peak stage's: its terms are the torques);
        its step, kept to the same box, is the next candidate, judged against the first
        step's promise. False (nothing to try) if it has none."""
        if self.steps >= self._budget():
            return False
        d = self._step_to(y)
        corrected = dict(self.model)
        for name in ("torque", "angle", "speed"):
            if name in trial:
                corrected[name] = trial[name] - self.model[f"{name}_jacobian"] @ d
        kept, self.model = self.model, corrected
        try:
            step = self._solve(*self._box())
        finally:
            self.model = kept
        self.steps += 1
        if not math.isfinite(step.predicted) or not np.any(step.d):
            return False
        self._move(step.d)
        self.correcting = True
        return True

    def _budget(self) -> int:
        """The stage's programs at most, so far."""
        far = self.stage.limit is None or self.stage.role == "anchor"
        return self.parameters.stage_steps * (EXTREME_STEPS if far else 1) + self.extra

    def _propose(self) -> None:
        """Solve the program at x; set the next candidate or end the stage."""
        stage_steps = self.parameters.stage_steps
        budget = self._budget()
        longest = EXTENDED_STEPS if self.stage.limit is None else LIMIT_EXTENDED_STEPS
        if self.steps >= budget and budget < longest * stage_steps \
                and self.merit_x < (1 - PROGRESS) * self.window_merit:
            # A stage still gaining goes on, ``stage_steps`` programs at a time: the ends of
            # the front can be far from the start (with gravity the lowest peak is a motion
            # quite unlike the lowest work's), and so can a limit's motion from its
            # neighbour's where the front bends (see LIMIT_EXTENDED_STEPS).
            self.extra += stage_steps
            budget += stage_steps
            self.window_merit = self.merit_x
        self.merits.append(self.merit_x)
        if self.stage.limit is not None and len(self.merits) > STALL_STEPS \
                and self.model["excess"] == 0 \
                and self.merits[-1] > (1 - STALL) * self.merits[-1 - STALL_STEPS]:
            self._end_stage()      # stalled: see STALL
            return
        while self.radius >= MIN_RADIUS and self.steps < budget:
            self.steps += 1
            step = self._solve(*self._box())
            if not math.isfinite(step.predicted):
                self.radius /= 4.0
                continue
            if step.predicted >= self.merit_x * (1 - 1e-12) or not np.any(step.d):
                self.radius /= 4.0      # no gain left in this box: a smaller one may still
                continue                # find one (the model is exact in the limit)
            self.predicted = step.predicted
            self._move(step.d)
            return
        self._end_stage()

    def _box(self) -> tuple[np.ndarray, np.ndarray]:
        """The trust region, the genes' box intersected with their bounds, in the programs'
        variables; with directions, the bound on them it implies (the box itself is rows,
        see ``_solve``): |z| <= |pinv(directions)|_inf radius."""
        if self._directions is None:
            return np.maximum(-self.radius, -self.x), np.minimum(self.radius, 1.0 - self.x)
        reach = self._inverse_norm * self.radius
        size = self._directions.shape[1]
        return np.full(size, -reach), np.full(size, reach)

    def _move(self, d: np.ndarray) -> None:
        """The candidate x + the program's step d (in its variables), within the bounds."""
        if self._directions is None:
            self.candidate = np.clip(self.x + d, 0.0, 1.0)
            return
        self.last_z = np.array(d, dtype=float)
        self.candidate = np.clip(self.x + self._directions @ d, 0.0, 1.0)

    def _step_to(self, y: np.ndarray) -> np.ndarray:
        """The programs' variables of the step from x to the candidate y."""
        return y - self.x if self._directions is None else self.last_z

    def _end_stage(self) -> None:
        x, m = self.x, self.model
        if m["excess"] > 0 and self.within is not None:
            x, m = self.within["x"], self.within["model"]
        result = {"x": x, "work": m["work"], "peak": m["peak"], "feasible": bool(m["feasible"]),
                  "cost": self.told - self.stage_told}
        if not self.results and self._work_start is not None:
            if self.straight_work is None:      # the lowest work again, from the geodesic start
                self.straight_work = result
                self._begin_stage(self._work_start)
                return
            cost = self.straight_work["cost"] + result["cost"]
            result = dict(_better_work(self.straight_work, result), cost=cost)
        self.results.append(result)
        if len(self.results) == 2 and self.parameters.front_points > 0:
            self._plan_limits()
        elif len(self.results) == len(self.stages) and self.stage.role in SWEEPS:
            self._plan_sweep()
        if len(self.results) == len(self.stages):
            self._plan_gaps()
        if len(self.results) >= len(self.stages):
            self.finished = True
            return
        self._begin_stage(self._start_for(self.stages[len(self.results)]))

    def _plan_limits(self) -> None:
        """The sweep's first limit, just below the lowest-work motion's peak."""
        work, peak = self.results[0], self.results[1]
        high, low = work["peak"], peak["peak"]
        if not (math.isfinite(high) and math.isfinite(low) and high > low > 0):
            return
        self.stages.append(Stage("work", high / NARROWEST, "down"))

    def _plan_sweep(self) -> None:
        """The sweep's next limit, from the front's slope at its last two results.

        The sweep goes down from the lowest-work motion's peak P_W to the lowest peak P_min,
        each stage starting from the last one's motion (just outside its limit: the programs
        bring it inside), restarting at its anchors (``_anchors``, ``_plan_back``); then the
        lowest peak again (``tight``) and up from it (1 + ``TIGHTEST``, ``_plan_up``), each
        stage from the best motion within its limit: so every limit gets both its neighbours'
        motions."""
        lowest_work, lowest_peak = self.results[0], self.results[1]
        ceiling, floor = lowest_work["peak"], lowest_peak["peak"]
        if self.stage.role in ("anchor", "back") and self._plan_back():
            return
        if self.stage.role == "tight":
            self._plan_up()
            return
        role = "up" if self.stage.role == "up" else "down"
        done = self._sweep(role)
        last, stage = done[-1]
        reached = [(r, other) for r, other in done
                   if _within(r, other.limit)]
        widest = (ceiling / floor) ** (1.0 / self.parameters.front_points)
        factor = NARROWEST
        if len(reached) >= 2:      # the front's slope at the last two limits reached
            (before, before_stage), (after, after_stage) = reached[-2:]
            factor = peak_factor(self._work_step(role, last), (before["work"], after["work"]),
                                 (before_stage.limit, after_stage.limit))
        factor = min(max(factor, NARROWEST), widest)
        if role == "down":
            # On while its stages reach their limits, past the lowest-peak stage's result too
            # (the continuation may get lower than that stage did); a limit not reached is
            # tried again halfway from the last one reached (on the 4-link arm a stage ended
            # outside the joint limits between its nodes); then up from the lowest peak.
            if reached and reached[-1][0] is last:
                limit = stage.limit / factor
                used = [other.limit for other in self.stages if other.role == "anchor"]
                anchors = [a for a in self._anchors(ceiling, floor) if limit <= a < stage.limit
                           and not any(a <= u < a * NARROWEST for u in used)]
                if anchors:     # the sweep restarted at the anchor: see ``_anchors``
                    limit = stage.limit if stage.limit / anchors[0] < NARROWEST else anchors[0]
                    if limit < stage.limit:
                        self.stages.append(Stage("work", limit, "down"))
                    self.stages.append(Stage("work", limit, "anchor"))
                    return
                self.stages.append(Stage("work", limit, "down"))
                return
            previous = reached[-1][1].limit if reached else ceiling
            if previous / stage.limit > NARROWEST:
                self.stages.append(Stage("work", math.sqrt(previous * stage.limit), "down"))
                return
            self.stages.append(Stage("peak", None, "tight"))
            return
        if not last["feasible"] or last["work"] <= (1 + WORK_STEP) * lowest_work["work"]:
            return
        down = [r["work"] for r, other in zip(self.results, self.stages)
                if other.role in ("down", "anchor", "back") and _within(r, stage.limit)]
        if down and last["work"] >= (1 - MERGED) * min(down):
            return       # the sweeps met: up from here, the down sweep's motions are as good
        limit = stage.limit * factor
        if limit < ceiling:
            self.stages.append(Stage("work", limit, "up"))

    def _anchors(self, ceiling: float, floor: float) -> list[float]:
        """The down sweep's anchors, from the loosest: ``front_points`` - 1 limits evenly
        spaced in log between the lowest-work motion's peak and the lowest peak. Where the
        sweep crosses one, a stage at that limit starts again from the lowest-work motion
        (with an extreme stage's budget), and the sweep goes on from the better of the two:
        a continuation alone drifts onto poor branches of the front (on the 4-link example
        its middle was 1.12-1.18x the optima; stages there from the lowest-work motion
        reached 1.06x)."""
        points = self.parameters.front_points
        return [ceiling * (floor / ceiling) ** (k / points) for k in range(1, points)]

    def _plan_up(self) -> None:
        """The up sweep's first limit: just above the lowest peak any stage reached."""
        peaks = [r["peak"] for r in self.results if r["feasible"]]
        lowest = min(peaks, default=self.results[0]["peak"])
        self.stages.append(Stage("work", lowest * (1 + TIGHTEST), "up"))

    def _plan_back(self) -> bool:
        """After an anchor, or a stage back up from one: whether a stage goes back up to the
        down sweep's next looser limit (True: planned), from this one's motion. It does while
        the motions from the anchor gain more than ``MERGED`` in work on the down sweep's at
        the same limit: the continuation had drifted onto a poorer branch there."""
        down = [(r, stage) for r, stage in zip(self.results, self.stages)
                if stage.role == "down"]
        mine, limit = self.results[-1], self.stage.limit
        # the sweep's best at this limit before (a stage back: an anchor's there too)
        compared = ("down", "anchor") if self.stage.role == "back" else ("down",)
        at = [r for r, stage in zip(self.results[:-1], self.stages)
              if stage.role in compared and stage.limit == limit]
        if not at or not all(_better(mine, r, limit) and mine["work"] < (1 - MERGED) * r["work"]
                             for r in at):
            return False
        looser = [stage.limit for _, stage in down if stage.limit > limit * (1 + LIMIT_SLACK)]
        if not looser:
            return False
        self.stages.append(Stage("work", min(looser), "back"))
        return True

    def _sweep(self, role: str) -> list[tuple[dict, Stage]]:
        """The sweep's results and stages in order, one a limit: at an anchor (the down
        sweep's), the better of the two stages there."""
        roles = ("down", "anchor") if role == "down" else (role,)
        done: list[tuple[dict, Stage]] = []
        for r, stage in zip(self.results, self.stages):
            if stage.role not in roles:
                continue
            if done and done[-1][1].limit == stage.limit:
                if _better(r, done[-1][0], stage.limit):
                    done[-1] = (r, stage)
                continue
            done.append((r, stage))
        return done

    def _work_step(self, role: str, last: dict) -> float:
        """The sweep's next step in work (a fraction): ``WORK_STEP``, or wider where the budget
        left would not reach the end of the sweep's range in such steps."""
        end = self.results[1 if role == "down" else 0]["work"]
        costs = [r["cost"] for r, stage in zip(self.results, self.stages) if stage.role == role]
        recent = costs[-RECENT:]
        stages = (self.parameters.evaluations - self.told) / (sum(recent) / len(recent))
        ratio = end / last["work"] if end > 0 and last["work"] > 0 else math.nan
        span = abs(math.log(ratio)) if 0 < ratio < math.inf else 0.0   # (an infinite work: 0)
        if span == 0.0:
            return WORK_STEP
        if stages < 1.0:
            return math.inf              # the budget is spent: the widest steps
        return max(WORK_STEP, math.expm1(span / stages))

    def _plan_gaps(self) -> None:
        """One more stage in the widest gap of the front, if any is wider than ``GAP``."""
        if self.refinements >= MAX_REFINEMENTS * self.parameters.front_points \
                or len(self.results) < 2:
            return
        points = sorted((r["peak"], r["work"]) for r, stage in zip(self.results, self.stages)
                        if r["feasible"] and math.isfinite(r["work"]) and stage.kind == "work")
        front = []
        for peak, work in points:          # non-dominated, by increasing peak
            if not front or work < front[-1][1]:
                front.append((peak, work))
        planned = {stage.limit for stage in self.stages}
        gaps = [(a[1] / b[1], math.sqrt(a[0] * b[0])) for a, b in zip(front, front[1:])
                if math.sqrt(a[0] * b[0]) not in planned and b[0] > NARROWEST * a[0]]
        if gaps:
            ratio, limit = max(gaps)
            if ratio > GAP:
                self.refinements += 1
                self.stages.append(Stage("work", limit, "gap"))

    def _start_for(self, stage: Stage) -> np.ndarray:
        """The lowest-work finished result within the stage's limit (else the lowest peak);
        for the down sweep, its last feasible result (the lowest-work motion for its first;
        at an anchor, the better of the two there); for an anchor, the lowest-work motion;
        for a stage back up, the last stage's motion (the anchor's branch)."""
        if stage.role == "anchor":
            return self.results[0]["x"]
        if stage.kind == "peak" and stage.role == "extreme" and self.straight_work is not None:
            return self.straight_work["x"]    # as without the geodesic start (see __init__)
        if stage.role == "back":           # its tighter neighbour's: the anchor's branch
            return self.results[-1]["x"]
        if stage.role == "down":
            return ([r for r, _ in self._sweep("down") if r["feasible"]]
                    or self.results[:1])[-1]["x"]
        within = [r for r in self.results
                  if (r["feasible"] if stage.limit is None else _within(r, stage.limit))]
        if stage.kind == "work" and within:
            return min(within, key=lambda r: r["work"])["x"]
        return min(self.results, key=lambda r: r["peak"])["x"] if self.results else \
            self._initial

    # -- the model
    def _limits(self, n_joints: int) -> np.ndarray:
        """Per-joint torque limits of the stage, (J,) in Nm (inf: none)."""
        limits = np.full(n_joints, np.inf)
        if self.torque_limits is not None:
            limits = np.minimum(limits, self.torque_limits)
        if self.stage.limit is not None:
            limits = np.minimum(limits, self.stage.limit)
        return limits

    def _linearise(self, y: np.ndarray, genomes: np.ndarray, nodes: NodeValues) -> dict:
        """Values at y (the stencil's first genome) and forward differences of the others."""
        steps = (genomes[1:] - genomes[0]) / self._span          # (groups, D)
        if self._directions is None:
            h = np.diag(steps)                                   # K = D, diagonal
        else:   # each step's length along its direction, as it was rounded (the others of
            directions = self._directions                  # its group change other genes)
            h = (np.einsum("kd,dk->k", steps[self._group_of], directions)
                 / np.einsum("dk,dk->k", directions, directions))
        power, torque, angle = (np.nan_to_num(a, nan=np.inf) for a in
                                (nodes.power, nodes.torque, nodes.angle))
        weights = nodes.weights[0]
        n_joints = power.shape[2]
        used = weights > 0
        work = float((np.abs(power[0]) * weights[:, None]).sum())
        peak = float(np.abs(torque[0]).max())
        limits = self._limits(n_joints)
        excess = float(np.max(np.abs(torque[0]) / limits[None, :]) - 1.0) \
            if np.isfinite(limits).any() else -1.0
        torque_excess = max(excess, 0.0)
        # Where the problem checks its limits on a grid, the rows hold each node's cell there:
        # its angle (speed) with the cell's extremes' offsets from it at x (see _solve).
        angle_low, angle_high = _range(nodes.angle_range, angle)
        if self.joint_limits is not None:
            low, high = self.joint_limits.T
            span = high - low
            excess = max(excess, float(np.max((angle_high[0] - high) / span)),
                         float(np.max((low - angle_low[0]) / span)))
        if self.speed_limits is not None:
            speeds = np.nan_to_num(nodes.speed, nan=np.inf)
            speed_low, speed_high = _range(nodes.speed_range, speeds)
            fastest = np.maximum(np.abs(speed_low[0]), np.abs(speed_high[0]))
            excess = max(excess, float(np.max(fastest / self.speed_limits[None, :])) - 1.0)
        excess = max(excess, 0.0)
        with np.errstate(all="ignore"):
            model = {
                "work": work, "peak": peak, "excess": excess, "torque_excess": torque_excess,
                "power": power[0][used].ravel(),
                "power_jacobian": self._jacobian(power, h, used),
                "weights": np.repeat(weights[used], n_joints),
                "torque": torque[0].ravel(),
                "torque_jacobian": self._jacobian(torque, h),
                "joints": float(n_joints),
            }
            if self.joint_limits is not None:
                model["angle"] = angle[0].ravel()
                model["angle_below"] = (angle[0] - angle_low[0]).ravel()     # >= 0
                model["angle_above"] = (angle_high[0] - angle[0]).ravel()    # >= 0
                model["angle_jacobian"] = self._jacobian(angle, h)
            if self.speed_limits is not None:   # linear in the genes, like the angles
                model["speed"] = speeds[0].ravel()
                model["speed_below"] = (speeds[0] - speed_low[0]).ravel()
                model["speed_above"] = (speed_high[0] - speeds[0]).ravel()
                model["speed_jacobian"] = self._jacobian(speeds, h)
        if self.scale is None:
            self.scale = work if self.stage.kind == "work" else peak
        return model

    def _jacobian(self, values: np.ndarray, h: np.ndarray, used: np.ndarray | None = None
                  ) -> scipy.sparse.csr_array:
        """The forward differences of node values (1 + groups, S, J) at the nodes ``used``
        (S,) (None: all), each variable's from its group's genome at the nodes it changes
        (zero at the others), over its step h (K,): a sparse array of shape (rows, K), a row
        a node and joint (``_pattern``), its exact zeros dropped."""
        indptr, columns, gather = self._pattern(values.shape[1:], used)
        data = (values[1:] - values[0]).reshape(-1)[gather] / h[columns]
        # copies of the pattern: dropping the zeros works in place
        jacobian = scipy.sparse.csr_array((data, columns.copy(), indptr.copy()),
                                          shape=(indptr.size - 1, h.size))
        jacobian.eliminate_zeros()
        return jacobian

    def _pattern(self, shape: tuple[int, int], used: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Jacobian's sparsity, the same at every genome (built once a run): for the
        rows (a node s of ``used`` and a joint j, s * J + j) the CSR pointers (rows + 1,) and
        columns (E,) of the variables that change the node, and each entry's index (E,) in
        the flattened differences (groups, S, J) of its variable's group."""
        key = (shape, None if used is None else used.tobytes())
        if key not in self._patterns:
            n_nodes, n_joints = shape
            nodes = np.arange(n_nodes) if used is None else np.flatnonzero(used)
            changes = (np.ones((len(self._group_of), n_nodes), dtype=bool)
                       if self._nodes is None else self._nodes)[:, nodes].T   # (S', K)
            # the entries in CSR order: by node, then joint, then variable
            node_of, joints, columns = np.nonzero(
                np.broadcast_to(changes[:, None, :], (nodes.size, n_joints, changes.shape[1])))
            indptr = np.concatenate([[0], np.cumsum(np.repeat(changes.sum(axis=1), n_joints))])
            gather = (self._group_of[columns] * n_nodes + nodes[node_of]) * n_joints + joints
            self._patterns[key] = (indptr, columns, gather)
        return self._patterns[key]

    def _merit(self, model: dict) -> float:
        value = model["work"] if self.stage.kind == "work" else model["peak"]
        merit = value / self.scale + PENALTY * model["excess"]
        return merit if math.isfinite(merit) else math.inf

    def _solve(self, low: np.ndarray, high: np.ndarray):
        """The program at x over the box [low, high] (normalised genes).

        Every constraint has its rows in every program of a stage, so that the programs keep
        one shape and each warm-starts from the last one's basis (3 to 5 times faster than
        from scratch); a row that cannot matter is free (infinite bounds): a torque below
        ``ACTIVE`` of its limit, an angle or speed the box cannot take to its bound."""
        m = self.model
        n_joints = int(m["joints"])
        reach_of = np.maximum(-low, high)        # the largest change of each gene in the box
        rows = []
        limits = np.tile(self._limits(n_joints), m["torque"].size // n_joints)
        limited = np.isfinite(limits)
        if limited.any():
            # A step that takes a torque the program left free past its limit is refused by
            # the true excess, and the box shrinks. Only the bound on the torque's own side
            # holds (the other is at least 1 + ACTIVE limits away), aimed inside by the
            # torques' curvature (see AIM_SAFETY).
            value = m["torque"][limited] / limits[limited]
            aim = min(MAX_AIM, AIM_SAFETY * self.curvature * self.radius ** 2) \
                if m["torque_excess"] <= MARGIN else 0.0    # (outside: the way in first)
            inside = 1.0 - max(0.0, aim - MARGIN)
            rows.append(Rows(value, _divide_rows(m["torque_jacobian"][limited, :],
                                                 limits[limited]),
                             np.where(value <= -ACTIVE, -inside, -np.inf),
                             np.where(value >= ACTIVE, inside, np.inf), np.ones(value.size)))
        if self.joint_limits is not None:
            low_q, high_q = self.joint_limits.T
            count = m["angle"].size // low_q.size
            span = np.tile(high_q - low_q, count)
            rows.append(_reachable(m["angle"] / span, _divide_rows(m["angle_jacobian"], span),
                                   (np.tile(low_q, count) + m["angle_below"]) / span,
                                   (np.tile(high_q, count) - m["angle_above"]) / span,
                                   reach_of))
        if self.speed_limits is not None:   # |thetadot_i| <= v_max_i
            speed_limits = np.tile(self.speed_limits, m["speed"].size // self.speed_limits.size)
            finite = np.isfinite(speed_limits)
            if finite.any():
                limit = speed_limits[finite]
                rows.append(_reachable(m["speed"][finite] / limit,
                                       _divide_rows(m["speed_jacobian"][finite, :], limit),
                                       (m["speed_below"][finite] - limit) / limit,
                                       (limit - m["speed_above"][finite]) / limit, reach_of))
        fixed = None
        if self._directions is not None:   # the genes' box: x + directions z within it
            size = self.x.size
            fixed = Rows(np.zeros(size), self._sparse_directions,
                         np.maximum(-self.radius, -self.x),
                         np.minimum(self.radius, 1.0 - self.x), np.ones(size))
        constraints = Rows.stack(rows)
        if constraints is not None:   # aim a little inside: see MARGIN
            constraints = Rows(constraints.value, constraints.jacobian, constraints.low + MARGIN,
                               constraints.high - MARGIN, constraints.scale)
        if self.stage.kind == "work":
            scale = float(np.abs(m["power"]).max()) or 1.0
            return self.solver.solve("sum", m["power"] / scale,
                                     _divide_rows(m["power_jacobian"], scale),
                                     m["weights"] * scale / self.scale, low, high, constraints,
                                     fixed=fixed)
        near = np.abs(m["torque"]) >= ACTIVE * m["peak"]
        return self.solver.solve("max", m["torque"] / self.scale,
                                 _divide_rows(m["torque_jacobian"], self.scale), np.empty(0), low,
                                 high, constraints, near, fixed)

    # -- plain-data state
    def state(self) -> dict:
        state = super().state()
        state.update({
            "stages": [[s.kind, s.limit, s.role] for s in self.stages],
            "results": [_plain_result(r) for r in self.results],
            "straight_work": (None if self.straight_work is None else
                              _plain_result(self.straight_work)),
            "stage_told": self.stage_told,
            "refinements": self.refinements, "stage_index": self.stage_index,
            "x": self.x, "candidate": self.candidate, "radius": self.radius,
            "steps": self.steps, "scale": self.scale, "merit_x": self.merit_x,
            "within": self.within, "correcting": self.correcting, "last_z": self.last_z,
            "curvature": self.curvature,
            "window_merit": self.window_merit, "extra": self.extra, "merits": self.merits,
            "predicted": self.predicted, "finished": self.finished,
            "basis": self.solver.basis_state(),
            "model": None if self.model is None else {
                k: _plain_rows(v) if scipy.sparse.issparse(v) else v
                for k, v in self.model.items()},
        })
        return state

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.stages = [Stage(str(kind), None if limit is None else float(limit), str(role))
                       for kind, limit, role in state["stages"]]
        self.results = [_result_from(r) for r in state["results"]]
        straight = state.get("straight_work")     # absent from an older version's checkpoint
        self.straight_work = None if straight is None else _result_from(straight)
        self.stage_told = int(state["stage_told"])
        self.refinements = int(state["refinements"])
        self.stage_index = int(state["stage_index"])
        self.x = None if state["x"] is None else np.asarray(state["x"], dtype=float)
        self.candidate = np.asarray(state["candidate"], dtype=float)
        if self.candidate.shape != (self.n_genes,):
            raise ValueError("candidate genome of the wrong length")
        self.radius, self.steps = float(state["radius"]), int(state["steps"])
        self.scale = None if state["scale"] is None else float(state["scale"])
        self.merit_x, self.predicted = float(state["merit_x"]), float(state["predicted"])
        self.correcting = bool(state["correcting"])
        self.curvature = float(state["curvature"])
        self.last_z = None if state["last_z"] is None else np.asarray(state["last_z"], float)
        within = state["within"]
        self.within = None if within is None else {
            "x": np.asarray(within["x"], dtype=float),
            "model": {k: float(v) for k, v in within["model"].items()}}
        self.window_merit, self.extra = float(state["window_merit"]), int(state["extra"])
        self.merits = [float(v) for v in state["merits"]]
        self.finished = bool(state["finished"])
        self.solver.restore_basis(state["basis"])
        model = state["model"]
        self.model = None if model is None else {
            k: (_sparse_from(v) if isinstance(v, dict) else
                np.asarray(v, dtype=float) if isinstance(v, (list, np.ndarray)) else float(v))
            for k, v in model.items()}


def _plain_result(result: dict) -> list:
    """A stage's result as plain data for a checkpoint (``_result_from``)."""
    return [result["x"], result["work"], result["peak"], result["feasible"], result["cost"]]


def _result_from(plain: list) -> dict:
    x, work, peak, feasible, cost = plain
    return {"x": np.asarray(x, dtype=float), "work": float(work), "peak": float(peak),
            "feasible": bool(feasible), "cost": int(cost)}


def _plain_rows(matrix: scipy.sparse.csr_array) -> dict:
    """A model's sparse Jacobian as plain arrays for a checkpoint (``_sparse_from``)."""
    return {"data": matrix.data, "columns": matrix.indices.astype(np.int64),
            "pointers": matrix.indptr.astype(np.int64), "shape": list(matrix.shape)}


def _sparse_from(plain: dict) -> scipy.sparse.csr_array:
    """The sparse Jacobian of ``_plain_rows``, checked (a checkpoint is read back as data)."""
    data, columns, pointers = (np.asarray(plain[k]) for k in ("data", "columns", "pointers"))
    rows, width = (int(n) for n in plain["shape"])
    if data.shape != columns.shape or pointers.shape != (rows + 1,) \
            or pointers[0] != 0 or pointers[-1] != data.size or np.any(np.diff(pointers) < 0) \
            or columns.size and (columns.min() < 0 or columns.max() >= width):
        raise ValueError("sparse Jacobian of inconsistent shape")
    return scipy.sparse.csr_array((data.astype(float), columns, pointers), shape=(rows, width))


def difference_groups(nodes: np.ndarray, genes: np.ndarray) -> np.ndarray:
    """Groups of variables whose forward differences one genome can take together: no two in
    a group change a common node (``nodes``, (K, S)) or a common gene (``genes``, (D, K)),
    so each node's change in a group's genome is one variable's. First fit in the variables'
    order (the dense family's bumps, joint by joint at each knot: 4 J groups). Returns each
    variable's group, (K,)."""
    conflicts = ((nodes.astype(np.int64) @ nodes.T.astype(np.int64)) > 0) \
        | ((genes.T.astype(np.int64) @ genes.astype(np.int64)) > 0)
    group_of = np.full(nodes.shape[0], -1)
    for k in range(nodes.shape[0]):
        taken = set(group_of[conflicts[k] & (group_of >= 0)].tolist())
        group_of[k] = next(g for g in range(nodes.shape[0]) if g not in taken)
    return group_of


def _better_work(first: dict, second: dict) -> dict:
    """The lowest-work stage's result from its second start if feasible and better than the
    first's by more than ``MERGED`` (or the first is infeasible), else the first's. Within
    that both are the same lowest work, and the first keeps the front on the path it had
    without the second start: which branch of the front the sweeps and anchors follow comes
    from the lowest-work motion they start from (on the vertical example, given a geodesic
    start then, the down sweep, which finds the lowest peak there, reached 1.12 times the
    minimum from the first, 1.33 from the geodesic start's, whose work was 0.03 % lower)."""
    if second["feasible"] and (not first["feasible"]
                               or second["work"] < (1 - MERGED) * first["work"]):
        return second
    return first


def _within(result: dict, limit: float) -> bool:
    """Whether a stage's result is feasible and within a peak limit (to ``LIMIT_SLACK``)."""
    return result["feasible"] and result["peak"] <= limit * (1 + LIMIT_SLACK)


def _better(result: dict, other: dict, limit: float) -> bool:
    """Whether a stage's result is better than another's at the same peak limit: within it
    where the other is not, or with less work."""
    return _within(result, limit) and (not _within(other, limit)
                                       or result["work"] < other["work"])


def peak_factor(step: float, works: tuple[float, float], limits: tuple[float, float]) -> float:
    """The factor (> 1) between a sweep's next peak limit and its last one that changes the
    work by about ``step`` (a fraction; inf: no bound) on the front's slope in log-log between
    its last two results (``works`` in J at ``limits`` in Nm), at most twice the last factor
    in log (so where the slope is flat or unknown); inf for two equal limits."""
    last = abs(math.log(limits[1] / limits[0]))
    if not last > 0:
        return math.inf
    ratio = works[0] / works[1] if works[1] > 0 else math.nan
    slope = abs(math.log(ratio) / last) if ratio > 0 and math.isfinite(ratio) else math.nan
    wanted = math.log(1 + step) / slope if slope > 0 else math.inf
    return math.exp(min(wanted, 2 * last))      # in log: no overflow for a flat slope


def _range(extremes: tuple[np.ndarray, np.ndarray] | None, values: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """The (low, high) of ``NodeValues.angle_range`` or ``speed_range`` (NaN: inf), or the
    node values themselves (P, S, J) where the problem checks its limits at the nodes."""
    if extremes is None:
        return values, values
    return tuple(np.nan_to_num(v, nan=np.inf) for v in extremes)


def _divide_rows(matrix: scipy.sparse.csr_array, divisors) -> scipy.sparse.csr_array:
    """A sparse matrix (R, K) with each row divided by its divisor (R,), or all by one number,
    entry by entry as a dense ``matrix / divisors[:, None]`` (SciPy's ``/`` by a number
    multiplies by the reciprocal, which rounds differently)."""
    divided = matrix.copy()
    divisors = np.asarray(divisors, dtype=float)
    divided.data = divided.data / (divisors if divisors.ndim == 0 else
                                   np.repeat(divisors, np.diff(divided.indptr)))
    return divided


def _reachable(value: np.ndarray, jacobian: np.ndarray, low: np.ndarray, high: np.ndarray,
               reach_of: np.ndarray) -> Rows:
    """Rows of linearised values (R,) with Jacobian (R, D) and bounds (R,) each, a bound left
    infinite where no step of the box (its largest gene changes ``reach_of``, (D,)) takes the
    model to it (within ``MARGIN``): those rows cannot change the program's solution."""
    reach = np.abs(jacobian) @ reach_of
    low = np.where(value - reach <= low + MARGIN, low, -np.inf)
    high = np.where(value + reach >= high - MARGIN, high, np.inf)
    return Rows(value, jacobian, low, high, np.ones(value.size))

