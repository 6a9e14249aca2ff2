"""The add-on's conversions between Blender's camera and core's, without Blender: each formula
against a case worked by hand, and each conversion against its inverse."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from addon import module

import core
from core import quaternion


@pytest.fixture(scope="module")
def bridge():
    return module("bridge")


def render(x=1280, y=720, pct=100, ax=1.0, ay=1.0):
    return SimpleNamespace(resolution_x=x, resolution_y=y, resolution_percentage=pct, pixel_aspect_x=ax,
                           pixel_aspect_y=ay)  # fmt: skip


def camera_data(lens=50.0, sensor=(36.0, 24.0), fit="AUTO", shift=(0.0, 0.0), kind="PERSP", ortho_scale=6.0):
    return SimpleNamespace(lens=lens, sensor_width=sensor[0], sensor_height=sensor[1], sensor_fit=fit,
                           shift_x=shift[0], shift_y=shift[1], type=kind, ortho_scale=ortho_scale)  # fmt: skip


def test_intrinsics_worked_by_hand(bridge):
    intr = bridge.camera_data_to_intrinsics(render(1920, 1080, 50), camera_data(50.0, shift=(0.1, -0.2)))
    assert (intr.width, intr.height) == (960.0, 540.0)
    assert intr.focal == pytest.approx(50.0 / 36.0 * 960.0)
    assert intr.principal_point == pytest.approx((480.0 - 96.0, 270.0 - 192.0))
    # Portrait under AUTO fits the sensor width to the longer side, here the height.
    tall = bridge.camera_data_to_intrinsics(render(720, 1280), camera_data(35.0))
    assert tall.focal == pytest.approx(35.0 / 36.0 * 1280.0) and tall.viewfac == 1280.0
    # VERTICAL fit with non-square pixels: the height and the sensor height, fy = fx / ycor.
    v = bridge.camera_data_to_intrinsics(render(1280, 720, ax=1.0, ay=2.0), camera_data(35.0, fit="VERTICAL"))
    assert v.viewfac == 1440.0 and v.focal == pytest.approx(35.0 / 24.0 * 1440.0) and v.aspect == 0.5
    ortho = bridge.camera_data_to_intrinsics(render(), camera_data(kind="ORTHO", ortho_scale=8.0))
    assert ortho.orthographic and ortho.focal == 160.0


@pytest.mark.parametrize("fit", ["AUTO", "HORIZONTAL", "VERTICAL"])
@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_lens_and_shift_come_back(bridge, fit, kind):
    data = camera_data(42.0, fit=fit, shift=(0.07, -0.13), kind=kind, ortho_scale=5.5)
    intr = bridge.camera_data_to_intrinsics(render(1000, 700, ax=1.0, ay=1.3), data)
    expected = data.ortho_scale if kind == "ORTHO" else data.lens
    assert intr.focal_to_blender(intr.focal) == pytest.approx(expected, rel=1e-12)
    assert intr.principal_point_to_shift(intr.principal_point) == pytest.approx((0.07, -0.13), abs=1e-12)
    assert bridge.lens_path(data) == ("ortho_scale" if kind == "ORTHO" else "lens")


def test_frame_coordinates_and_pixels(bridge):
    intr = bridge.camera_data_to_intrinsics(render(), camera_data())
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [0.25, 0.75]])
    uv = bridge.frame_to_pixels(intr, xy)
    assert uv.tolist() == [[0.0, 720.0], [1280.0, 0.0], [320.0, 180.0]]  # y up from the bottom -> down from the top
    assert bridge.pixels_to_frame(intr, uv) == pytest.approx(xy)


def test_world_matrix_and_core_camera(bridge):
    intr = bridge.camera_data_to_intrinsics(render(), camera_data())
    # A Blender camera at the origin looks down its -Z with +Y up.
    cam = bridge.world_to_core(np.eye(4), intr)
    ahead, right, up = cam.project(np.array([[0.0, 0.0, -5.0], [1.0, 0.0, -5.0], [0.0, 1.0, -5.0]]))
    assert ahead == pytest.approx(intr.principal_point)
    assert right[0] > ahead[0] and right[1] == pytest.approx(ahead[1])
    assert up[1] < ahead[1]  # up in the world is up in the image: smaller v
    # Round trip with a scaled, rotated, far world matrix, in float64.
    rng = np.random.default_rng(3)
    q = quaternion.normalize(rng.normal(size=4))
    camera = core.Camera(intr.focal, intr.principal_point, q, (1e5, -2e5, 3e4))
    world = bridge.core_to_world(camera, scale=(2.0, 2.0, 2.0))
    back = bridge.world_to_core(world, intr)
    assert np.allclose(back.position, camera.position, rtol=0, atol=1e-9)
    assert quaternion.angle_between(back.rotation, camera.rotation) < 1e-12


def test_world_to_basis_undoes_parent_and_deltas(bridge):
    rng = np.random.default_rng(5)
    parent = np.eye(4)
    parent[:3, :3] = quaternion.to_matrix(quaternion.normalize(rng.normal(size=4))) * 1.5
    parent[:3, 3] = (3.0, -1.0, 2.0)
    drot = quaternion.to_matrix(quaternion.normalize(rng.normal(size=4)))
    rot = quaternion.to_matrix(quaternion.normalize(rng.normal(size=4)))
    dloc, loc = np.array([0.1, 0.2, -0.3]), np.array([1.0, 2.0, 3.0])
    basis = np.eye(4)
    basis[:3, :3] = drot @ rot
    basis[:3, 3] = loc + dloc
    location, rotation = bridge.world_to_basis(parent @ basis, parent, dloc, drot)
    assert location == pytest.approx(loc, abs=1e-12) and rotation == pytest.approx(rot, abs=1e-12)


def test_axis_angle_stays_continuous_past_half_a_turn(bridge):
    previous = (0.0, 0.0, 0.0, 1.0)
    for degrees in range(0, 721, 15):  # two whole turns about +Z
        a = math.radians(degrees)
        q = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
        angle, x, y, z = bridge.quaternion_to_axis_angle(q, previous)
        assert (x, y, z) == pytest.approx((0.0, 0.0, 1.0)) and angle == pytest.approx(a)
        assert np.allclose(bridge.axis_angle_to_matrix((angle, x, y, z)), quaternion.to_matrix(q))
        previous = (angle, x, y, z)
    assert bridge.quaternion_near((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, -1.0)) == (-0.0, -0.0, -0.0, -1.0)


def test_clip_of_the_render_size_maps_onto_itself_and_a_43_clip_keeps_its_width(bridge):
    co = np.array([[0.1, 0.2], [0.5, 0.5], [0.9, 0.7]])
    same = bridge.clip_to_frame(render(), camera_data(), (1280, 720), 1.0, co)
    assert same == pytest.approx(co)
    narrow = bridge.clip_to_frame(render(1280, 720), camera_data(), (960, 720), 1.0, co)
    assert narrow[:, 0] == pytest.approx(co[:, 0])  # the width is kept (horizontal fit)
    assert narrow[1] == pytest.approx((0.5, 0.5))
    assert abs(narrow[0, 1] - 0.5) > abs(co[0, 1] - 0.5)  # the top and bottom are lost
    assert bridge.clip_frame(10, 10) == 1
