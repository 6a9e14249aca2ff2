"""core.vanishing: vanishing points, focal length, principal point and rotation from direction pins."""

import math

import numpy as np
import pytest
from lines_scenes import (
    AXES,
    PHOTO_DIRS,
    PHOTO_POINTS,
    PHOTO_SEGMENTS_3D,
    axis_segments,
    camera_at,
    project_segments,
)

from core import quaternion, vanishing
from core.diagnostics import DIRECTION_SIGN_AMBIGUOUS, PARALLEL_LINES


def _homogeneous_vp(camera, d):
    """The true vanishing point K R d, homogeneous."""
    f, (cx, cy), a = camera.focal, camera.principal_point, camera.aspect
    K = np.array([[f, 0, cx], [0, a * f, cy], [0, 0, 1.0]])
    v = K @ camera.rotation_matrix @ d
    return v / np.linalg.norm(v)


def _same_point(u, v):
    return min(np.linalg.norm(u - v), np.linalg.norm(u + v))


def _half_turn(axis):
    return 2.0 * np.outer(axis, axis) - np.eye(3)


def test_vanishing_point_least_squares_over_many_segments(rng):
    cam = camera_at((7.0, -6.0, 3.0))
    dirs, segs = axis_segments(rng, 8)
    px = project_segments(cam, segs)
    for a in range(3):
        rows = np.flatnonzero(dirs[:, a] == 1.0)
        v, parallel = vanishing.vanishing_point(px[rows])
        assert not parallel
        assert _same_point(v, _homogeneous_vp(cam, AXES[a])) < 1e-9
        # noise of 0.3 px on segments 50-200 px long: the direction stays within 3 degrees
        noisy = px[rows] + rng.normal(scale=0.3, size=px[rows].shape)
        vn, _ = vanishing.vanishing_point(noisy)
        ray = np.linalg.solve([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]], vn)
        cos = abs(ray @ cam.rotation_matrix[:, a]) / np.linalg.norm(ray)
        assert math.degrees(math.acos(min(cos, 1.0))) < 3.0


@pytest.mark.parametrize("weighted", [False, True])
def test_few_segments_on_python_floats_match_the_batched_sums(rng, weighted, monkeypatch):
    # Up to FEW_SEGMENTS segments the groups' normal equations are summed on Python floats; above,
    # batched in numpy. The same vanishing points either way (to round-off), noisy, weighted, and with
    # a group parallel in the image (a level camera's verticals).
    level = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))
    cases = [(PHOTO_DIRS, project_segments(level, PHOTO_SEGMENTS_3D) + rng.normal(scale=0.2, size=(6, 2, 2)))]
    dirs, segs = axis_segments(rng, 3)
    cases.append((dirs, project_segments(camera_at((7.0, -6.0, 3.0)), segs) + rng.normal(scale=0.3, size=(9, 2, 2))))
    for dirs, px in cases:
        w = rng.uniform(0.5, 2.0, len(px)) if weighted else None
        assert len(px) <= vanishing.FEW_SEGMENTS
        few, warned = vanishing.vanishing_points(dirs, px, w)
        monkeypatch.setattr(vanishing, "FEW_SEGMENTS", 0)
        batched, warned_batched = vanishing.vanishing_points(dirs, px, w)
        monkeypatch.undo()
        assert len(few) == len(batched) == 3
        assert [x.code for x in warned] == [x.code for x in warned_batched]
        for a, b in zip(few, batched, strict=True):
            assert a.parallel == b.parallel and a.weight == pytest.approx(b.weight, rel=1e-15)
            assert np.array_equal(a.rows, b.rows) and np.array_equal(a.direction, b.direction)
            assert _same_point(a.point, b.point) < 1e-12
    assert any(v.parallel for v in vanishing.vanishing_points(*cases[0])[0])


def test_one_segment_or_one_line_fixes_no_vanishing_point():
    seg = np.array([[[0.0, 0.0], [10.0, 5.0]]])
    assert vanishing.vanishing_point(seg) is None
    on_one_line = np.array([[[0.0, 0.0], [10.0, 5.0]], [[20.0, 10.0], [40.0, 20.0]]])
    assert vanishing.vanishing_point(on_one_line) is None


