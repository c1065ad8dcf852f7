"""Trajectory families: boundary conditions, exact special cases, gene layout."""
import numpy as np
import pytest

from search.trajectories import techniques
from search.trajectories.via_points import MultiSegment
from search.dynamics.task import Task


@pytest.fixture
def task():
    return Task.paper(steps=400)


def test_blend_of_half_the_duration_is_the_papers_accel_decel(task):
    """A single blended segment with blend T/2 is exactly eq. 7 (p = 1/2)."""
    np.testing.assert_allclose(techniques.linear(task, task.duration / 2),
                               techniques.accel_decel(task), rtol=0, atol=1e-14)


def test_linear_has_constant_speed_between_blends(task):
    """Between the blends the linear technique moves at Delta / (T - b)."""
    blend = 1.0
    q = techniques.linear(task, blend)[0]
    t = task.times
    inside = (t > blend + 1e-9) & (t < task.duration - blend - 1e-9)
    speed = np.gradient(q, t, axis=0)[inside]
    np.testing.assert_allclose(speed, np.broadcast_to(task.displacement / (task.duration - blend),
                                                      speed.shape), rtol=1e-9)


def test_acceleration_during_blend_is_constant(task):
    """The departure blend has constant acceleration v / b, as a parabolic blend should."""
    blend = 2.0
    q = techniques.linear(task, blend)[0]
    dt = task.dt
    acc = np.diff(q, 2, axis=0) / dt**2
    first = acc[1:int(blend / dt) - 1]
    expected = task.displacement / (task.duration - blend) / blend
    np.testing.assert_allclose(first, np.broadcast_to(expected, first.shape), rtol=1e-6)


@pytest.mark.parametrize("generator", ["accel_decel", "cos_var", "linear", "bilinear", "multi"])
def test_rest_to_rest_at_the_exact_postures(task, generator):
    """Every family starts and ends at the task's postures, at rest (parabolic departure)."""
    if generator == "linear":
        q = techniques.linear(task, 0.64)
    elif generator == "bilinear":
        q = techniques.bilinear(task, np.radians([5.19, 94.35, -19.36]), 0.64)
    elif generator == "multi":
        family = MultiSegment(via_points=3)
        low, high = family.bounds(3)
        genomes = np.random.default_rng(0).uniform(low, high, size=(5, low.size))
        q = family.trajectories(genomes, task)
    else:
        q = getattr(techniques, generator)(task)
    np.testing.assert_allclose(q[:, 0], np.broadcast_to(task.start, q[:, 0].shape), atol=1e-12)
    np.testing.assert_allclose(q[:, -1], np.broadcast_to(task.end, q[:, -1].shape), atol=1e-12)
    # From rest, q(2 dt) - q(0) = 4 (q(dt) - q(0)) up to O(dt^2) (exactly for a parabola).
    np.testing.assert_allclose(q[:, 2] - q[:, 0], 4 * (q[:, 1] - q[:, 0]), rtol=1e-4, atol=1e-15)
    np.testing.assert_allclose(q[:, -3] - q[:, -1], 4 * (q[:, -2] - q[:, -1]), rtol=1e-4,
                               atol=1e-15)


def test_bilinear_midpoint_is_reached_when_there_is_no_corner(task):
    """A midpoint on the straight line leaves the linear technique unchanged."""
    mid = 0.5 * (np.asarray(task.start) + np.asarray(task.end))
    np.testing.assert_allclose(techniques.bilinear(task, mid, 0.64), techniques.linear(task, 0.64),
                               atol=1e-13)


@pytest.mark.parametrize("via_points", [0, 1, 3, 5])
def test_straight_line_genome_gives_the_linear_technique(task, via_points):
    """Via points on the straight line, equally spaced, give the paper's linear technique."""
    family = MultiSegment(via_points=via_points, blend_bounds=(0.1, 10.0),
                                   segment_weight_bounds=(0.5, 2.0))
    genome = family.straight_line_genome(3)
    assert genome.size == family.n_genes(3) == len(family.gene_names(3))
    np.testing.assert_allclose(family.trajectories(genome[None], task),
                               techniques.linear(task, family.blend_duration), atol=1e-13)


def test_no_via_point_and_blend_half_duration_is_accel_decel(task):
    """Multi-segment with K = 0 and a blend gene of T/2 is the paper's a+a-."""
    family = MultiSegment(via_points=0, blend_bounds=(0.1, task.duration / 2))
    q = family.trajectories(np.array([[task.duration / 2]]), task)
    np.testing.assert_allclose(q, techniques.accel_decel(task), atol=1e-14)


def test_bilinear_family_is_one_via_point(task):
    """Gene g places the via point at theta0 + g (thetaF - theta0), as the paper's eq. 9."""
    family = MultiSegment(via_points=1, via_bounds=(0.0, 1.0))
    g = np.array([[0.3, 0.7, 0.1]])
    mid = np.asarray(task.start) + g[0] * task.displacement
    np.testing.assert_allclose(family.trajectories(g, task), techniques.bilinear(task, mid, 0.64),
                               atol=1e-13)


def test_gene_layout_and_bounds():
    """Via genes first (via-major), then the blend gene, then the segment weights."""
    family = MultiSegment(via_points=2, via_bounds=(-1, 2), blend_bounds=(0.1, 5),
                                   segment_weight_bounds=(0.2, 1))
    assert family.gene_names(3)[:4] == ["via1_theta1", "via1_theta2", "via1_theta3", "via2_theta1"]
    assert family.gene_names(3)[6] == "blend_duration"
    low, high = family.bounds(3)
    assert low.tolist() == [-1] * 6 + [0.1] + [0.2] * 3
    assert high.tolist() == [2] * 6 + [5] + [1] * 3


def test_generation_never_writes_its_input(task):
    """Genomes may be read-only (joblib memory maps)."""
    family = MultiSegment(via_points=2, blend_bounds=(0.1, 5))
    genomes = np.tile(family.straight_line_genome(3), (4, 1))
    genomes.setflags(write=False)
    family.trajectories(genomes, task)


def test_multisegment_decode_names_what_the_genes_mean():
    """decode gives the via angles the genes place (eq. 9), the blend and the knot times, and
    the blends' windows are centred on the knots with the blend's width."""
    import numpy as np
    from search.trajectories.via_points import MultiSegment
    from search.dynamics.task import Task
    task = Task.paper()
    family = MultiSegment(via_points=2, blend_bounds=(0.2, 9.0), segment_weight_bounds=(0.5, 2.0))
    genome = np.array([[0.5, -1.0, 2.0, 0.25, 0.0, 1.0, 3.0, 1.0, 2.0, 1.0]])
    decoded = family.decode(genome, task)
    start, span = np.array(task.start), np.array(task.displacement)
    np.testing.assert_allclose(decoded["via_angles"][0, 0], start + [0.5, -1.0, 2.0] * span)
    np.testing.assert_allclose(decoded["via_angles"][0, 1], start + [0.25, 0.0, 1.0] * span)
    assert decoded["blend_duration"][0] == 3.0
    times = decoded["knot_times"][0]
    assert times[0] == 1.5 and times[-1] == task.duration - 1.5
    np.testing.assert_allclose(np.diff(times), np.array([1.0, 2.0, 1.0]) / 4 * (task.duration - 3.0))
    np.testing.assert_allclose(decoded["blend_windows"][0, :, 1] - decoded["blend_windows"][0, :, 0], 3.0)
