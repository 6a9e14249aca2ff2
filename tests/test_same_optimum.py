"""The engine (issue 20) keeps the optimum: on random scenes of every kind (points, k1/k2, lines,
priors, views with smoothing, robust) today's core.solve and core.solve_views find the same
optimum as the core of 9ca1863, loaded from git (devtools.reference_core): the cost equal to 1e-9
relative and the camera to 1e-6, or a lower cost over the same pins; robust runs keep the same
inliers. Both results are costed by the reference's own evaluation of the problem (its residual
functions and weights), so a change in how today's core counts cannot hide a change of optimum."""

import math

import numpy as np
import pytest
from lines_scenes import axis_segments, camera_at, project_segments, random_edges

import core
from core import quaternion
from devtools import reference_core
from synthetic import perturbed, random_scene

ref = reference_core.load()
pytestmark = pytest.mark.skipif(ref is None, reason=reference_core.why or "no reference core")

COST_REL = 1e-9
CAMERA_REL = 1e-6
SEEDS = range(6)


def _ref_camera(c):
    """Today's camera as the reference core's Camera (the same fields)."""
    return reference_core.camera_in(ref, c)


def _camera_off(a, b, distance) -> float:
    """The largest of: relative focal, position over the scene's distance, rotation (rad), principal
    point over the focal, and each distortion coefficient (absolute)."""
    parts = [abs(a.focal / b.focal - 1.0), float(np.linalg.norm(np.subtract(a.position, b.position))) / distance,
             quaternion.angle_between(a.rotation, b.rotation),
             float(np.abs(np.subtract(a.principal_point, b.principal_point)).max()) / b.focal]  # fmt: skip
    if a.distortion is not None:
        parts.append(float(np.abs(np.subtract(a.distortion.coefficients, b.distortion.coefficients)).max()))
    return max(parts)


def _single_cost(args, kwargs, camera) -> float:
    """The reference core's cost of core.solve's problem at `camera`: the weighted squared rows of
    its points, edge and direction pins (core.lines' stacked blocks, direction segments held with
    the start's lens taken out) and its priors' rows; the pins that count only (inliers when robust)."""
    points, targets, start = args
    names = start.distortion.names if start.distortion is not None else ()
    kw = {k: kwargs.get(k) for k in ("weights", "edges", "directions", "edge_weights", "direction_weights", "priors")}
    problem = ref.problem.make_problem(points, targets, kw["weights"], (), None, False, (), names, kw["edges"],
                                       kw["directions"], kw["edge_weights"], kw["direction_weights"],
                                       kw["priors"])  # fmt: skip
    cam = _ref_camera(camera)
    R, C = cam.rotation_matrix, np.asarray(cam.position)
    if problem.lined:
        held = ref.lines.held_segments(problem, _ref_camera(start))
        _, r, _, _ = ref.lines.stacked_blocks(problem, cam.focal, R, C, cam.principal_point, cam.aspect,
                                              cam.distortion, 0.0, False, held)  # fmt: skip
        r = r * problem.row_weights
    else:
        h = cam.project(problem.points) - problem.targets
        r = (h * problem.weights[:, None]).reshape(-1)
    cost = float(r @ r)
    if problem.priors:
        rp, _ = ref.priors.prior_rows(problem.priors, cam.focal, R, 9, False)
        cost += float(rp @ rp)
    return cost


def _compare_single(args, kwargs, distance=8.0):
    """core.solve and the reference's on one problem: the same optimum (or ours lower), the same inliers."""
    ours = core.solve(*args, **kwargs)
    theirs = ref.solve(args[0], args[1], _ref_camera(args[2]), **kwargs)
    if kwargs.get("robust"):
        for name in ("inliers", "edge_inliers", "direction_inliers"):
            a, b = getattr(ours, name), getattr(theirs, name)
            assert (a is None) == (b is None), name
            if a is not None:
                assert np.array_equal(a, b), (name, np.flatnonzero(a != b))
        # costed over the same pins: the inliers as weights
        kwargs = dict(kwargs, weights=np.where(ours.inliers, kwargs.get("weights", 1.0), 0.0))
        if ours.edge_inliers is not None:
            kwargs["edge_weights"] = np.where(ours.edge_inliers, kwargs.get("edge_weights", 1.0), 0.0)
        if ours.direction_inliers is not None:
            kwargs["direction_weights"] = np.where(ours.direction_inliers, kwargs.get("direction_weights", 1.0), 0.0)
    assert ours.converged == theirs.converged
    assert (ours.degenerate is None) == (theirs.degenerate is None)
    c_ours, c_theirs = _single_cost(args, kwargs, ours.camera), _single_cost(args, kwargs, theirs.camera)
    off = _camera_off(ours.camera, theirs.camera, distance)
    same = abs(c_ours - c_theirs) <= COST_REL * max(c_theirs, 1e-300) + 1e-24 and off <= CAMERA_REL
    lower = c_ours < c_theirs
    assert same or lower, (c_ours, c_theirs, (c_ours - c_theirs) / c_theirs, off)
    return ours, theirs


