"""CMA-ES's polish (``algorithm.polish``): the last share of the budget runs slp's lowest-work
stage from CMA-ES's best genome. On the 4-link example's arm, whose torque limits the straight
line's trapezoid start breaks by far, CMA-ES alone does not get inside them in a small budget;
the polish does, with less work. A checkpoint taken in the polish resumes to the same bits, and
the settings the polish cannot serve are refused at load time."""
import json
from pathlib import Path

import numpy as np
import pytest

from search.algorithms import ALGORITHMS
from search.config import ConfigError, load_config
from search.config.build import build_problem
from search.problem.archive import Archive
from search.runs.checkpoint import decode, encode
from search.runs.runner import direction_arguments, evaluate_for, one_generation

ROBOTS = Path(__file__).resolve().parent.parent / "configs" / "robots"
FOUR_LINK = f"""\
robot: {ROBOTS}/four_link_payload.yaml
seed: 1
task: {{start_deg: [-30, 60, 30, -20], end_deg: [90, -30, 40, 20], duration: 3.0, steps: 600}}
family: {{name: dense, knots: 12}}
algorithm: {{name: cmaes, population: 16, sigma0: 0.003, evaluations: 3000, polish: 0.5}}
"""


def four_link(tmp_path, overrides=()):
    path = tmp_path / "four_link.yaml"
    path.write_text(FOUR_LINK)
    config = load_config(path, list(overrides))[0]
    problem = build_problem(config)
    return config, problem


def fresh(config, problem):
    return ALGORITHMS["cmaes"](*problem.bounds(), config.algorithm, config.seed,
                               problem.initial_genome(), **direction_arguments(problem),
                               work_start=problem.geodesic_genome(),
                               smooth_start=problem.initial_genome(smooth=True))


def best_feasible_work(archive):
    """The least W of the feasible genomes added (inf: none)."""
    return archive.best_work


@pytest.fixture(autouse=True)
def one_blas_thread():
    """As the runner's loop: CMA-ES's eigendecompositions on several BLAS threads give other
    bits, and the restored strategy replays its generations."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def test_the_polish_starts_from_cmaes_best_and_gets_inside_the_torque_limits(tmp_path):
    config, problem = four_link(tmp_path)
    algorithm = fresh(config, problem)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    while algorithm._polisher is None:
        one_generation(algorithm, problem, archive)
    cmaes_best = best_feasible_work(archive)
    told = algorithm.told
    # CMA-ES's half, to the end of its last generation (of its last restart's population)
    assert 1500 <= told < 1500 + algorithm._record["popsize"]
    start = algorithm.low + algorithm.stage_best[0] * algorithm._span
    np.testing.assert_array_equal(algorithm.ask()[0], start)   # (slp's ask does not draw)
    assert algorithm.needs_nodes
    geodesic = (problem.geodesic_genome() - algorithm.low) / algorithm._span
    np.testing.assert_allclose(algorithm._polisher._work_start, geodesic, atol=1e-12)
    while not algorithm.done:
        one_generation(algorithm, problem, archive)
    assert algorithm.told <= config.algorithm.evaluations + algorithm._polisher.stencil_size
    polished = best_feasible_work(archive)
    assert np.isfinite(polished)
    assert polished < 0.9 * cmaes_best              # (cmaes_best: inf if none was feasible)


def test_without_the_polish_cmaes_stays_outside_the_limits_here(tmp_path):
    """What the polish is for: CMA-ES alone, the same budget, ends with no feasible genome or
    one of more work than the polished run's."""
    config, problem = four_link(tmp_path, [("algorithm.polish", 0.0)])
    algorithm = fresh(config, problem)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    while not algorithm.done:
        one_generation(algorithm, problem, archive)
    assert algorithm._polisher is None and not getattr(algorithm, "needs_nodes")
    polished_config, polished_problem = four_link(tmp_path)
    polished = fresh(polished_config, polished_problem)
    polished_archive = Archive(problem.n_genes, (1.0, 1.0))
    while not polished.done:
        one_generation(polished, polished_problem, polished_archive)
    assert best_feasible_work(polished_archive) < 0.9 * best_feasible_work(archive)


def test_a_state_saved_in_the_polish_goes_on_to_the_same_bits(tmp_path):
    config, problem = four_link(tmp_path, [("algorithm.evaluations", 1200)])

    def finish(algorithm, archive):
        asked = []      # (CMA-ES's ask draws: once a generation)
        while not algorithm.done:
            genomes = algorithm.ask()
            objectives = evaluate_for(algorithm, problem, genomes)
            algorithm.tell(genomes, objectives)
            archive.add(genomes, objectives)
            asked.append(genomes)
        return np.concatenate(asked)

    reference = finish(fresh(config, problem), Archive(problem.n_genes, (1.0, 1.0)))
    first = fresh(config, problem)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    while first._polisher is None:
        one_generation(first, problem, archive)
    for _ in range(5):                           # a few of the polish's programs
        one_generation(first, problem, archive)
    saved = decode(json.loads(json.dumps(encode(first.state()))))
    restored = fresh(config, problem)
    restored.restore(saved)
    assert restored.needs_nodes
    np.testing.assert_array_equal(finish(restored, archive), reference[first.told:])


