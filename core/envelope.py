"""The sane envelope of a solved camera: a least-squares optimum can be degenerate (a camera run
off to 1e10 to meet a target typed as 1e9, a lens of 4.6e9 mm, an orthographic view that shrinks
every pin onto the frame centre) and still look converged. A result outside the envelope is a
failure, reported with a stable code and the pins that disagree most.

One envelope for any number of views (`judge`, vectorised over F views; `check` is the case F = 1,
core.views' astray the joint solve's). Where the two used other statistics before issue 20, the
single solve's were kept, and so these joint cases changed: collapse compares the rms spreads of
the projections and of the targets (the views compared the halves of their bounding boxes'
diagonals, which one far pin decides); a view is named under the first check it fails only (it
was under every one); the line pins' pixel points no longer enter the targets' spread that a
single solve's point projections are compared with (the projections are the point pins' only)."""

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


def judge(world, world_on, image, image_on, targets, residuals, pins_on, focal, position, rms, axis=None) -> list:
    """The one envelope, over F views at once: [(code, bad (F,) bool, numbers)] for each check in
    order (numbers: the per-view statistics its sentence quotes). Per view: world (F, N, 3) what
    the camera sees in 3D (the pins' points, the edge pins' endpoints) and world_on (F, N) which
    count; image (F, K, 2) the pixel points that count (image_on): the targets and the line pins'
    points; targets, residuals (F, M, 2) and pins_on (F, M) the point pins (their projections are
    targets + residuals); focal (F,), position (F, 3), rms (F,) of the solve; axis (F, 3) the view
    axis of an orthographic camera (None: perspective).

    The statistics: the pins' extent, the diagonal of the bounding box of what counts in 3D, and
    its centre; the camera's distance from that centre (orthographic: across the view axis);
    the targets' spread, half the diagonal of their bounding box (the focal length's scale), and
    for collapse the rms distances of the targets and of the projections from their centroids."""
    F = len(focal)
    big = np.inf
    on3 = world_on[..., None]
    lo = np.where(on3, world, big).min(axis=1, initial=big)
    hi = np.where(on3, world, -big).max(axis=1, initial=-big)
    seen3 = world_on.any(axis=1)
    lo, hi = np.where(seen3[:, None], lo, 0.0), np.where(seen3[:, None], hi, 0.0)
    extent = np.sqrt(((hi - lo) ** 2).sum(axis=1))
    offset = position - 0.5 * (hi + lo)
    if axis is not None:  # the distance along the view is not seen
        offset = offset - (offset * axis).sum(axis=1)[:, None] * axis
    with np.errstate(invalid="ignore", over="ignore"):
        distance = np.sqrt((offset * offset).sum(axis=1))
    on2 = image_on[..., None]
    seen2 = image_on.any(axis=1)
    t_lo = np.where(seen2[:, None], np.where(on2, image, big).min(axis=1, initial=big), 0.0)
    t_hi = np.where(seen2[:, None], np.where(on2, image, -big).max(axis=1, initial=-big), 0.0)
    spread_box = 0.5 * np.sqrt(((t_hi - t_lo) ** 2).sum(axis=1))
    finite = np.isfinite(focal) & np.isfinite(position).all(axis=1) & np.isfinite(rms)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.where(spread_box > 0.0, focal / np.where(spread_box > 0.0, spread_box, 1.0), 1.0)
        d2 = np.where(world_on, ((world - position[:, None, :]) ** 2).sum(axis=2), big)
        nearest_at = d2.argmin(axis=1) if world.shape[1] else np.zeros(F, int)
        nearest = np.sqrt(d2.min(axis=1)) if world.shape[1] else np.full(F, big)
        # collapse (or explosion): the rms spreads of the targets and of their projections
        count = np.maximum(pins_on.sum(axis=1), 1)[:, None]
        onp = pins_on[..., None]
        projected = targets + residuals

        def rms_spread(A):
            centre = np.where(onp, A, 0.0).sum(axis=1) / count
            d = np.where(onp, A - centre[:, None, :], 0.0)
            return np.sqrt((d * d).sum(axis=(1, 2)) / count[:, 0])

        spread_t, spread_p = rms_spread(targets), rms_spread(projected)
    perspective = axis is None
    far = finite & (extent > 0.0) & (distance > FAR * extent)
    lens = finite & perspective & (spread_box > 0.0) & ((ratio > LONG_LENS) | (ratio < WIDE_LENS))
    on_pin = finite & perspective & (extent > 0.0) & (nearest < ON_PIN * extent)
    judged = finite & (spread_box > FEW_PIXELS) & pins_on.any(axis=1)
    collapsed = judged & (spread_p < COLLAPSED * spread_t)
    exploded = judged & (not perspective) & (spread_p > EXPLODED * spread_t)
    numbers = dict(distance=distance, extent=extent, ratio=ratio, nearest=nearest, nearest_at=nearest_at,
                   spread_t=spread_t, spread_p=spread_p)  # fmt: skip
    return [(NOT_FINITE, ~finite, numbers), (CAMERA_TOO_FAR, far, numbers), (FOCAL_OUT_OF_RANGE, lens, numbers),
            (CAMERA_ON_PIN, on_pin, numbers), (PINS_COLLAPSED, collapsed, numbers),
            (FOCAL_OUT_OF_RANGE, exploded, numbers)]  # fmt: skip