def _noisy(rng, m=20, noise=1.0, focal=1200.0):
    points, truth = random_scene(rng, m, focal=focal)
    targets = truth.project(points) + rng.normal(0.0, noise, (m, 2))
    return points, targets, truth


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("m", [6, 20, 150])
def test_points_seven_and_six_dof(seed, m):
    rng = np.random.default_rng(1000 + seed)
    points, targets, truth = _noisy(rng, m)
    start = perturbed(rng, truth, 10.0, 0.1, 0.05, 8.0)
    _compare_single((points, targets, start), {})
    _compare_single((points, targets, start), dict(restart=False))
    _compare_single((points, targets, start), dict(lock=("focal",), restart=False))
    w = rng.uniform(0.2, 2.0, m)
    w[0] = 0.0
    _compare_single((points, targets, start), dict(weights=w, solve_principal_point=m > 6))


@pytest.mark.parametrize("seed", SEEDS)
def test_orthographic(seed):
    rng = np.random.default_rng(2000 + seed)
    points, truth = random_scene(rng, 30)
    ortho = truth.replace(projection="orthographic", focal=150.0)
    targets = ortho.project(points) + rng.normal(0.0, 0.5, (30, 2))
    start = perturbed(rng, ortho, 5.0, 0.05, 0.05, 8.0)
    _compare_single((points, targets, start), dict(restart=False))
    _compare_single((points, targets, start), {})


@pytest.mark.parametrize("seed", SEEDS)
def test_lens_k1_k2(seed):
    rng = np.random.default_rng(3000 + seed)
    points, truth = random_scene(rng, 50)
    lens = core.Distortion("POLYNOMIAL", (-0.08, 0.02, 0.0))
    targets = truth.replace(distortion=lens).project(points) + rng.normal(0.0, 0.5, (50, 2))
    start = perturbed(rng, truth, 3.0, 0.03, 0.02, 8.0).replace(distortion=core.Distortion("POLYNOMIAL", (0.0,) * 3))
    _compare_single((points, targets, start), dict(solve_distortion=("k1", "k2"), restart=False))
    _compare_single((points, targets, start), dict(solve_distortion=("k1",)))
    held = start.replace(distortion=core.Distortion("POLYNOMIAL", (-0.05, 0.0, 0.0)))
    _compare_single((points, targets, held), dict(restart=False))


