"""Sequential linear programming (``algorithm: slp``): exact optima of a 1-link arm, a front with
no unit in its settings, and checkpoints that resume to the same bits."""
import math
from pathlib import Path

import numpy as np
import pytest

import search
from search.algorithms import ALGORITHMS
from search.config import load_config
from search.config.build import build_problem
from search.problem.archive import Archive
from search.runs.runner import direction_arguments, evaluate_for, one_generation

ONE_LINK = """\
robot: {name: one_link, masses: [1.0], lengths: [0.5]}
seed: 1
task: {start_deg: [0], end_deg: [90], duration: 2.0, steps: 400}
family: {name: dense}
algorithm: {name: slp, front_points: 1, stage_steps: 60, evaluations: 20000}
"""
#: The 1-link arm's inertia about its joint (a homogeneous bar, kg m^2), the move (rad), T (s).
INERTIA, MOVE, DURATION = 1.0 * 0.5**2 / 3, math.pi / 2, 2.0


def one_link(tmp_path, text=ONE_LINK, overrides=()):
    path = tmp_path / "one_link.yaml"
    path.write_text(text)
    return load_config(path, list(overrides))[0]


def front_of(folder):
    return np.loadtxt(folder / "pareto.csv", delimiter=",", skiprows=1, usecols=(0, 1), ndmin=2)


@pytest.fixture(scope="module")
def one_link_front(tmp_path_factory):
    folder = tmp_path_factory.mktemp("slp") / "run"
    search.run(one_link(folder.parent), folder, progress=False, plots=False)
    return front_of(folder)


def test_the_lowest_work_of_one_link_approaches_its_exact_bound(one_link_front):
    """A 1-link arm's work is at least I d^2 / T^2 (the kinetic energy of the coast, put in and
    taken out), reached by impulses; the dense family's shortest push comes within 3%."""
    exact = INERTIA * MOVE**2 / DURATION**2
    assert exact <= one_link_front[:, 0].min() <= 1.03 * exact


def test_the_lowest_peak_of_one_link_is_the_bang_bang_torque(one_link_front):
    """The least peak torque that moves an inertia I by d in T from rest to rest is constant
    acceleration then constant deceleration: 4 I d / T^2."""
    exact = 4 * INERTIA * MOVE / DURATION**2
    assert exact * (1 - 1e-9) <= one_link_front[:, 1].min() <= 1.02 * exact


def test_the_front_spans_both_ends(one_link_front):
    """The front holds the lowest-peak motion and the lowest-work motion and points between:
    its works fall as its peaks grow."""
    order = np.argsort(one_link_front[:, 1])
    works, peaks = one_link_front[order].T
    assert np.all(np.diff(works) < 0)
    assert works[0] > 1.5 * works[-1] and peaks[-1] > 3 * peaks[0]


def least_work_within(peak):
    """The least work of the 1-link move under |torque| <= peak (J): push at the limit for t1,
    coast at v = peak t1 / I, brake at the limit (the least top speed that covers d in T), so
    W = I v^2 with peak t1 (T - t1) / I = d."""
    push = (DURATION - math.sqrt(DURATION**2 - 4 * INERTIA * MOVE / peak)) / 2
    return INERTIA * (peak * push / INERTIA) ** 2


def test_the_front_is_near_the_least_work_at_every_peak(one_link_front):
    """Read at any peak from 1.1 P_min to its loose end, the front's least work within that
    peak is within 6% of the exact optimum there (4.8 % at most when measured; the few
    geometrically spaced limits that came before the sweeps left it 42% off between them), and
    no point beats the optimum."""
    works, peaks = one_link_front.T
    assert np.all(works >= [least_work_within(p) * (1 - 1e-6) for p in peaks])
    for peak in np.geomspace(1.1 * peaks.min(), peaks.max(), 25):
        assert works[peaks <= peak].min() <= 1.06 * least_work_within(peak)


def test_the_front_has_no_unit_in_it(tmp_path):
    """The method's limits derive from the task: an arm 1024 times heavier (a power of two, so
    every product is exact) gets the same motions, every work and peak 1024 times larger, to
    the bit; a limit in Nm anywhere in the method would break this."""
    light = one_link(tmp_path, overrides=[("algorithm.evaluations", 3000)])
    heavy = one_link(tmp_path, ONE_LINK.replace("masses: [1.0]", "masses: [1024.0]"),
                     [("algorithm.evaluations", 3000)])
    search.run(light, tmp_path / "light", progress=False, plots=False)
    search.run(heavy, tmp_path / "heavy", progress=False, plots=False)
    light_front, heavy_front = front_of(tmp_path / "light"), front_of(tmp_path / "heavy")
    np.testing.assert_array_equal(heavy_front, 1024 * light_front)


