"""core.lines: edge and direction residuals and their Jacobians, every column against finite differences."""

import numpy as np
import pytest
from lines_scenes import axis_segments, camera_at, project_segments, random_edges

import core
from core import lines, quaternion
from core.distortion import Distortion

STEP = {0: 1e-3, 1: 1e-6, 2: 1e-6, 3: 1e-6, 4: 1e-7, 5: 1e-7, 6: 1e-7, 7: 1e-4, 8: 1e-4}


def moved(camera, column, h):
    """The camera with parameter `column` (core.residuals' layout) changed by h."""
    if column == 0:
        return camera.replace(focal=camera.focal + h)
    if column <= 3:
        C = np.array(camera.position)
        C[column - 1] += h
        return camera.replace(position=C)
    if column <= 6:
        w = np.zeros(3)
        w[column - 4] = h
        return camera.replace(rotation=quaternion.multiply(quaternion.exp_map(w), camera.rotation))
    if column <= 8:
        pp = np.array(camera.principal_point)
        pp[column - 7] += h
        return camera.replace(principal_point=pp)
    k = np.array(camera.distortion.coefficients)
    k[column - 9] += h
    return camera.replace(
        distortion=camera.distortion.with_values({camera.distortion.names[column - 9]: k[column - 9]})
    )


def check_columns(fun, camera, n_params, zero=()):
    r, J = fun(camera)
    assert J.shape == r.shape + (n_params,)
    for c in range(n_params):
        h = STEP.get(c, 1e-6)
        fd = (fun(moved(camera, c, h))[0] - fun(moved(camera, c, -h))[0]) / (2 * h)
        scale = max(np.abs(fd).max(), 1.0)
        assert np.abs(J[..., c] - fd).max() < 1e-5 * scale, f"column {c}"
        if c in zero:
            assert not J[..., c].any()


@pytest.mark.parametrize("aspect", [1.0, 1.3])
def test_edge_jacobian_against_finite_differences(rng, aspect):
    cam = camera_at((7.0, -5.0, 3.0), focal=900.0).replace(aspect=aspect, principal_point=(610.0, 380.0))
    ends, image = random_edges(rng, 6)
    observed = image(cam) + rng.normal(scale=3.0, size=(6, 2, 2))
    off = cam.replace(focal=950.0, position=(7.2, -5.1, 2.9))
    check_columns(lambda c: lines.edge_residuals(c, ends, observed), off, 9)


def test_edge_jacobian_through_a_lens(rng):
    lens = Distortion("POLYNOMIAL", (-0.08, 0.02, 0.0))
    cam = camera_at((7.0, -5.0, 3.0), focal=900.0).replace(distortion=lens)
    ends, image = random_edges(rng, 6)
    observed = image(cam) + rng.normal(scale=3.0, size=(6, 2, 2))
    check_columns(lambda c: lines.edge_residuals(c, ends, observed), cam, 12)


@pytest.mark.parametrize("aspect", [1.0, 1.3])
def test_direction_jacobian_against_finite_differences(rng, aspect):
    cam = camera_at((7.0, -5.0, 3.0), focal=900.0).replace(aspect=aspect, principal_point=(610.0, 380.0))
    dirs, segs = axis_segments(rng, 3)
    observed = project_segments(cam, segs) + rng.normal(scale=3.0, size=(9, 2, 2))
    off = cam.replace(focal=950.0)
    check_columns(lambda c: lines.direction_residuals(c, dirs, observed), off, 9, zero=(1, 2, 3))


def test_direction_jacobian_at_infinity(rng):
    """A level camera: the verticals' vanishing point is at infinity; the residual and its Jacobian stay finite."""
    cam = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))
    assert abs(cam.rotation_matrix[2] @ (0, 0, 1)) < 1e-12
    dirs = np.repeat(np.eye(3)[2:], 3, axis=0)
    segs = np.array([[[x, y, 0.0], [x, y, 2.0]] for x, y in ((0, 0), (2, 0), (2, 3))])
    observed = project_segments(cam, segs)
    r, J = lines.direction_residuals(cam, dirs, observed)
    assert np.abs(r).max() < 1e-9 and np.isfinite(J).all()
    check_columns(lambda c: lines.direction_residuals(c, dirs, observed + 2.0), cam, 9, zero=(1, 2, 3))


def test_direction_residuals_through_a_lens_undistort_the_segments(rng):
    lens = Distortion("DIVISION", (0.05, 0.0))
    cam = camera_at((7.0, -5.0, 3.0), focal=900.0).replace(distortion=lens)
    dirs, segs = axis_segments(rng, 3)
    observed = project_segments(cam, segs)  # distorted pixels
    r, J = lines.direction_residuals(cam, dirs, observed)
    assert np.abs(r).max() < 1e-6  # the undistorted segments point exactly at the vanishing points
    assert J.shape == (9, 2, 11) and not J[..., 9:].any() and not J[..., 1:4].any()
    assert np.abs(lines.direction_residuals(cam.replace(distortion=None), dirs, observed)[0]).max() > 0.1


def test_residuals_are_signed_pixel_distances():
    cam = core.Camera(1000.0, (500.0, 400.0))
    ends = np.array([[[0.0, 0.0, 10.0], [1.0, 0.0, 10.0]]])  # projects to (500, 400)-(600, 400)
    r, _ = lines.edge_residuals(cam, ends, np.array([[[0.0, 403.0], [50.0, 403.0]]]))
    assert np.allclose(np.abs(r), 3.0)
    seg = np.array([[[500.0, 380.0], [520.0, 420.0]]])  # along X the line is horizontal through (510, 400)
    r, _ = lines.direction_residuals(cam, np.array([[1.0, 0.0, 0.0]]), seg)
    assert np.allclose(np.abs(r), 20.0) and r[0, 0] == pytest.approx(-r[0, 1])
