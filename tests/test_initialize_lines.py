"""core.initialize with line pins: edge pins in the DLT (l^T P X = 0), direction pins in closed form."""

import numpy as np
import pytest
from lines_scenes import (
    PHOTO_DIRS,
    PHOTO_POINTS,
    PHOTO_SEGMENTS_3D,
    axis_segments,
    camera_at,
    project_segments,
    random_edges,
)

import core
from core.diagnostics import PARALLEL_LINES
from core.initialize import initialize_lines
from synthetic import pose_errors as errors
from synthetic import random_scene


@pytest.mark.parametrize("k", [6, 10, 40])
def test_edge_pins_alone_give_the_camera(rng, k):
    for _ in range(10):
        _, truth = random_scene(rng, 1)
        ends, lines = random_edges(rng, k)
        cam = core.initialize(np.zeros((0, 3)), np.zeros((0, 2)), truth.principal_point, edges=(ends, lines(truth)))
        assert max(errors(cam, truth)) < 1e-6


@pytest.mark.parametrize("m, k", [(3, 3), (5, 1), (1, 5), (20, 20)])
def test_point_and_edge_pins_together(rng, m, k):
    """11 equations or more, from both kinds (2 per point, 2 per edge)."""
    for _ in range(10):
        points, truth = random_scene(rng, m)
        ends, lines = random_edges(rng, k)
        cam = core.initialize(points, truth.project(points), truth.principal_point, edges=(ends, lines(truth)))
        assert max(errors(cam, truth)) < 1e-6


def test_edge_rows_are_the_line_equation(rng):
    """The DLT's camera puts every edge endpoint on its image line (the residual is the distance)."""
    points, truth = random_scene(rng, 2)
    ends, lines = random_edges(rng, 5)
    cam = core.initialize(points, truth.project(points), truth.principal_point, edges=(ends, lines(truth)))
    assert np.abs(core.lines.edge_distances(cam, ends, lines(truth))).max() < 1e-6


def test_too_few_equations_or_a_plane_fix_no_camera(rng):
    points, truth = random_scene(rng, 2)
    ends, lines = random_edges(rng, 3)  # 4 + 6 = 10 equations
    with pytest.raises(ValueError, match="11 equations"):
        core.initialize(points, truth.project(points), truth.principal_point, edges=(ends, lines(truth)))
    ends, lines = random_edges(rng, 8)
    ends[..., 2] = 0.0  # all on the floor
    with pytest.raises(ValueError, match="one plane"):
        core.initialize(np.zeros((0, 3)), np.zeros((0, 2)), truth.principal_point, edges=(ends, lines(truth)))


def test_noisy_edges_start_near(rng):
    for _ in range(10):
        points, truth = random_scene(rng, 1)
        ends, lines = random_edges(rng, 30)
        noisy = lines(truth) + rng.normal(scale=0.5, size=(30, 2, 2))
        cam = core.initialize(np.zeros((0, 3)), np.zeros((0, 2)), truth.principal_point, edges=(ends, noisy))
        f, d, angle = errors(cam, truth)
        assert f < 0.2 and d < 0.2 and angle < 0.15  # radians: a start, for the refinement


def test_photo_only_workflow_from_nothing():
    truth = camera_at((6.0, -8.0, 3.0))
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    cam = core.initialize(PHOTO_POINTS, truth.project(PHOTO_POINTS), truth.principal_point,
                          directions=(PHOTO_DIRS, segs))  # fmt: skip
    assert max(errors(cam, truth)) < 1e-9
    # the principal point from the three directions (the orthocentre) when not given
    cam, warnings = initialize_lines(PHOTO_POINTS, truth.project(PHOTO_POINTS), None, directions=(PHOTO_DIRS, segs))
    assert not warnings and np.allclose(cam.principal_point, truth.principal_point, atol=1e-6)
    assert max(errors(cam, truth)) < 1e-8


def test_directions_and_edges_without_points(rng):
    truth = camera_at((7.0, -5.0, 4.0))
    dirs, segs3 = axis_segments(rng, 3)
    ends, lines = random_edges(rng, 3)  # too few for the DLT: the position from them, the rest from directions
    cam, warnings = initialize_lines(None, None, truth.principal_point, edges=(ends, lines(truth)),
                                     directions=(dirs, project_segments(truth, segs3)))  # fmt: skip
    assert max(errors(cam, truth)) < 1e-8 and not warnings


def test_directions_parallel_in_the_image_are_reported(rng):
    truth = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))  # level: the verticals are parallel
    segs = project_segments(truth, PHOTO_SEGMENTS_3D)
    cam, warnings = initialize_lines(PHOTO_POINTS, truth.project(PHOTO_POINTS), truth.principal_point,
                                     directions=(PHOTO_DIRS, segs))  # fmt: skip
    assert [w.code for w in warnings] == [PARALLEL_LINES]
    assert max(errors(cam, truth)) < 1e-8


def test_bad_line_arguments_are_refused():
    with pytest.raises(ValueError, match="edges"):
        core.initialize(np.zeros((0, 3)), np.zeros((0, 2)), (0, 0), edges=np.zeros((3, 2, 3)))
    with pytest.raises(ValueError, match="directions"):
        core.initialize(np.zeros((0, 3)), np.zeros((0, 2)), (0, 0), directions=(np.zeros((2, 3)), np.zeros((3, 2, 2))))


def test_planar_points_with_planar_edges_start_from_the_points(rng):
    """Everything on one facade: no DLT, but the points' homography start, scored with the edges."""
    points, truth = random_scene(rng, 6)
    points[:, 2] = 0.0
    ends, lines = random_edges(rng, 8)
    ends[..., 2] = 0.0
    cam = core.initialize(points, truth.project(points), truth.principal_point, edges=(ends, lines(truth)))
    assert max(errors(cam, truth)) < 1e-6