def test_a_restored_state_goes_on_to_the_same_bits(tmp_path):
    """state() then restore() into a new instance, mid-stage, continues exactly as the
    uninterrupted run (the solver's basis included)."""
    config = one_link(tmp_path, overrides=[("algorithm.evaluations", 2500)])
    problem = build_problem(config)

    def fresh():
        return ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                 problem.initial_genome())

    def finish(algorithm):
        archive = Archive(problem.n_genes, (1.0, 1.0))
        asked = []
        while not algorithm.done:
            asked.append(algorithm.ask())
            one_generation(algorithm, problem, archive)
        return np.concatenate(asked) if asked else np.empty((0, problem.n_genes))

    whole = fresh()
    reference = finish(whole)
    first = fresh()
    archive = Archive(problem.n_genes, (1.0, 1.0))
    for _ in range(7):
        one_generation(first, problem, archive)
    restored = fresh()
    restored.restore(first.state())
    asked_before = 7 * (problem.n_genes + 1)
    np.testing.assert_array_equal(finish(restored), reference[asked_before:])


def test_slp_refuses_objectives_it_does_not_linearise(tmp_path):
    """slp minimises absolute work and peak torque; another first objective is refused at load
    time, naming the key."""
    from search.config import ConfigError
    with pytest.raises(ConfigError, match="objectives"):
        one_link(tmp_path, overrides=[("objectives", ["positive_work", "peak_torque"])])


def test_with_gravity_the_dense_bounds_reach_the_arm_let_go(tmp_path):
    """A bar of mass m and length l held level by its weight accelerates at 3 g / (2 l) when let
    go (its weight's torque m g l / 2 over its inertia m l^2 / 3): with gravity the dense
    family's end knots reach that, every knot of the joint widened by the same factor; in the
    horizontal plane the bounds are the family's own."""
    slow = ONE_LINK.replace("duration: 2.0", "duration: 20.0")
    vertical = build_problem(one_link(tmp_path, slow.replace("lengths: [0.5]}",
                                                             "lengths: [0.5], gravity: 9.81}")))
    horizontal = build_problem(one_link(tmp_path, slow))
    own = vertical.family.bounds(vertical.task)[1]
    let_go = 3 * 9.81 / (2 * 0.5)
    assert own[0] < let_go / 2                       # the task's scale alone is far too narrow
    np.testing.assert_allclose(vertical.rest_accelerations(), [let_go], rtol=1e-12)
    low, high = vertical.bounds()
    np.testing.assert_allclose(high, own * let_go / own[0], rtol=1e-12)
    np.testing.assert_array_equal(low, -high)
    np.testing.assert_array_equal(horizontal.bounds()[1], own)


def test_a_speed_limit_makes_the_lowest_peak_a_trapezoid(tmp_path):
    """Under |thetadot| <= v the least peak torque of the move is the trapezoid: accelerate at a
    to v, coast, brake, with d = v (T - v / a), so a = v^2 / (v T - d) and the peak I a (v = 1.2
    rad/s; the unlimited bang-bang would reach 2 d / T = 1.57 rad/s)."""
    speed = 1.2
    text = ONE_LINK.replace("lengths: [0.5]}", f"lengths: [0.5], velocity_limits: [{speed}]}}")
    folder = tmp_path / "run"
    search.run(one_link(tmp_path, text), folder, progress=False, plots=False)
    exact = INERTIA * speed**2 / (speed * DURATION - MOVE)
    assert exact * (1 - 1e-9) <= front_of(folder)[:, 1].min() <= 1.02 * exact


def test_a_run_starts_from_the_smooth_start(tmp_path):
    """slp's run hands it the straight line under the quintic time law (``smooth_start``), not
    the trapezoid with T / 20 ramps: after its first generation (the start and its forward
    differences) the lowest peak is the quintic law's, I 10 sqrt(3) / 3 d / T^2, within the
    family's fit (the trapezoid's is about 3.7 times higher)."""
    assert ALGORITHMS["slp"].smooth_start
    config = one_link(tmp_path)
    genes = build_problem(config).n_genes
    config = one_link(tmp_path, overrides=[("algorithm.evaluations", genes + 1)])
    folder = tmp_path / "run"
    search.run(config, folder, progress=False, plots=False)
    quintic = INERTIA * 10 * math.sqrt(3) / 3 * MOVE / DURATION**2
    assert front_of(folder)[:, 1].min() == pytest.approx(quintic, rel=0.05)


def test_cell_extremes_of_a_small_case():
    """Nodes at 0, 1, 2 s own the samples nearest to them (ties to the earlier node)."""
    from search.problem.problem import cell_extremes
    nodes = np.array([[[0.0], [1.0], [2.0]]])                    # (1, 3, 1)
    times = np.array([0.0, 0.4, 0.5, 0.9, 1.6, 2.0])
    samples = np.array([[[0.1], [-0.5], [3.0], [0.2], [5.0], [1.0]]])
    low, high = cell_extremes(np.array([0.0, 1.0, 2.0]), nodes, times, samples)
    np.testing.assert_array_equal(low[0, :, 0], [-0.5, 0.2, 1.0])
    np.testing.assert_array_equal(high[0, :, 0], [3.0, 1.0, 5.0])


def limited_one_link(tmp_path, speed=1.2):
    """The 1-link move under a speed and joint limits, the dense family with 3 knots (its nodes
    far apart: the grid's samples between them go further than on the default's 24)."""
    text = ONE_LINK.replace("lengths: [0.5]}", f"lengths: [0.5], velocity_limits: [{speed}], "
                            "joint_limits_deg: [[-5, 91]]}")
    text = text.replace("family: {name: dense}",
                        "family: {name: dense, knots: 3}")
    return one_link(tmp_path, text)


