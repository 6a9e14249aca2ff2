"""core.schedule: the active-interval weight (Sec. 5.2) and the linear target schedule (Sec. 6)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from core import schedule


def test_zero_outside_one_on_the_plateau():
    t = np.arange(0, 41)
    w = schedule.interval_weight(t, 10, 30, 5)
    assert np.all(w[t <= 10] == 0.0) and np.all(w[t >= 30] == 0.0)
    assert np.all(w[(t >= 15) & (t <= 25)] == 1.0)
    inside = (t > 10) & (t < 30)
    assert np.all((w[inside] > 0.0) & (w[inside] <= 1.0))


def test_ramps_are_monotone_and_mirror_each_other():
    t = np.linspace(10, 15, 501)
    up = schedule.interval_weight(t, 10, 30, 5)
    assert np.all(np.diff(up) > 0)
    down = schedule.interval_weight(40 - t, 10, 30, 5)
    assert np.allclose(up, down, atol=1e-15)
    assert schedule.interval_weight(12.5, 10, 30, 5) == pytest.approx(0.5)


def test_value_and_slope_are_continuous_at_every_edge():
    # The slope from finite differences on either side of each corner of the ramp agrees, and is 0.
    h = 1e-5
    for corner in (10.0, 15.0, 25.0, 30.0):
        left = (schedule.interval_weight(corner, 10, 30, 5) - schedule.interval_weight(corner - h, 10, 30, 5)) / h
        right = (schedule.interval_weight(corner + h, 10, 30, 5) - schedule.interval_weight(corner, 10, 30, 5)) / h
        assert abs(left) < 1e-6 and abs(right) < 1e-6, corner
    # Inside the ramp the slope is not zero (the test above would pass for a constant).
    mid = (schedule.interval_weight(12.5 + h, 10, 30, 5) - schedule.interval_weight(12.5 - h, 10, 30, 5)) / (2 * h)
    assert mid == pytest.approx(15 / 8 / 5, rel=1e-6)  # smootherstep's peak slope 15/8 over 5 frames


def test_short_interval_overlapping_ramps_stay_smooth():
    t = np.linspace(0, 6, 6001)
    w = schedule.interval_weight(t, 0, 6, 5)
    assert w.max() < 1.0 and w.max() == pytest.approx(schedule.interval_weight(3.0, 0, 6, 5))
    slope = np.diff(w) / np.diff(t)
    assert np.max(np.abs(np.diff(slope))) < 1e-2  # no kink where the ramps cross


def test_hard_interval_and_empty_interval():
    t = np.arange(0, 10)
    assert schedule.interval_weight(t, 3, 6, 0).tolist() == [0, 0, 0, 1, 1, 1, 1, 0, 0, 0]
    assert not np.any(schedule.interval_weight(t, 6, 3, 2))
    with pytest.raises(ValueError):
        schedule.interval_weight(t, 0, 5, -1)
    with pytest.raises(ValueError):
        schedule.interval_weight(t, 0, float("nan"), 1)


@given(st.floats(-1e3, 1e3), st.floats(0, 500), st.floats(0, 100), st.floats(-2e3, 2e3))
def test_weight_is_bounded(start, length, ramp, t):
    w = schedule.interval_weight(t, start, start + length, ramp)
    assert 0.0 <= w <= 1.0


def test_linear_schedule_is_the_papers_loop():
    h0 = np.array([[100.0, 200.0], [300.0, 50.0]])
    h1 = np.array([[160.0, 140.0], [330.0, 80.0]])
    fs, fe = 5, 25
    # The paper's loop: H_j = H_{j-1} + dH, dH = (H_fe - H_fs) / (fe - fs).
    dh = (h1 - h0) / (fe - fs)
    h = h0.copy()
    assert np.allclose(schedule.linear_targets(h0, h1, fs, fe, fs), h0)
    for j in range(fs + 1, fe + 1):
        h = h + dh
        assert np.allclose(schedule.linear_targets(h0, h1, fs, fe, j), h, atol=1e-12)
    assert np.allclose(schedule.linear_targets(h0, h1, fs, fe, fe), h1, atol=1e-12)
    with pytest.raises(ValueError):
        schedule.linear_targets(h0, h1, 4, 4, 4)
