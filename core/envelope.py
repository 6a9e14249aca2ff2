"""The sane envelope of a solved camera: a least-squares optimum can be degenerate (a camera run
off to 1e10 to meet a target typed as 1e9, a lens of 4.6e9 mm, an orthographic view that shrinks
every pin onto the frame centre) and still look converged. A result outside the envelope is a
failure, reported with a stable code and the pins that disagree most."""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera
from .diagnostics import Warning
from .problem import Problem

CAMERA_TOO_FAR = "camera_too_far"
FOCAL_OUT_OF_RANGE = "focal_out_of_range"
PINS_COLLAPSED = "pins_collapsed"
NOT_FINITE = "not_finite"
CAMERA_ON_PIN = "camera_on_pin"
CODES = (CAMERA_TOO_FAR, FOCAL_OUT_OF_RANGE, PINS_COLLAPSED, NOT_FINITE, CAMERA_ON_PIN)

FAR = 1e3  # camera distance / the pins' extent beyond which the pins cannot place the camera
LONG_LENS = 1e4  # focal / the targets' spread beyond which no distance within FAR means it
WIDE_LENS = 1e-2  # focal / the targets' spread below which the pins would span nearly 180 degrees
COLLAPSED = 0.05  # spread of the projections / spread of the targets below which the pins collapsed
EXPLODED = 20.0  # ... above which the (orthographic) scale is beyond what the targets mean
FEW_PIXELS = 5.0  # a target spread below this tells nothing about collapse
ON_PIN = 1e-4  # camera distance from a pinned point / the pins' extent below which the camera sits on it


def check(problem: Problem, camera: Camera, residuals: np.ndarray, rms: float) -> Warning | None:
    """Warning(code, sentence, pins) when the solved `camera` leaves the sane envelope of
    `problem` (its residuals (m, 2) and rms as the solve found them), else None. pins: the
    indices of the pins that disagree most (largest errors first)."""
    focal, position = camera.focal, camera.position
    if not (math.isfinite(rms) and math.isfinite(focal) and all(map(math.isfinite, position))):
        return _warning(problem, residuals, NOT_FINITE, "the solve ran off to numbers that are not finite")
    extent, centre = problem.extent_3d
    spread_t = problem.target_box[0]
    offset = [a - b for a, b in zip(position, centre, strict=True)]
    if camera.orthographic:  # the distance along the view is not seen
        axis = camera.rotation_matrix[2].tolist()
        along = sum(o * x for o, x in zip(offset, axis, strict=True))
        offset = [o - along * x for o, x in zip(offset, axis, strict=True)]
    distance = math.sqrt(sum(o * o for o in offset))
    if extent > 0.0 and distance > FAR * extent:
        return _warning(
            problem, residuals, CAMERA_TOO_FAR,
            f"the solved camera is {distance:.3g} away from the pins, {distance / extent:.3g} times their extent",
        )  # fmt: skip
    if not camera.orthographic and spread_t > 0.0:
        ratio = focal / spread_t
        if ratio > LONG_LENS or ratio < WIDE_LENS:
            return _warning(
                problem, residuals, FOCAL_OUT_OF_RANGE,
                f"the solved focal length is {focal:.3g} px, {ratio:.3g} times the pins' spread on the image",
            )  # fmt: skip
    # A camera on a pinned point (depth ~0) projects it anywhere it likes: it "fits" any target.
    # (Only a camera within the pins' bounding sphere can be on one: the distances then.)
    if not camera.orthographic and extent > 0.0 and distance < (0.5 + ON_PIN) * extent:
        if problem.lined:
            W = problem.world_points
        else:
            W = problem.active_points
        d = W - np.asarray(position)
        near = np.einsum("ij,ij->i", d, d)
        i = int(np.argmin(near)) if len(near) else -1
        if i >= 0 and math.sqrt(near[i]) < ON_PIN * extent:
            pins = (int(np.flatnonzero(problem.active)[i]),) if i < problem.m else ()
            what = f"pin {pins[0]}" if pins else "an edge pin's endpoint"
            return Warning(
                CAMERA_ON_PIN,
                f"the solved camera sits on {what} ({math.sqrt(near[i]):.3g} away, the pins span {extent:.3g}), "
                "where a pin fits any target: the result is degenerate and was not taken: check that pin's target",
                pins,
            )
    # Collapse (or explosion) shows in the rms, at least |spread of the targets - of the projections|:
    # only then are the spreads compared (the box's half-diagonal is at most sqrt(2 m) rms spreads).
    if spread_t > FEW_PIXELS and rms * math.sqrt(2 * problem.m) >= (1.0 - COLLAPSED) * spread_t:
        spread_t = problem.target_spread
        if rms < (1.0 - COLLAPSED) * spread_t and not (camera.orthographic and rms > spread_t):
            return None
        active = problem.active
        projected = problem.targets[active] + residuals[active]
        d = (projected - projected.mean(axis=0)).ravel()
        spread_p = math.sqrt(float(d @ d) / len(projected))
        if spread_p < COLLAPSED * spread_t:
            return _warning(
                problem, residuals, PINS_COLLAPSED,
                f"every pin projects within {2 * spread_p:.3g} px of one spot; the targets spread {spread_t:.3g} px",
            )  # fmt: skip
        if camera.orthographic and spread_p > EXPLODED * spread_t:
            return _warning(
                problem, residuals, FOCAL_OUT_OF_RANGE,
                f"the solved orthographic scale spreads the pins {spread_p / spread_t:.3g} times the targets' spread",
            )  # fmt: skip
    return None


def _warning(problem, residuals, code, what) -> Warning:
    """The Warning with the (up to 3) active pins that disagree most: those whose targets lie far
    from all the others' when some do (a target typed wrong), else those with the largest error."""
    active = np.flatnonzero(problem.active)
    if not len(active):  # line pins alone (core.lines): no point pin to name
        return Warning(code, f"{what}: the result is degenerate and was not taken: check the line pins")
    with np.errstate(over="ignore", invalid="ignore"):
        T = problem.targets[active]
        far = np.hypot(*(T - np.median(T, axis=0)).T)
        typical = float(np.median(far))
        err = np.hypot(residuals[active, 0], residuals[active, 1])
    err = np.where(np.isfinite(err), err, np.inf)
    if np.max(far) > 100.0 * max(typical, 1.0):
        order = np.argsort(-far, kind="stable")[:3]
        listed = ", ".join(f"{int(active[i])} (target {far[i]:.3g} px from the others')" for i in order)
    else:
        order = np.argsort(-err, kind="stable")[:3]
        listed = ", ".join(f"{int(active[i])} ({_px(err[i])})" for i in order)
    return Warning(
        code,
        f"{what}: the result is degenerate and was not taken; the pins that disagree most are {listed}: "
        "check their targets",
        tuple(int(active[i]) for i in order),
    )


def _px(e) -> str:
    return "not a number" if not math.isfinite(e) else f"{e:.3g} px off"
