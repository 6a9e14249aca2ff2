"""The clip's tracking camera in agreement with a Blender camera, in the clip's pixels, and the
clip's size in render pixels: each worked by hand (no Blender)."""

from types import SimpleNamespace

import pytest
from addon import module


@pytest.fixture(scope="module")
def bridge():
    return module("bridge")


def render(x=1280, y=720):
    return SimpleNamespace(resolution_x=x, resolution_y=y, resolution_percentage=100, pixel_aspect_x=1.0,
                           pixel_aspect_y=1.0)  # fmt: skip


def camera_data(lens=50.0, fit="AUTO", shift=(0.0, 0.0)):
    return SimpleNamespace(lens=lens, sensor_width=36.0, sensor_height=24.0, sensor_fit=fit, shift_x=shift[0],
                           shift_y=shift[1], type="PERSP", ortho_scale=6.0)  # fmt: skip


def test_clip_camera_worked_by_hand(bridge):
    intr = bridge.clip_intrinsics(camera_data(50.0, shift=(0.1, -0.2)), (1920, 1080))
    values = bridge.intrinsics_to_clip_camera(intr)
    focal, (px, py) = values["focal_length_pixels"], values["principal_point_pixels"]
    assert focal == pytest.approx(50.0 / 36.0 * 1920.0)
    assert focal * values["sensor_width"] / 1920.0 == pytest.approx(50.0)  # the clip's focal length in mm
    # Blender counts the principal point from the bottom-left; its shift is (W/2 - px) / W, (H/2 - py) / W
    # (BKE_tracking_camera_shift_get): 0.1 and -0.2 back.
    assert (px, py) == pytest.approx((960.0 - 192.0, 540.0 + 384.0))
    assert ((960.0 - px) / 1920.0, (540.0 - py) / 1920.0) == pytest.approx((0.1, -0.2))


def test_a_portrait_clip_fits_its_height(bridge):
    values = bridge.intrinsics_to_clip_camera(bridge.clip_intrinsics(camera_data(35.0), (1080, 1920)))
    assert values["focal_length_pixels"] == pytest.approx(35.0 / 36.0 * 1920.0)
    assert values["principal_point_pixels"] == pytest.approx((540.0, 960.0))
    assert values["focal_length_pixels"] * values["sensor_width"] / 1080.0 == pytest.approx(35.0)
    # Horizontal fit on the same clip: the sensor across the width.
    values = bridge.intrinsics_to_clip_camera(bridge.clip_intrinsics(camera_data(35.0, "HORIZONTAL"), (1080, 1920)))
    assert values["focal_length_pixels"] == pytest.approx(35.0 / 36.0 * 1080.0)


@pytest.mark.parametrize(
    "clip_size, expected",
    [((640, 360), (1280.0, 720.0)), ((96, 72), (128.0, 96.0)), ((2560, 1440), (1280.0, 720.0))],
    ids=["half size", "4:3 clip on a 16:9 render", "twice the size"],
)
def test_clip_size_in_render_pixels(bridge, clip_size, expected):
    r = render(*((128, 72) if clip_size == (96, 72) else (1280, 720)))
    assert bridge.clip_size_in_render(r, camera_data(), clip_size) == pytest.approx(expected)
    # The same for any lens: it scales both frames alike.
    assert bridge.clip_size_in_render(r, camera_data(12.0), clip_size) == pytest.approx(expected)

def test_an_anamorphic_clip_in_render_pixels(bridge):
    """An anamorphic clip (pixel aspect 2) of a 4:3 picture is that picture's size in square render
    pixels: its rows count half a square row (Blender's tracker divides them by the pixel aspect)."""
    anamorphic = bridge.clip_size_in_render(render(128, 72), camera_data(), (48, 72), 2.0)
    assert anamorphic == pytest.approx((128.0, 96.0))