@pytest.mark.parametrize("seed", SEEDS)
def test_lines_and_points(seed):
    rng = np.random.default_rng(4000 + seed)
    truth = camera_at((6.0 + rng.uniform(-1, 1), -7.0, 4.0), focal=1000.0 + 100.0 * rng.uniform())
    ends, lines_of = random_edges(rng, 30)
    lines = lines_of(truth) + rng.normal(0.0, 0.5, (30, 2, 2))
    points = rng.uniform(-2.0, 2.0, (10, 3))
    targets = truth.project(points) + rng.normal(0.0, 0.5, (10, 2))
    dirs, segs = axis_segments(rng, 2)
    segments = project_segments(truth, segs) + rng.normal(0.0, 0.3, (6, 2, 2))
    start = perturbed(rng, truth, 4.0, 0.05, 0.03, 10.0)
    _compare_single((points, targets, start), dict(edges=(ends, lines), restart=False), distance=10.0)
    _compare_single((points, targets, start), dict(edges=(ends, lines), directions=(dirs, segments)), distance=10.0)
    _compare_single((points[:2], targets[:2], start), dict(directions=(dirs, segments), restart=False), distance=10.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_priors(seed):
    rng = np.random.default_rng(5000 + seed)
    points, targets, truth = _noisy(rng, 12)
    start = perturbed(rng, truth, 5.0, 0.05, 0.03, 8.0)
    priors = {"focal": (truth.focal * (1.0 + 0.03 * rng.normal()), 20.0), "roll": (0.01, 0.02)}
    _compare_single((points, targets, start), dict(priors=priors, restart=False))
    _compare_single((points, targets, start), dict(priors=priors))


@pytest.mark.parametrize("seed", SEEDS)
def test_robust(seed):
    rng = np.random.default_rng(6000 + seed)
    points, targets, truth = _noisy(rng, 50, noise=0.5)
    bad = rng.choice(50, 15, replace=False)
    targets[bad] += rng.uniform(30.0, 80.0, (15, 2)) * rng.choice([-1.0, 1.0], (15, 2))
    start = perturbed(rng, truth, 5.0, 0.05, 0.03, 8.0)
    _compare_single((points, targets, start), dict(robust=True))
    _compare_single((points, targets, start), dict(robust=True, lock=("focal",)))


# Views.


def _shot(rng, frames, tracks, lens=None, noise=0.5, zoom=False):
    points = rng.uniform(-1.0, 1.0, (tracks, 3)) * (3.0, 3.0, 1.5)
    cameras, targets = [], []
    for i in range(frames):
        s = i / max(frames - 1, 1)
        eye = np.array([10.0 * math.cos(0.6 * s), 10.0 * math.sin(0.6 * s), 2.0 + s])
        f = 1500.0 * (1.0 + 0.2 * s) if zoom else 1500.0
        cam = camera_at(eye, target=(0.2 * s, 0.0, 0.0), focal=f, size=(1920, 1080))
        cameras.append(cam)
        seen = cam if lens is None else cam.replace(distortion=lens)
        targets.append(seen.project(points) + rng.normal(0.0, noise, (tracks, 2)))
    starts = [perturbed(rng, c, 1.0, 0.02, 0.01, 10.0) for c in cameras]
    if lens is not None:
        starts = [c.replace(distortion=core.Distortion(lens.model, (0.0,) * len(lens.coefficients))) for c in starts]
    return [points] * frames, targets, starts


def _views_cost(args, kwargs, cameras, weights) -> float:
    """The reference core's joint cost (pins, smoothing, priors) at `cameras`, its own setup from
    the same starts (the smoothing's scales are the starts')."""
    points, targets, starts = args
    names = ("shared", "solve_distortion", "solve_principal_point", "weights", "lock", "stiffness", "smoothing",
             "focal_smoothing", "max_iterations", "tolerance", "priors")  # fmt: skip
    defaults = dict(shared=("focal",), solve_distortion=(), solve_principal_point=False, weights=None, lock=(),
                    stiffness=None, smoothing=0.0, focal_smoothing=0.0, max_iterations=100, tolerance=1e-12,
                    priors=None)  # fmt: skip
    o = dict(defaults, **{k: v for k, v in kwargs.items() if k in names})
    setup = ref.views._Setup(points, targets, [_ref_camera(c) for c in starts], o["shared"], o["solve_distortion"],
                             o["solve_principal_point"], o["weights"], o["lock"], o["stiffness"], o["smoothing"],
                             o["focal_smoothing"], o["max_iterations"], o["tolerance"], o["priors"])  # fmt: skip
    first = cameras[0]
    x = dict(f=np.array([c.focal for c in cameras]), pp=np.array([c.principal_point for c in cameras]),
             q=np.array([c.rotation for c in cameras]), C=np.array([c.position for c in cameras], dtype=float),
             coefficients=np.array(first.distortion.coefficients if first.distortion is not None else (),
                                   float))  # fmt: skip
    return ref.views._evaluate(setup, x, weights, False)["cost"]


def _compare_views(args, kwargs, distance=10.0):
    ours = core.solve_views(*args, **kwargs)
    theirs = ref.solve_views(args[0], args[1], [_ref_camera(c) for c in args[2]], **kwargs)
    assert ours.converged == theirs.converged
    F = len(args[2])
    M = max(len(p) for p in args[0])
    weights = np.zeros((F, M))
    for i, p in enumerate(args[0]):
        w = np.ones(len(p)) if kwargs.get("weights") is None else kwargs["weights"][i]
        if kwargs.get("robust"):
            assert np.array_equal(ours.inliers[i], theirs.inliers[i]), (i, np.flatnonzero(ours.inliers[i]))
            w = np.where(ours.inliers[i], w, 0.0)
        weights[i, : len(p)] = w
    c_ours = _views_cost(args, kwargs, ours.cameras, weights)
    c_theirs = _views_cost(args, kwargs, theirs.cameras, weights)
    off = max(_camera_off(a, b, distance) for a, b in zip(ours.cameras, theirs.cameras, strict=True))
    same = abs(c_ours - c_theirs) <= COST_REL * c_theirs and off <= CAMERA_REL
    lower = c_ours < c_theirs
    assert same or lower, (c_ours, c_theirs, (c_ours - c_theirs) / c_theirs, off)


@pytest.mark.parametrize("seed", range(4))
def test_views_smoothing_and_shared_lens(seed):
    rng = np.random.default_rng(7000 + seed)
    args = _shot(rng, 12, 15)
    _compare_views(args, dict(smoothing=1.0))
    _compare_views(args, dict(shared=(), smoothing=0.5, focal_smoothing=1.0))
    _compare_views(args, dict(shared=("focal", "principal_point"), solve_principal_point=True))
    zoom = _shot(rng, 10, 12, zoom=True)
    _compare_views(zoom, dict(shared=(), focal_smoothing=2.0, priors={"roll": (0.0, 0.05)}))


@pytest.mark.parametrize("seed", range(4))
def test_views_lens_and_priors(seed):
    rng = np.random.default_rng(8000 + seed)
    lens = core.Distortion("POLYNOMIAL", (-0.06, 0.01, 0.0))
    args = _shot(rng, 6, 25, lens=lens)
    _compare_views(args, dict(solve_distortion=("k1", "k2")))
    _compare_views(args, dict(solve_distortion=("k1",), priors={"focal": (1480.0, 10.0)}, smoothing=0.3))


@pytest.mark.parametrize("seed", range(4))
def test_views_robust(seed):
    rng = np.random.default_rng(9000 + seed)
    points, targets, starts = _shot(rng, 8, 20)
    for i in range(8):
        j = rng.choice(20, 3, replace=False)
        targets[i][j] += rng.uniform(25.0, 60.0, (3, 2))
    _compare_views((points, targets, starts), dict(robust=True, smoothing=0.2))
