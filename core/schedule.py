"""Schedules over frames for animating the camera: active-interval row weights and the linear
target schedule of the paper's camera-control loop. Plain numpy, vectorised over frames."""

from __future__ import annotations

import numpy as np


def smootherstep(x):
    """6x^5 - 15x^4 + 10x^3 on [0, 1], 0 below and 1 above: value, slope and curvature continuous."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    # (clipped again: near x = 1 the polynomial rounds to a few ulps above 1)
    return np.minimum(x * x * x * (x * (6.0 * x - 15.0) + 10.0), 1.0)


def interval_weight(frame, start, end, ramp):
    """Row weight of a control point active on [start, end] (Sec. 5.2, the smooth w_i(t)).

    ramp > 0: zero for frame <= start or frame >= end, rising over the first `ramp` frames and
    falling over the last `ramp` with smootherstep, 1 in between; the two ramps multiply, so an
    interval shorter than two ramps peaks below 1 and stays smooth. ramp == 0: a hard interval,
    1 on [start, end] and 0 outside (the active set A(t) alone). Returns an array shaped like frame.
    """
    t = np.asarray(frame, dtype=float)
    start, end, ramp = float(start), float(end), float(ramp)
    if not (np.isfinite(start) and np.isfinite(end) and np.isfinite(ramp)) or ramp < 0.0:
        raise ValueError(f"interval needs finite start, end and a ramp >= 0, got {start}, {end}, {ramp}")
    if end < start:
        return np.zeros(t.shape)
    if ramp == 0.0:
        # Sec. 5.2: A(t) = {p_i | t in [s_i, e_i]}
        return ((t >= start) & (t <= end)).astype(float)
    with np.errstate(over="ignore"):  # a ramp of a few ulps: the quotient saturates the clip
        # Sec. 5.2: w_i(t) >= 0 smooth, w_i(t) = 0 for t <= s_i or t >= e_i
        return smootherstep((t - start) / ramp) * smootherstep((end - t) / ramp)


def linear_targets(start_targets, end_targets, frame_start, frame_end, frame):
    """The targets at `frame` on the paper's schedule from frame_start to frame_end (Sec. 6)."""
    h0 = np.asarray(start_targets, dtype=float)
    h1 = np.asarray(end_targets, dtype=float)
    span = float(frame_end) - float(frame_start)
    if not span > 0.0:
        raise ValueError(f"the schedule needs frame_end > frame_start, got {frame_start}..{frame_end}")
    # Sec. 6: dH = (H_fe - H_fs) / (fe - fs), H_j = H_{j-1} + dH
    return h0 + (float(frame) - float(frame_start)) / span * (h1 - h0)


def interval_weights(frame, start, end, ramp):
    """interval_weight for many control points at one frame: start, end and ramp are (n,) arrays
    (Sec. 5.2, the smooth w_i(t)); returns (n,)."""
    t = float(frame)
    start, end, ramp = (np.asarray(a, dtype=float) for a in (start, end, ramp))
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(end)) and np.all(np.isfinite(ramp))) or np.any(ramp < 0):
        raise ValueError("intervals need finite starts, ends and ramps >= 0")
    hard = ((t >= start) & (t <= end)).astype(float)  # Sec. 5.2: A(t) = {p_i | t in [s_i, e_i]}
    soft = ramp > 0.0
    out = np.where(soft, 0.0, hard)
    if np.any(soft):
        r = ramp[soft]
        with np.errstate(over="ignore", divide="ignore"):
            # Sec. 5.2: w_i(t) >= 0 smooth, w_i(t) = 0 for t <= s_i or t >= e_i
            out[soft] = smootherstep((t - start[soft]) / r) * smootherstep((end[soft] - t) / r)
    out[end < start] = 0.0
    return out
