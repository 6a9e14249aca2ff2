"""core.triangulate and core.solve_bundle: unknown points placed from what the cameras see, and
bundle-adjusted with the cameras (issue 22).

On truth nobody here wrote: the Oxford VGG multi-view sets with their published cameras and 3D points
(tests/vgg_bundle.py), each point checked against an independent per-point Gauss-Newton through a
3 x 4 matrix; the Wadham survey solve (every third point known, the cameras started from their known
pins alone); the joint optimum against scipy's least_squares on residuals written here independently
of core; the covariance's honesty on synthetic scenes with known noise.
"""

import math

import numpy as np
import pytest

import core
from core import bundle
from tests import vgg_bundle as vb
from tests.bundle_scenes import ring_scene

HELD = ("focal", "position", "rotation")


def _matrix(cam):
    """The 3 x 4 P = K R [I | -C] of a core.Camera (no skew, no lens), for the independent checks."""
    K = np.array([[cam.focal, 0.0, cam.principal_point[0]], [0.0, cam.aspect * cam.focal, cam.principal_point[1]],
                  [0.0, 0.0, 1.0]])  # fmt: skip
    R = cam.rotation_matrix
    return K @ np.hstack([R, -R @ np.asarray(cam.position)[:, None]])


def _refined(cams, obs):
    """The linear start and each point's least-squares optimum in pixels, the cameras held."""
    X, valid = core.triangulate(cams, obs)
    sol = core.solve_bundle(X, obs, cams, free_points=np.ones(len(X), bool), lock=HELD)
    return X, valid, sol


# Triangulation with the published cameras held.


@pytest.mark.parametrize("name", vb.COLLEGES)
def test_vgg_colleges_triangulated_at_the_published_points(name):
    cams, _, published, obs = vb.load(name)
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged, sol.message
    assert np.array_equal(sol.valid, valid) and valid.mean() > 0.95
    linear = np.linalg.norm(X - published, axis=1)[valid] / size
    refined = np.linalg.norm(sol.points - published, axis=1)[valid] / size
    print(f"{name}: linear median {np.median(linear):.1e}, refined median {np.median(refined):.1e} of the scene's size")
    assert np.median(refined) <= 1e-3
    assert np.median(linear) <= 1e-3
    # each point its own least-squares optimum in pixels: an independent Gauss-Newton through P matrices
    Ps = np.array([_matrix(c) for c in cams])
    view, point, targets = obs
    worst = 0.0
    for i in np.flatnonzero(valid):
        on = point == i
        g = vb.gauss_newton_point(Ps[view[on]], targets[on], X[i].copy())
        worst = max(worst, float(np.linalg.norm(g - sol.points[i])) / size)
    assert worst <= 1e-8, worst
    # the unseen ones are named and left as they were
    unseen = [w for w in sol.warnings if w.code == bundle.POINT_UNSEEN]
    assert sorted(unseen[0].pins if unseen else ()) == np.flatnonzero(~valid).tolist()
    assert np.array_equal(sol.points[~valid], X[~valid])


def test_vgg_model_house_skew_cost_reported():
    """Model-House's last views carry up to 26 px of skew, which core's camera drops: the points placed
    with the skew-free cameras against those placed through the published P (skew kept)."""
    cams, Ps, published, obs = vb.load("Model-House")
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged and valid.all()
    view, point, targets = obs
    Ps = np.array(Ps)
    with_skew = np.array([vb.gauss_newton_point(Ps[view[point == i]], targets[point == i], X[i].copy())
                          for i in range(len(X))])  # fmt: skip
    skew_free = np.linalg.norm(sol.points - published, axis=1) / size
    kept = np.linalg.norm(with_skew - published, axis=1) / size
    moved = np.linalg.norm(sol.points - with_skew, axis=1) / size
    print(f"Model-House: from the published points, median {np.median(skew_free):.1e} (95th percentile "
          f"{np.percentile(skew_free, 95):.1e}) of the scene's size with the skew dropped, {np.median(kept):.1e} "
          f"({np.percentile(kept, 95):.1e}) with it kept; dropping it moves the points by median "
          f"{np.median(moved):.1e}, at most {moved.max():.1e}")  # fmt: skip
    assert np.median(kept) <= 1e-3  # the skew is what the rest costs
    assert np.median(skew_free) <= 1e-3 and np.percentile(skew_free, 95) <= 2e-2