def check(problem: Problem, camera: Camera, residuals: np.ndarray, rms: float) -> Warning | None:
    """Warning(code, sentence, pins) when the solved `camera` leaves the sane envelope of
    `problem` (its residuals (m, 2) and rms as the solve found them), else None. pins: the
    indices of the pins that disagree most (largest errors first). The envelope is `judge`'s, the
    case of one view; first a few necessary conditions of its checks, from the problem's cached
    statistics, let a camera well inside pass without them."""
    focal, position = camera.focal, camera.position
    if not (math.isfinite(rms) and math.isfinite(focal) and all(map(math.isfinite, position))):
        return _verdict(problem, camera, residuals, rms)
    extent, centre = problem.extent_3d
    spread_t = problem.target_box[0]
    offset = [a - b for a, b in zip(position, centre, strict=True)]
    if camera.orthographic:  # the distance along the view is not seen
        axis = camera.rotation_matrix[2].tolist()
        along = sum(o * x for o, x in zip(offset, axis, strict=True))
        offset = [o - along * x for o, x in zip(offset, axis, strict=True)]
    distance = math.sqrt(sum(o * o for o in offset))
    inside = not (extent > 0.0 and distance > FAR * extent)
    if inside and not camera.orthographic and spread_t > 0.0:
        inside = WIDE_LENS <= focal / spread_t <= LONG_LENS
    # Only a camera within the pins' bounding sphere can sit on one of them.
    if inside and not camera.orthographic and extent > 0.0:
        inside = distance >= (0.5 + ON_PIN) * extent
    # Collapse (or explosion) shows in the rms, at least |rms spread of the targets - of the
    # projections| (and the box's half-diagonal is at most sqrt(2 m) rms spreads).
    if inside and spread_t > FEW_PIXELS and rms * math.sqrt(2 * problem.m) >= (1.0 - COLLAPSED) * spread_t:
        spread = problem.target_spread
        inside = rms < (1.0 - COLLAPSED) * spread and not (camera.orthographic and rms > spread)
    return None if inside else _verdict(problem, camera, residuals, rms)


def _verdict(problem: Problem, camera: Camera, residuals, rms) -> Warning | None:
    """check's Warning from `judge` on its one view."""
    W = problem.world_points
    image = problem.image_points
    active = problem.active
    axis = camera.rotation_matrix[2][None, :] if camera.orthographic else None
    found = judge(W[None], np.ones((1, len(W)), bool), image[None], np.ones((1, len(image)), bool),
                  problem.targets[None], np.asarray(residuals, dtype=float)[None], active[None],
                  np.array([camera.focal]), np.asarray(camera.position, dtype=float)[None], np.array([float(rms)]),
                  axis)  # fmt: skip
    for code, bad, n in found:
        if not bad[0]:
            continue
        distance, extent = float(n["distance"][0]), float(n["extent"][0])
        if code == NOT_FINITE:
            what = "the solve ran off to numbers that are not finite"
        elif code == CAMERA_TOO_FAR:
            what = f"the solved camera is {distance:.3g} away from the pins, {distance / extent:.3g} times their extent"
        elif code == CAMERA_ON_PIN:
            i = int(n["nearest_at"][0])
            pins = (int(np.flatnonzero(active)[i]),) if i < problem.m else ()
            near = float(n["nearest"][0])
            what = f"pin {pins[0]}" if pins else "an edge pin's endpoint"
            return Warning(
                CAMERA_ON_PIN,
                f"the solved camera sits on {what} ({near:.3g} away, the pins span {extent:.3g}), "
                "where a pin fits any target: the result is degenerate and was not taken: check that pin's target",
                pins,
            )
        elif code == PINS_COLLAPSED:
            what = (f"every pin projects within {2 * float(n['spread_p'][0]):.3g} px of one spot; the targets spread "
                    f"{float(n['spread_t'][0]):.3g} px")  # fmt: skip
        elif camera.orthographic:  # exploded
            ratio = float(n["spread_p"][0]) / float(n["spread_t"][0])
            what = f"the solved orthographic scale spreads the pins {ratio:.3g} times the targets' spread"
        else:
            what = (f"the solved focal length is {camera.focal:.3g} px, {float(n['ratio'][0]):.3g} times the pins' "
                    "spread on the image")  # fmt: skip
        return _warning(problem, residuals, code, what)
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