def test_parallel_segments_give_a_point_at_infinity_and_a_warning():
    # A level camera: the verticals (Z) are parallel in the image.
    cam = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    v, parallel = vanishing.vanishing_point(px[4:6])
    assert parallel and v[2] == 0.0 and abs(v[0]) < 1e-9 and abs(abs(v[1]) - 1.0) < 1e-9  # straight down the image
    vps, warnings = vanishing.vanishing_points(PHOTO_DIRS, px)
    assert [w.code for w in warnings] == [PARALLEL_LINES] and warnings[0].pins == (4, 5)
    # X and Y still meet in the image: the focal length from them (the fSpy case), and the rotation.
    f = vanishing.focal_from_vanishing_points(vps, cam.principal_point)
    assert f == pytest.approx(cam.focal, rel=1e-9)
    start = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point, points=PHOTO_POINTS,
                                            targets=cam.project(PHOTO_POINTS))  # fmt: skip
    assert np.allclose(start.rotation, cam.rotation_matrix, atol=1e-9)
    assert np.allclose(start.position, cam.position, atol=1e-7)


def test_two_vanishing_points_the_fspy_closed_form(rng):
    """Two orthogonal directions, principal point known: f^2 = -(v1 - c) . (v2 - c) (notes,
    "Estimating Scale Factor using Vanishing Points"), computed here by hand from the two
    intersections, against vanishing.py's least squares; and the rotation."""
    for _ in range(10):
        eye = rng.uniform(-1, 1, 3) * (8.0, 8.0, 2.0)
        eye[2] = abs(eye[2]) + 1.0
        eye[:2] += np.sign(eye[:2]) * 4.0
        cam = camera_at(eye, focal=rng.uniform(500, 3000))
        dirs, segs = axis_segments(rng, 2, axes=(0, 1), box=1.0)
        px = project_segments(cam, segs)
        # by hand: intersect the two lines of each direction
        vps_hand = []
        for a in range(2):
            l1, l2 = (np.cross([*s[0], 1.0], [*s[1], 1.0]) for s in px[2 * a : 2 * a + 2])
            p = np.cross(l1, l2)
            vps_hand.append(p[:2] / p[2])
        c = np.array(cam.principal_point)
        f_hand = math.sqrt(-(vps_hand[0] - c) @ (vps_hand[1] - c))
        vps, warnings = vanishing.vanishing_points(dirs, px)
        assert not warnings
        f = vanishing.focal_from_vanishing_points(vps, cam.principal_point)
        assert f == pytest.approx(f_hand, rel=1e-9) and f == pytest.approx(cam.focal, rel=1e-8)
        candidates = vanishing.candidate_rotations(vps, f, cam.principal_point)
        assert len(candidates) == 4
        angles = sorted(quaternion.angle_between(cam.rotation, quaternion.from_matrix(R)) for R in candidates)
        assert angles[0] < 1e-7 and all(abs(a - math.pi) < 1e-6 for a in angles[1:])  # the others: half turns


def test_three_directions_give_the_principal_point_the_orthocentre(rng):
    for _ in range(10):
        eye = np.array([rng.uniform(5, 9), rng.uniform(-9, -5), rng.uniform(2, 6)])
        cam = camera_at(eye, focal=rng.uniform(600, 2000))
        cam = cam.replace(principal_point=(cam.principal_point[0] + rng.uniform(-40, 40), 350.0))
        dirs, segs = axis_segments(rng, 3, box=1.5)
        px = project_segments(cam, segs)
        vps, _ = vanishing.vanishing_points(dirs, px)
        f, pp = vanishing.focal_and_centre(vps)
        assert f == pytest.approx(cam.focal, rel=1e-7)
        assert np.allclose(pp, cam.principal_point, atol=1e-5)
        corners = [v.point[:2] / v.point[2] for v in vps]
        assert np.allclose(vanishing.orthocentre(*corners), cam.principal_point, atol=1e-5)
        start = vanishing.start_from_directions(dirs, px, (0.0, 0.0), solve_principal_point=True,
                                                start=cam.replace(principal_point=(0.0, 0.0)))  # fmt: skip
        assert start.focal == pytest.approx(cam.focal, rel=1e-7)
        assert np.allclose(start.rotation, cam.rotation_matrix, atol=1e-7)
        assert np.allclose(start.position, cam.position)  # nothing sees the position: the start's


def test_non_square_pixels(rng):
    cam = camera_at((7.0, -6.0, 3.0)).replace(aspect=1.2)
    dirs, segs = axis_segments(rng, 3)
    px = project_segments(cam, segs)
    vps, _ = vanishing.vanishing_points(dirs, px)
    f, pp = vanishing.focal_and_centre(vps, aspect=1.2)
    assert f == pytest.approx(cam.focal, rel=1e-8) and np.allclose(pp, cam.principal_point, atol=1e-6)
    assert vanishing.focal_from_vanishing_points(vps, cam.principal_point, 1.2) == pytest.approx(cam.focal, rel=1e-8)