def test_vgg_corridor_weak_depth_flagged():
    """The Corridor's forward motion makes depth weak: its median and 95th percentile reported, the
    points whose rays meet at less than 2 degrees flagged, and none of the others."""
    cams, _, published, obs = vb.load("Corridor")
    size = vb.scene_size(published)
    X, valid, sol = _refined(cams, obs)
    assert sol.converged, sol.message
    d = np.linalg.norm(sol.points - published, axis=1)[valid] / size
    poor = [w for w in sol.warnings if w.code == bundle.POINT_POORLY_PLACED]
    flagged = np.array(sorted(poor[0].pins))
    print(f"Corridor: median {np.median(d):.1e}, 95th percentile {np.percentile(d, 95):.1e} of the scene's size; "
          f"{len(flagged)} of {valid.sum()} points poorly placed (rays within 2 degrees)")  # fmt: skip
    assert np.array_equal(flagged, np.flatnonzero(valid & (sol.angle < 2.0)))
    assert len(flagged) > 0
    # the flagged points are the uncertain ones: their sigma is larger
    good = np.setdiff1d(np.flatnonzero(valid), flagged)
    assert np.median(sol.sigma[flagged]) > 3 * np.median(sol.sigma[good])
    assert np.median(d) <= 1e-2


# The linear triangulation's refusals.


def test_triangulate_invalid_points_are_zeros():
    rng = np.random.default_rng(3)
    cams, P, (view, point, targets) = ring_scene(rng, 6, 3, 0.0)
    keep = ~((point == 1) & (view > 0))  # point 1 seen once
    view, point, targets = view[keep], point[keep], targets[keep]
    X, valid = core.triangulate(cams, (view, point, targets), n_points=8)  # 6, 7 not seen at all
    assert valid.tolist() == [True, False, True, True, True, True, False, False]
    assert np.allclose(X[valid], P[valid[:6]], atol=1e-9)
    assert not X[~valid].any()
    # one centre: every ray from the same point of space fixes nothing
    same = [cams[0], cams[0].replace(rotation=cams[1].rotation)]
    X, valid = core.triangulate(same, (np.array([0, 1]), np.array([0, 0]), np.array([[600.0, 300.0], [700.0, 400.0]])))
    assert not valid[0]


def test_triangulate_behind_a_camera_is_invalid():
    """Two cameras looking the same way, the second beyond the point: their rays meet behind it."""
    rng = np.random.default_rng(4)
    cams, _, _ = ring_scene(rng, 5, 3, 0.0)
    a = cams[0]
    R = a.rotation_matrix
    depth = float(a.to_camera(np.zeros((1, 3)))[0, 2])
    b = a.replace(position=tuple(np.asarray(a.position) + 2.0 * depth * R[2] + 1.0 * R[0]))
    T = np.array([a.project(np.zeros((1, 3)))[0], b.project(np.zeros((1, 3)))[0]])
    X, valid = core.triangulate([a, b], (np.array([0, 1]), np.array([0, 0]), T))
    assert not valid[0] and not X.any()
    c = a.replace(position=tuple(np.asarray(a.position) + 1.0 * R[0]))  # beside the first: in front of both
    T = np.array([a.project(np.zeros((1, 3)))[0], c.project(np.zeros((1, 3)))[0]])
    X, valid = core.triangulate([a, c], (np.array([0, 1]), np.array([0, 0]), T))
    assert valid[0] and np.allclose(X[0], 0.0, atol=1e-9)