@pytest.mark.parametrize("overrides, blamed", [
    ([("algorithm.peak_limits", [1.0, 0.5])], "algorithm.polish"),
    ([("objectives", ["positive_work", "peak_torque"])], "objectives"),
    ([("algorithm.polish", 1.0)], "algorithm.polish"),
])
def test_settings_the_polish_cannot_serve_are_refused(tmp_path, overrides, blamed):
    with pytest.raises(ConfigError, match=blamed.replace(".", r"\.")):
        four_link(tmp_path, overrides)


def test_a_polished_run_refuses_a_larger_budget_and_a_plain_one_takes_it(tmp_path):
    config, _ = four_link(tmp_path)
    cmaes = ALGORITHMS["cmaes"]
    refused = cmaes.extension_refused(config.algorithm, ["algorithm.evaluations"])
    assert refused is not None and refused[0] == "algorithm.evaluations"
    plain, _ = four_link(tmp_path, [("algorithm.polish", 0.0)])
    assert cmaes.extension_refused(plain.algorithm, ["algorithm.evaluations"]) is None


TWO_LINK = """\
robot: {name: two_link, masses: [1.0, 0.8], lengths: [0.30, 0.25]}
seed: 1
task: {start_deg: [0, 10], end_deg: [120, 100], duration: 2.0, steps: 400}
family: {name: dense, knots: 12}
algorithm: {name: cmaes, population: 8, sigma0: 0.01, evaluations: 600, polish: 0.5}
"""


@pytest.mark.parametrize("polish", [0.5, 0.0])
def test_the_run_hands_cmaes_the_polish_starts_only_when_it_polishes(tmp_path, monkeypatch,
                                                                     polish):
    """With a polish, ``run_search`` hands CMA-ES the directions and the geodesic start that
    slp's stage takes; without one, nothing (no geodesic computed, the run as before)."""
    import search
    cmaes = ALGORITHMS["cmaes"]
    handed = {}
    original = cmaes.__init__

    def spy(self, *args, **kwargs):
        handed.update(kwargs)
        original(self, *args, **kwargs)

    monkeypatch.setattr(cmaes, "__init__", spy)
    path = tmp_path / "two_link.yaml"
    path.write_text(TWO_LINK)
    config = load_config(path, [("algorithm.polish", polish)])[0]
    search.run(config, tmp_path / "run", progress=False, plots=False)
    if not polish:
        assert handed == {}
        return
    assert set(handed) == {"directions", "direction_nodes", "work_start", "smooth_start"}
    problem = build_problem(config)
    assert handed["work_start"] == pytest.approx(problem.geodesic_genome())
    assert handed["smooth_start"] == pytest.approx(problem.initial_genome(smooth=True))


def test_with_gravity_the_polish_starts_again_from_the_smooth_straight_line(tmp_path):
    """An arm with gravity has no geodesic start: the polish's second start is the straight
    line under slp's smooth time law."""
    path = tmp_path / "vertical.yaml"
    path.write_text(TWO_LINK.replace("lengths: [0.30, 0.25]}",
                                     "lengths: [0.30, 0.25], gravity: 9.81}"))
    config = load_config(path)[0]
    problem = build_problem(config)
    assert problem.geodesic_genome() is None
    algorithm = fresh(config, problem)
    archive = Archive(problem.n_genes, (1.0, 1.0))
    while algorithm._polisher is None:
        one_generation(algorithm, problem, archive)
    smooth = (problem.initial_genome(smooth=True) - algorithm.low) / algorithm._span
    np.testing.assert_allclose(algorithm._polisher._work_start, smooth, atol=1e-12)


def test_a_polished_run_that_ends_early_leaves_its_progress_bar_full(tmp_path, monkeypatch):
    """The polish ends once converged, before the budget's last generation: the bar (counting
    generations of the first population) is filled when the search is done; it had stopped
    where the polish ended (about 91 % on the paper's task)."""
    import search
    from search.runs import runner
    bars = []

    class Bar:
        def __init__(self, total):
            self.total, self.n, self.closed = total, 0, False

        def update(self, count):
            self.n += count

        def set_postfix(self, **values):
            pass

        def close(self):
            self.closed = True

    def progress(total, enabled, label):
        bars.append(Bar(total))
        return bars[-1]

    monkeypatch.setattr(runner, "_progress", progress)
    path = tmp_path / "two_link.yaml"
    path.write_text(TWO_LINK)
    config = load_config(path)[0]
    search.run(config, tmp_path / "run", progress=True, plots=False)
    bar = bars[0]
    log = (tmp_path / "run" / "convergence.csv").read_text().splitlines()
    generations = len(log) - 1                # a row a generation, under the header
    assert generations < bar.total            # the polish ended early here ...
    assert bar.closed and bar.n == bar.total  # ... and the bar says the search is complete