def test_the_node_values_hold_the_grids_extremes(tmp_path):
    """Where the problem checks its limits on the grid, each node's cell extremes cover the
    grid: their largest and least are the grid's (and the nodes')."""
    problem = build_problem(limited_one_link(tmp_path))
    genomes = np.vstack([problem.initial_genome(smooth=True), problem.initial_genome()])
    nodes = problem.evaluate_with_nodes(genomes).nodes
    q, qd, _ = problem.family.states(genomes, problem.task.times, problem.task)
    for (low, high), node, grid in ((nodes.angle_range, nodes.angle, q),
                                    (nodes.speed_range, nodes.speed, qd)):
        np.testing.assert_array_equal(high.max(axis=1),
                                      np.maximum(grid.max(axis=1), node.max(axis=1)))
        np.testing.assert_array_equal(low.min(axis=1),
                                      np.minimum(grid.min(axis=1), node.min(axis=1)))
        assert (low <= node).all() and (node <= high).all()


def test_the_lowest_peak_stage_holds_the_limits_between_its_nodes(tmp_path):
    """The lowest-peak motion under a speed limit rides it for most of the move; the stage's
    rows hold the grid's samples, not only the nodes' (between nodes the speed passed the
    limit and the stage ended infeasible)."""
    config = limited_one_link(tmp_path)
    problem = build_problem(config)
    low, high = problem.bounds()
    algorithm = ALGORITHMS["slp"](low, high, config.algorithm, config.seed,
                                  problem.initial_genome(smooth=True))
    while len(algorithm.results) < 2 and not algorithm.done:
        genomes = algorithm.ask()
        algorithm.tell(genomes, problem.evaluate_with_nodes(genomes))
    assert [r["feasible"] for r in algorithm.results[:2]] == [True, True]


def test_a_small_budget_still_reaches_the_tight_end(tmp_path):
    """With a budget too small for steps of 3 % in work over the whole front, the down sweep
    widens its steps (``slp.WORK_STEP``) and still reaches the lowest peak: read anywhere from
    1.05 to 1.5 P_min the front is within 30 % of the optimum (at most 1.2x when measured; with
    3 % steps alone the sweep stopped at 1.35 P_min, and below that the only point was the
    lowest-peak motion's, 1.5 to 2x there)."""
    config = one_link(tmp_path, overrides=[("algorithm.evaluations", 4000),
                                           ("algorithm.front_points", 8),
                                           ("algorithm.stage_steps", 25)])
    search.run(config, tmp_path / "run", progress=False, plots=False)
    works, peaks = front_of(tmp_path / "run").T
    for peak in np.geomspace(1.05, 1.5, 9) * peaks.min():
        assert works[peaks <= peak].min() <= 1.3 * least_work_within(peak)


def test_the_next_limit_stays_finite_on_a_flat_front():
    """A nearly flat front (works equal to 1e-12) with a wide step in work asks for a huge
    factor in peak: it is capped at twice the last step in log, not an overflow (the UR5
    example's run stopped on one, math range error); equal limits or an infinite work give the
    widest step, never an exception."""
    from search.algorithms.slp import peak_factor
    assert peak_factor(0.5, (1.0, 1.0 - 1e-12), (1.0, 1.1)) == pytest.approx(1.1**2)
    assert peak_factor(math.inf, (2.0, 1.0), (1.0, 1.1)) == pytest.approx(1.1**2)
    assert peak_factor(0.03, (2.0, 1.0), (1.0, 1.1)) == pytest.approx(
        math.exp(math.log(1.03) / (math.log(2.0) / math.log(1.1))))
    assert peak_factor(0.03, (math.inf, 1.0), (1.0, 1.1)) == pytest.approx(1.1**2)
    assert peak_factor(0.03, (2.0, 0.0), (1.0, 1.1)) == pytest.approx(1.1**2)
    assert peak_factor(0.03, (2.0, 1.0), (1.0, 1.0)) == math.inf


FOUR_LINK = """\
robot: {ROBOTS}/four_link_payload.yaml
seed: 1
task: {start_deg: [-30, 60, 30, -20], end_deg: [90, -30, 40, 20], duration: 3.0, steps: 600}
family: {name: dense, knots: 12}
algorithm: {name: slp, front_points: 8, stage_steps: 25, evaluations: 3000}
"""


def four_link_slp(tmp_path):
    """slp on the 4-link example's arm and task (its torque and joint limits, a payload),
    with 12 knots: torques far from linear in the genes."""
    robots = Path(__file__).resolve().parent.parent / "configs" / "robots"
    config = one_link(tmp_path, FOUR_LINK.replace("{ROBOTS}", str(robots)))
    problem = build_problem(config)
    algorithm = ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                  problem.initial_genome(smooth=True),
                                  **direction_arguments(problem))
    return problem, algorithm


