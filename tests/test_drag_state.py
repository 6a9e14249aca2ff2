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


def test_spread_labels_never_overlap_and_keep_free_ones_in_place(ds):
    # Three lines added at the frame's centre share a midpoint: their labels stack.
    anchors = [(100.0, 100.0), (100.0, 100.0), (100.0, 100.0), (400.0, 50.0)]
    sizes = [(60.0, 12.0)] * 4
    placed = ds.spread_labels(anchors, sizes)
    assert placed[0] == (100.0, 100.0) and placed[3] == (400.0, 50.0)
    boxes = [(x, y, x + w, y + h) for (x, y), (w, h) in zip(placed, sizes, strict=True)]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    assert all(abs(y - 100.0) <= 2 * 14.0 for _x, y in placed[:3])  # near their line


def test_magnified_rect_scales_the_frame_about_the_cursor(ds):
    rect = ds.FrameRect(100, 80, 740, 440)
    inside = ds.magnified_rect(rect, (300.0, 200.0), 176.0, 4.0)
    # the cursor's frame point is at the buffer's centre, and the frame is 4 times as large
    assert inside.to_region(*rect.to_frame(300.0, 200.0)) == pytest.approx((88.0, 88.0))
    assert inside.right - inside.left == pytest.approx(4 * (rect.right - rect.left))
    assert inside.to_region(*rect.to_frame(310.0, 195.0)) == pytest.approx((88.0 + 40.0, 88.0 - 20.0))


def test_loupe_zoom_puts_the_cursor_at_the_centre_and_its_edge_at_the_buffers(ds):
    rect = ds.FrameRect(100, 80, 740, 440)
    m = ds.loupe_zoom(rect, (300.0, 200.0), 176.0, 4.0)

    def ndc(region_xy):  # the frame's -1..1 (the camera projection's) through the matrix
        fx, fy = rect.to_frame(*region_xy)
        x, y = 2 * fx - 1, 2 * fy - 1
        return (m[0][0] * x + m[0][3], m[1][1] * y + m[1][3])

    assert ndc((300.0, 200.0)) == pytest.approx((0.0, 0.0))
    assert ndc((300.0 + 22.0, 200.0 - 22.0)) == pytest.approx((1.0, -1.0))  # 176 / 4 / 2 px away: the edge


def test_zoom_factor_is_blenders_and_zoom_for_inverts_it(ds):
    assert ds.zoom_factor(0.0) == pytest.approx(0.5)  # (sqrt 2)^2 / 4
    for z in (-30.0, 0.0, 29.1, 70.4, 600.0):
        assert ds.zoom_for(ds.zoom_factor(z)) == pytest.approx(z)


def test_centring_offset_brings_the_point_to_the_centre(ds):
    rect, size, zoom = ds.FrameRect(100, 80, 740, 440), (1000, 600), 40.0
    point = rect.to_region(0.8, 0.3)
    offset = ds.centring_offset(point, (0.01, -0.02), zoom, size)
    moved = ds.shifted_frame(rect, (0.01, -0.02), offset, zoom, size)
    assert moved.to_region(0.8, 0.3) == pytest.approx((500.0, 300.0))
    assert moved.right - moved.left == pytest.approx(rect.right - rect.left)  # panned, not zoomed