def test_photo_only_workflow_the_upright_rule_rejects_the_half_turn_about_x():
    """Three directions x two segments, a point pin at the origin and one 2 m along X: the half
    turn about X through both fits the lines and keeps both points in front; only the upright
    rule tells it from the right camera."""
    cam = camera_at((6.0, -8.0, 3.0))
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    targets = cam.project(PHOTO_POINTS)
    # The premise: the half turn about X (with the centre turned too) sees the same.
    Hx = _half_turn(AXES[0])
    R_x, C_x = cam.rotation_matrix @ Hx, Hx @ np.array(cam.position)
    X = (PHOTO_POINTS - C_x) @ R_x.T
    assert np.all(X[:, 2] > 0)
    assert np.allclose(X[:, :2] / X[:, 2:] * cam.focal + cam.principal_point, targets)
    start = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point, points=PHOTO_POINTS,
                                            targets=targets)  # fmt: skip
    assert not start.warnings and start.candidates == 1
    assert start.focal == pytest.approx(cam.focal, rel=1e-9)
    assert np.allclose(start.rotation, cam.rotation_matrix, atol=1e-9)
    assert np.allclose(start.position, cam.position, atol=1e-7)


def test_upside_down_camera_is_chosen_when_the_points_say_so():
    """A camera rolled upside down (world up pointing down the image): the upright rule must not
    override the points, which only the true rotation keeps in front and on target."""
    cam = camera_at((6.0, -8.0, 3.0), up=(0.0, 0.0, -1.0))
    assert cam.rotation_matrix[1, 2] > 0  # world up points down the image
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 3.0, 0.0], [0.0, 0.0, 2.0]])
    start = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point, points=pts, targets=cam.project(pts))
    assert np.allclose(start.rotation, cam.rotation_matrix, atol=1e-9) and not start.warnings


def test_directions_alone_are_ambiguous_unless_the_start_tells():
    cam = camera_at((6.0, -8.0, 3.0))
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    # No points, no start: upright leaves two (a half turn about Z), so the warning.
    alone = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point)
    assert [w.code for w in alone.warnings] == [DIRECTION_SIGN_AMBIGUOUS] and alone.candidates == 2
    Hz = _half_turn(AXES[2])
    assert any(np.allclose(alone.rotation, R, atol=1e-9) for R in (cam.rotation_matrix, cam.rotation_matrix @ Hz))
    assert alone.rotation[1, 2] < 0  # upright
    # A start near the truth (20 degrees off) picks it, with no warning.
    near = cam.replace(rotation=quaternion.multiply(quaternion.exp_map((0.2, -0.2, 0.2)), cam.rotation))
    chosen = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point, start=near)
    assert not chosen.warnings and np.allclose(chosen.rotation, cam.rotation_matrix, atol=1e-9)
    assert np.allclose(chosen.position, near.position)  # the position cannot be seen: it stays


def test_points_in_front_decide_before_upright():
    """One point pin off the axes decides among all four."""
    cam = camera_at((6.0, -8.0, 3.0))
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 3.0, 2.0]])
    start = vanishing.start_from_directions(PHOTO_DIRS, px, cam.principal_point, points=pts, targets=cam.project(pts))
    assert not start.warnings and np.allclose(start.rotation, cam.rotation_matrix, atol=1e-9)


def test_no_focal_without_two_meeting_orthogonal_directions():
    cam = camera_at((8.0, -6.0, 0.5), target=(1.0, 1.5, 0.5))
    px = project_segments(cam, PHOTO_SEGMENTS_3D)
    only_x_and_z = [0, 1, 4, 5]  # Z parallel in the image: X alone meets
    with pytest.raises(ValueError, match="focal"):
        vanishing.start_from_directions(PHOTO_DIRS[only_x_and_z], px[only_x_and_z], cam.principal_point)
    # with the focal given, the rotation still follows
    start = vanishing.start_from_directions(PHOTO_DIRS[only_x_and_z], px[only_x_and_z], cam.principal_point,
                                            focal=cam.focal, start=cam)  # fmt: skip
    assert np.allclose(start.rotation, cam.rotation_matrix, atol=1e-9)
    with pytest.raises(ValueError, match="two directions"):
        vanishing.start_from_directions(PHOTO_DIRS[:2], px[:2], cam.principal_point, focal=cam.focal)