def test_a_correction_takes_a_refused_step_back_inside_its_limits(tmp_path, monkeypatch):
    """A step the torques' curvature took past their limits is refused; its second-order
    correction (the program again, with the constraints' values seen at the step's end) lands
    inside them, or far nearer: each corrected candidate's excess against the refused
    step's, where that was a curvature's few per cent (not the start's far-off torques)."""
    from search.algorithms import slp
    problem, algorithm = four_link_slp(tmp_path)
    refused, corrected = [], []
    correct, linearise = slp.SequentialLP._correct, slp.SequentialLP._linearise

    def spy_correct(self, y, trial):
        taken = correct(self, y, trial)
        if taken:
            refused.append(trial["excess"])
        return taken

    def spy_linearise(self, y, genomes, nodes):
        model = linearise(self, y, genomes, nodes)
        if self.correcting:
            corrected.append(model["excess"])
        return model

    monkeypatch.setattr(slp.SequentialLP, "_correct", spy_correct)
    monkeypatch.setattr(slp.SequentialLP, "_linearise", spy_linearise)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    while not algorithm.done:
        one_generation(algorithm, problem, archive)
    # (a peak stage's corrections, of its objective's terms, start from no excess)
    pairs = np.array([(r, c) for r, c in zip(refused, corrected) if 0 < r < 0.05])
    assert len(pairs) >= 10
    # measured (the programs aiming inside, so fewer and odder corrections than without):
    # 18 of 23 inside, the others at 0.54 to 4.5 times
    ratios = pairs[:, 1] / pairs[:, 0]
    assert np.mean(ratios <= 0.1) >= 0.7
    assert np.median(ratios) <= 0.1


def test_a_state_saved_mid_correction_goes_on_to_the_same_bits(tmp_path):
    """Restored while its candidate is a corrected step, a run asks what the uninterrupted
    one asks."""
    problem, whole = four_link_slp(tmp_path)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    saved = None
    while not whole.done:
        one_generation(whole, problem, archive)
        if whole.correcting and saved is None:
            saved = whole.state()
            after = []
        elif saved is not None:
            after.append(whole.candidate)
        if saved is not None and len(after) == 6:
            break
    assert saved is not None
    _, restored = four_link_slp(tmp_path)
    restored.restore(saved)
    assert restored.correcting
    again = Archive(problem.n_genes, (1.0, 1.0))
    for expected in after:
        one_generation(restored, problem, again)
        np.testing.assert_array_equal(restored.candidate, expected)


def test_a_state_restored_before_a_correction_goes_on_to_the_same_bits(tmp_path):
    """A checkpoint taken just before a step is refused and corrected resumes to the same
    corrected step: the correction multiplies the restored model's Jacobians, which must round
    as the live ones do (the live ones had been transposes, in F order; restored from the
    checkpoint's lists, in C order, their products differed by 1e-19, and the programs' vertices
    could too: a resumed front run on the paper's task had 27,313 evaluations instead of
    26,767)."""
    import json

    from search.runs.checkpoint import decode, encode
    problem, live = four_link_slp(tmp_path)
    checked = 0
    while not live.done and checked < 3:
        saved = live.state()
        correcting = live.correcting
        genomes = live.ask()
        objectives = evaluate_for(live, problem, genomes)
        live.tell(genomes, objectives)
        if not live.correcting or correcting:
            continue
        _, restored = four_link_slp(tmp_path)
        restored.restore(decode(json.loads(json.dumps(encode(saved)))))
        np.testing.assert_array_equal(restored.ask(), genomes)
        restored.tell(genomes, objectives)
        assert restored.correcting
        np.testing.assert_array_equal(restored.ask(), live.ask())
        checked += 1
    assert checked == 3


