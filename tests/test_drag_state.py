"""The drag's pure parts, without Blender: region pixels <-> frame coordinates, picking, the motion
that follows the mouse, the modal state machine and the error colours."""

import math

import pytest
from addon import module


@pytest.fixture(scope="module")
def ds():
    return module("drag_state")


def test_frame_rect_maps_both_ways(ds):
    rect = ds.FrameRect.from_corners([(700, 500), (700, 80), (100, 80), (100, 500)])
    assert rect == ds.FrameRect(100, 80, 700, 500) and rect.valid
    assert rect.to_frame(100, 80) == (0.0, 0.0) and rect.to_frame(700, 500) == (1.0, 1.0)
    for fx, fy in [(0.25, 0.75), (-0.1, 1.2), (0.5, 0.5)]:
        assert rect.to_frame(*rect.to_region(fx, fy)) == pytest.approx((fx, fy))
    assert not ds.FrameRect(5, 5, 5, 9).valid


def test_pick_takes_the_nearest_dot_or_ring_within_the_radius(ds):
    dots = [(100, 100), (200, 200), None]
    rings = [(110, 100), (300, 300), (150, 150)]
    assert ds.pick((103, 100), dots, rings) == 0
    assert ds.pick((298, 303), dots, rings) == 1  # by its ring
    assert ds.pick((151, 149), dots, rings) == 2  # a pin whose point is off screen
    assert ds.pick((400, 400), dots, rings) is None
    assert ds.pick((100 + ds.PICK_RADIUS + 0.5, 120), dots, rings) is None


def test_drag_follows_the_mouse_without_jumping(ds):
    rect = ds.FrameRect(0, 0, 800, 400)
    d = ds.Drag(start_target=(0.5, 0.5), anchor_mouse=(405, 198), rect=rect)
    assert d.target((405, 198), False) == pytest.approx((0.5, 0.5))  # grabbing does not move it
    assert d.target((485, 238), False) == pytest.approx((0.6, 0.6))
    # Shift: a tenth of the motion from where it is, with no jump on pressing or releasing.
    assert d.target((485, 238), True) == pytest.approx((0.6, 0.6))
    assert d.target((565, 278), True) == pytest.approx((0.61, 0.61))
    assert d.target((565, 278), False) == pytest.approx((0.61, 0.61))
    assert d.target((645, 278), False) == pytest.approx((0.71, 0.61))


@pytest.mark.parametrize(
    "event, action",
    [
        (("MOUSEMOVE", "NOTHING"), "UPDATE"),
        (("LEFT_SHIFT", "PRESS"), "UPDATE"),
        (("RIGHT_SHIFT", "RELEASE"), "UPDATE"),
        (("LEFTMOUSE", "RELEASE"), "CONFIRM"),
        (("RET", "PRESS"), "CONFIRM"),
        (("NUMPAD_ENTER", "PRESS"), "CONFIRM"),
        (("ESC", "PRESS"), "CANCEL"),
        (("RIGHTMOUSE", "PRESS"), "CANCEL"),
        (("WHEELUPMOUSE", "PRESS"), "IGNORE"),
        (("A", "PRESS"), "IGNORE"),
        (("RET", "RELEASE"), "IGNORE"),
    ],
)
def test_state_machine(ds, event, action):
    assert ds.step(*event) == action


def test_error_colours(ds):
    assert ds.error_colour(0.0)[:3] == pytest.approx((0.1, 1.0, 0.15))
    assert ds.error_colour(50.0)[:3] == pytest.approx((1.0, 0.1, 0.15))
    assert ds.error_colour(math.inf)[0] == 1.0