def test_the_slp_benchmark_splits_each_program_and_repeats_its_work(tmp_path, capsys):
    """`search bench --slp N`: N programs timed as linear program + evaluation + the rest; the
    check value (the stage's objective at its x) is the same on a second run, and a case that
    is not a config is refused in one line."""
    from search.cli import main
    from search.runs.bench_slp import format_slp_benchmark, run_slp_benchmark
    paper = Path(__file__).resolve().parent.parent / "configs" / "paper_spline_front.yaml"
    first = run_slp_benchmark(3, case=paper)
    assert first["programs"] == 3 and first["genes"] == 2 * 33 * 3   # jumps: 2 (knots + 1)
    parts = first["lp_seconds"] + first["evaluation_seconds"] + first["rest_seconds"]
    assert parts == pytest.approx(first["seconds"], rel=1e-9)
    assert first["lp_seconds"] > 0 and first["evaluation_seconds"] > 0
    assert first["simplex_iterations"] > 0 and math.isfinite(first["merit"])
    assert run_slp_benchmark(3, case=paper)["merit"] == first["merit"]
    assert "programs/s" in format_slp_benchmark(first)
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [unclosed\n")
    assert main(["bench", "--slp", "2", "--slp-case", str(bad)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and str(bad) in error[0]
    for count in ("0", "-3"):     # not the whole default bench, not a traceback
        with pytest.raises(SystemExit) as stopped:
            main(["bench", "--slp", count])
        assert stopped.value.code == 2
        assert "--slp: must be at least 1" in capsys.readouterr().err


def test_steps_along_the_local_directions_keep_to_the_genes_box(tmp_path):
    """With the dense family's local directions (the run's default), the programs' variables
    are the bumps' amplitudes, but the trust region is still the genes' box: every candidate
    lies within the radius of x in every normalised gene, and within the bounds; and the
    stencil steps along the directions."""
    problem, algorithm = four_link_slp(tmp_path)
    directions = problem.step_directions()
    assert directions.shape == (problem.n_genes, problem.n_genes - 2 * 4)
    groups = algorithm._groups                     # (groups, K): one stencil genome a group
    assert groups.shape == (4 * 4, directions.shape[1]) and np.all(groups.sum(axis=0) == 1)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    checked = 0
    while not algorithm.done:
        genomes = algorithm.ask()
        assert genomes.shape[0] == groups.shape[0] + 1 == algorithm.stencil_size
        steps = (genomes[1:] - genomes[0]) / (problem.bounds()[1] - problem.bounds()[0])
        # a group's bumps change disjoint genes: the sum of their steps, each of 1e-7
        np.testing.assert_allclose(np.abs(steps), (np.abs(directions) @ groups.T).T * 1e-7,
                                   atol=1e-12)
        if algorithm.x is not None and algorithm.last_z is not None:
            moved = np.abs(algorithm.candidate - algorithm.x).max()
            assert moved <= algorithm.radius * (1 + 1e-9) + 1e-12
            checked += 1
        assert np.all((algorithm.candidate >= 0) & (algorithm.candidate <= 1))
        one_generation_told(algorithm, problem, archive, genomes)
    assert checked >= 10


def one_generation_told(algorithm, problem, archive, genomes):
    """one_generation for genomes already asked."""
    from search.runs.runner import evaluate_for
    objectives = evaluate_for(algorithm, problem, genomes)
    algorithm.tell(genomes, objectives)
    archive.add(genomes, objectives)


@pytest.mark.parametrize("jumps", [False, True])
def test_grouped_differences_give_each_bump_its_own_linearisation(tmp_path, jumps):
    """One stencil genome steps a whole group of bumps at once (bumps over disjoint knot
    intervals: 4 J groups for the 4 J (M - 2) bumps, 8 J (M - 2) with jumps), and each node's
    change is its own bump's: the model's torque, power and angle rows are those of one
    genome a bump, to the forward differences' rounding. Breaking the attribution (a node's
    change counted for every bump of its group) fails this."""
    text = FOUR_LINK.replace("{ROBOTS}", str(Path(__file__).resolve().parent.parent
                                             / "configs" / "robots"))
    if jumps:
        text = text.replace("knots: 12", "knots: 12, jumps: true")
    config = one_link(tmp_path, text)
    problem = build_problem(config)
    arguments = direction_arguments(problem)
    models = []
    for nodes in (arguments["direction_nodes"], None):
        algorithm = ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                      problem.initial_genome(smooth=True),
                                      directions=arguments["directions"],
                                      direction_nodes=nodes)
        genomes = algorithm.ask()
        algorithm.tell(genomes, evaluate_for(algorithm, problem, genomes))
        models.append((algorithm.model, genomes.shape[0]))
    (grouped, size), (alone, every) = models
    assert size == 4 * 4 + 1 and every == arguments["directions"].shape[1] + 1
    for name in ("torque_jacobian", "power_jacobian", "angle_jacobian"):
        together, apart = grouped[name].toarray(), alone[name].toarray()
        scale = np.abs(apart).max()
        np.testing.assert_allclose(together, apart, rtol=0, atol=1e-6 * scale)


def test_the_sparse_jacobians_are_the_forward_differences_at_the_changed_nodes(tmp_path):
    """The model's Jacobians (sparse, their pattern built once a run) are, entry by entry, the
    dense definition: each bump's forward difference of its group's genome at the nodes it
    changes, over its step, zero elsewhere; at three genomes in a row, the power's rows (the
    nodes with weight) and the torques' (all) from one cached pattern each. A pattern that
    the sparse arrays share and change (their zeros dropped in place) fails this."""
    text = FOUR_LINK.replace("{ROBOTS}", str(Path(__file__).resolve().parent.parent
                                             / "configs" / "robots"))
    config = one_link(tmp_path, text)
    problem = build_problem(config)
    algorithm = ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                  problem.initial_genome(smooth=True),
                                  **direction_arguments(problem))
    directions, nodes_of = algorithm._directions, algorithm._nodes
    for _ in range(3):
        genomes = algorithm.ask()
        objectives = evaluate_for(algorithm, problem, genomes)
        steps = (genomes[1:] - genomes[0]) / algorithm._span
        h = (np.einsum("kd,dk->k", steps[algorithm._group_of], directions)
             / np.einsum("dk,dk->k", directions, directions))
        model = algorithm._linearise(algorithm.candidate, genomes, objectives.nodes)
        used = objectives.nodes.weights[0] > 0
        for name, values, at in (("power", objectives.nodes.power, used),
                                 ("torque", objectives.nodes.torque, np.ones_like(used))):
            difference = (values[1:] - values[0])[:, at][algorithm._group_of]   # (K, S', J)
            difference = np.where(nodes_of[:, at][:, :, None], difference, 0.0)
            dense = (difference.reshape(h.size, -1) / h[:, None]).T
            assert np.count_nonzero(dense) < dense.size / 2        # a sparse case
            np.testing.assert_array_equal(model[f"{name}_jacobian"].toarray(), dense)
        algorithm.tell(genomes, objectives)


def test_programs_aim_inside_by_the_torques_last_overshoot(tmp_path, monkeypatch):
    """A stage's steps along its torque limits overshoot them by the torques' curvature; with
    the programs aiming that much inside (``AIM_SAFETY``, ``MAX_AIM``), fewer steps are
    refused and corrected, and the same budget reaches lower work. Measured on the 4-link
    arm with 12 knots, 3000 evaluations: 41 corrections against 71, 0.5570 against 0.5667 J
    (at the Gauss nodes alone, before the peak's nodes between them: 22 against 51)."""
    from search.algorithms import slp
    outcomes, shipped = {}, slp.MAX_AIM
    for aim in (shipped, 0.0):
        monkeypatch.setattr(slp, "MAX_AIM", aim)
        problem, algorithm = four_link_slp(tmp_path)
        archive = Archive(problem.n_genes, (1.0, 1.0))
        corrections = 0
        while not algorithm.done:
            before = algorithm.correcting
            one_generation(algorithm, problem, archive)
            corrections += algorithm.correcting and not before
        outcomes[aim] = (corrections, algorithm.results[0]["work"])
    (aimed, aimed_work), (plain, plain_work) = outcomes[shipped], outcomes[0.0]
    assert aimed <= 0.6 * plain
    assert aimed_work < plain_work


def test_a_lowest_peak_stage_corrects_its_refused_steps(tmp_path, monkeypatch):
    """The lowest-peak stage's objective is the torques' maximum, which their curvature
    spoils: with a second-order correction of each refused step its trust region stays wider
    and it gets lower. Measured on the 4-link arm with 12 knots, from the smooth start, after
    60 generations: 0.3477 Nm and a mean radius of 0.065 over the last 30, against 0.3541 Nm
    and 0.028 with corrections only of steps a constraint refused (as the other stages; at the
    Gauss nodes alone, before the peak's nodes between them: 0.3492 and 0.054 against 0.3572
    and 0.014)."""
    from search.algorithms import slp
    correct = slp.SequentialLP._correct
    outcomes = {}
    for corrected in (True, False):
        monkeypatch.setattr(slp.SequentialLP, "_correct", lambda self, y, trial: (
            corrected or trial["excess"] > 0) and correct(self, y, trial))
        problem, algorithm = four_link_slp(tmp_path)
        algorithm.results = [{"x": algorithm._initial, "work": 1.0, "peak": 1.0,
                              "feasible": True, "cost": 0}]     # the lowest-work stage done
        algorithm._begin_stage(algorithm._initial)
        assert algorithm.stage.kind == "peak"
        radii = []
        for _ in range(60):
            genomes = algorithm.ask()
            algorithm.tell(genomes, evaluate_for(algorithm, problem, genomes))
            radii.append(algorithm.radius)
        assert len(algorithm.results) == 1           # still the lowest-peak stage
        outcomes[corrected] = (algorithm.model["peak"], np.mean(radii[30:]))
    (peak, radius), (plain_peak, plain_radius) = outcomes[True], outcomes[False]
    assert peak < 0.985 * plain_peak
    assert radius > 2 * plain_radius


def planned_after(algorithm, entries):
    """The stages the sweep plans after finished stages ``entries``, each (kind, limit, role,
    work, peak), all feasible, the first two the extremes; each result's genome is its index
    (in every gene), so a start says which result it is."""
    from search.algorithms.slp import Stage
    algorithm.stages = [Stage(kind, limit, role) for kind, limit, role, _, _ in entries]
    algorithm.results = [{"x": np.full(algorithm.n_genes, float(i)), "work": work,
                          "peak": peak, "feasible": True, "cost": 170}
                         for i, (_, _, _, work, peak) in enumerate(entries)]
    algorithm.stage_index = len(entries) - 1
    before = len(algorithm.stages)
    algorithm._plan_sweep()
    return [(s.kind, s.limit, s.role) for s in algorithm.stages[before:]]


EXTREMES = [("work", None, "extreme", 0.5, 1.0), ("peak", None, "extreme", 3.0, 0.3)]


def test_the_down_sweep_restarts_at_its_anchors_and_goes_back_up_where_they_are_better(
        tmp_path):
    """Where the down sweep's next limit passes an anchor (front_points - 1 limits evenly
    spaced in log between the two extremes' peaks), it stops there and a second stage there
    starts from the lowest-work motion; where that one is better by more than ``MERGED``,
    stages go back up the sweep's limits from it, while they stay better; the sweep goes on
    from the better motion at the anchor."""
    from search.algorithms.slp import MERGED
    _, algorithm = four_link_slp(tmp_path)
    anchor = 0.3 ** (1 / 8)                               # 0.8603
    flat = EXTREMES + [("work", 0.9, "down", 0.501, 0.9), ("work", 0.87, "down", 0.502, 0.87)]
    assert planned_after(algorithm, flat) == [("work", anchor, "down"),
                                              ("work", anchor, "anchor")]
    assert np.all(algorithm._start_for(algorithm.stages[-1]) == 0)    # the lowest-work motion
    # within NARROWEST of the last limit: the anchor's stage at that limit
    near = EXTREMES + [("work", 0.9, "down", 0.501, 0.9), ("work", 0.865, "down", 0.502, 0.865)]
    assert planned_after(algorithm, near) == [("work", 0.865, "anchor")]
    # an anchor better than the sweep there: back up to the next looser limit, from it
    sweep = EXTREMES + [("work", 0.95, "down", 0.55, 0.95), ("work", 0.9, "down", 0.6, 0.9),
                        ("work", anchor, "down", 0.7, anchor)]
    better = sweep + [("work", anchor, "anchor", 0.65, anchor)]
    assert planned_after(algorithm, better) == [("work", 0.9, "back")]
    assert np.all(algorithm._start_for(algorithm.stages[-1]) == 5)    # the anchor's motion
    assert planned_after(algorithm, better + [("work", 0.9, "back", 0.58, 0.9)]) == [
        ("work", 0.95, "back")]
    # ... until a stage back is no longer better: the down sweep goes on, from the anchor
    stalled = better + [("work", 0.9, "back", 0.6 * (1 - MERGED / 2), 0.9)]
    (kind, limit, role), = planned_after(algorithm, stalled)
    assert (kind, role) == ("work", "down") and limit < anchor
    assert np.all(algorithm._start_for(algorithm.stages[-1]) == 5)
    # an anchor no better: no stage back, the sweep goes on from its own motion
    worse = sweep + [("work", anchor, "anchor", 0.71, anchor)]
    (kind, limit, role), = planned_after(algorithm, worse)
    assert (kind, role) == ("work", "down") and limit < anchor
    assert np.all(algorithm._start_for(algorithm.stages[-1]) == 4)


def test_the_up_sweep_starts_from_a_lowest_peak_stage_again(tmp_path):
    """Where the down sweep ends (a limit it did not reach, within NARROWEST of the last it
    did), the lowest peak is minimised again from the tightest motion found (here the down
    sweep's, below the first lowest-peak stage's), and the up sweep starts just above the
    lowest peak of any stage."""
    from search.algorithms.slp import TIGHTEST
    _, algorithm = four_link_slp(tmp_path)
    ended = EXTREMES + [("work", 0.295, "down", 3.1, 0.295), ("work", 0.293, "down", 3.2, 0.2931)]
    algorithm.results = []
    assert planned_after(algorithm, ended) == [("peak", None, "tight")]
    assert np.all(algorithm._start_for(algorithm.stages[-1]) == 3)    # the tightest motion
    tightened = ended[:3] + [("work", 0.293, "down", 3.2, 0.2931)] \
        + [("peak", None, "tight", 3.3, 0.29)]
    assert planned_after(algorithm, tightened) == [("work", 0.29 * (1 + TIGHTEST), "up")]


TWO_LINK_LARGE_MOVE = """\
robot: {name: two_link, masses: [1.2, 0.8], lengths: [0.30, 0.25]}
seed: 1
task: {start_deg: [0, -150], end_deg: [150, 0], duration: 2.0, steps: 400}
family: {name: dense, knots: 16}
algorithm: {name: slp, front_points: 2, stage_steps: 10, evaluations: 2000}
"""

#: The held-out 3-link case of ``tests/data/optima`` (its task on a coarser grid, fewer knots).
THREE_LINK_LARGE_MOVE = """\
robot: {name: three_link, masses: [0.6, 0.4, 0.2], lengths: [0.25, 0.2, 0.12]}
seed: 1
task: {start_deg: [10, -40, 60], end_deg: [120, 30, -30], duration: 5.0, steps: 500}
family: {name: dense, knots: 12}
algorithm: {name: slp, front_points: 2, stage_steps: 25, evaluations: 20000}
"""


def test_the_geodesic_start_follows_the_geodesic_of_the_arms_metric(tmp_path):
    """``Problem.geodesic_genome``: the dense family's motion along ``search bound``'s geodesic
    under the quintic law, at rest at both postures; halfway through it is at the geodesic's
    middle (the quintic law's progress is 1/2 there), which on this large move is far from the
    straight line's."""
    from search.dynamics.bound import arm_geodesic
    problem = build_problem(one_link(tmp_path, TWO_LINK_LARGE_MOVE))
    task = problem.task
    geodesic = arm_geodesic(problem.robot, tuple(task.start), tuple(task.end))
    middle = geodesic.path[geodesic.segments // 2]
    straight = 0.5 * (np.asarray(task.start) + np.asarray(task.end))
    assert np.abs(middle - straight).max() > 0.3           # rad: the geodesic bends away
    genome = problem.geodesic_genome()
    q, qd, _ = problem.family.states(genome[None], np.array([0.0, 0.5, 1.0]) * task.duration,
                                     task)
    assert q[0, 0] == pytest.approx(task.start, abs=1e-9)
    assert q[0, 2] == pytest.approx(task.end, abs=1e-9)
    assert np.abs(qd[0, [0, 2]]).max() < 1e-9
    assert np.abs(q[0, 1] - middle).max() < 0.02 * np.abs(middle - straight).max()


def test_the_lowest_work_stage_runs_again_from_the_geodesic_and_keeps_the_better(tmp_path):
    """The run hands slp the geodesic start (``geodesic_start``) beside the smooth straight
    line: the lowest-work stage runs from the line, then again from the geodesic, and keeps
    the lower work; the lowest-peak stage starts from the line's result, as without the
    geodesic (on the held-out 3-link example of ``tests/data/optima`` the lowest work from
    the straight line ended at 1.10x the optimum, from the geodesic 1.01x)."""
    assert ALGORITHMS["slp"].geodesic_start
    config = one_link(tmp_path, THREE_LINK_LARGE_MOVE)
    problem = build_problem(config)
    low, high = problem.bounds()
    straight, geodesic = problem.initial_genome(smooth=True), problem.geodesic_genome()
    assert not np.allclose(straight, geodesic, atol=1e-3)
    algorithm = ALGORITHMS["slp"](low, high, config.algorithm, config.seed, straight,
                                  **direction_arguments(problem), work_start=geodesic)
    assert algorithm.ask()[0] == pytest.approx(straight, abs=1e-9)
    archive = Archive(problem.n_genes, (1e9, 1e9))
    while algorithm.straight_work is None:
        one_generation(algorithm, problem, archive)
    assert algorithm.stage.kind == "work" and not algorithm.results
    assert algorithm.ask()[0] == pytest.approx(geodesic, abs=1e-9)
    while not algorithm.results:
        one_generation(algorithm, problem, archive)
    first = algorithm.straight_work
    assert algorithm.results[0]["work"] < first["work"]        # the geodesic's was better
    assert algorithm.stage.kind == "peak"
    line_result = low + first["x"] * (high - low)
    assert algorithm.ask()[0] == pytest.approx(line_result, abs=1e-9)


def test_a_run_hands_slp_the_geodesic_start(tmp_path, monkeypatch):
    """``run_search`` passes ``Problem.geodesic_genome`` as slp's ``work_start``."""
    handed = {}
    original = ALGORITHMS["slp"].__init__

    def spy(self, *args, work_start=None, **kwargs):
        handed["work_start"] = work_start
        original(self, *args, work_start=work_start, **kwargs)

    monkeypatch.setattr(ALGORITHMS["slp"], "__init__", spy)
    config = one_link(tmp_path, TWO_LINK_LARGE_MOVE, [("algorithm.evaluations", 50)])
    search.run(config, tmp_path / "run", progress=False, plots=False)
    assert handed["work_start"] == pytest.approx(build_problem(config).geodesic_genome())


def test_an_arm_with_gravity_gets_no_geodesic_start(tmp_path):
    """With gravity the lowest-work motion is no coast along the kinetic-energy geodesic (on
    the Panda example the front from the geodesic start's lowest-work motion was up to 7 %
    worse in its middle): ``geodesic_genome`` is None, so slp runs its lowest-work stage once,
    from the straight line."""
    vertical = TWO_LINK_LARGE_MOVE.replace("lengths: [0.30, 0.25]}",
                                           "lengths: [0.30, 0.25], gravity: 9.81}")
    assert build_problem(one_link(tmp_path, vertical)).geodesic_genome() is None
    assert build_problem(one_link(tmp_path, TWO_LINK_LARGE_MOVE)).geodesic_genome() is not None


def test_a_limit_stage_still_gaining_goes_on_up_to_its_longest(tmp_path):
    """A peak-limited stage at the end of its programs that still gained more than
    ``PROGRESS`` over its last window goes on for another ``stage_steps`` (with gravity the
    front bends, and a limit's motion lies far from its neighbour's), up to
    ``LIMIT_EXTENDED_STEPS`` times ``stage_steps``; then it ends."""
    from search.algorithms.slp import LIMIT_EXTENDED_STEPS, PROGRESS
    config = one_link(tmp_path)
    problem = build_problem(config)
    algorithm = ALGORITHMS["slp"](*problem.bounds(), config.algorithm, config.seed,
                                  problem.initial_genome(smooth=True),
                                  **direction_arguments(problem))
    archive = Archive(problem.n_genes, (1e9, 1e9))
    while algorithm.stage.limit is None or algorithm.model is None:   # a limit stage, begun
        one_generation(algorithm, problem, archive)
    assert algorithm.stage.role == "down"
    steps, finished = algorithm.parameters.stage_steps, len(algorithm.results)

    def at_its_budget_having_gained():
        algorithm.steps = algorithm._budget()
        algorithm.window_merit = algorithm.merit_x / (1 - 2 * PROGRESS)
        algorithm.merits = []                 # (the stall test needs a window of its own)
        algorithm._propose()

    at_its_budget_having_gained()
    assert algorithm.extra == steps and len(algorithm.results) == finished     # went on
    algorithm.extra = (LIMIT_EXTENDED_STEPS - 1) * steps                      # at its longest
    at_its_budget_having_gained()
    assert len(algorithm.results) == finished + 1                             # ended
