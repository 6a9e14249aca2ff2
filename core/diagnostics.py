"""Warnings for pin sets that cannot determine what is being solved, each with a stable code
and a plain sentence."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jacobian import full_jacobian
from .priors import DISAGREES, PRIORS, deviations
from .problem import Problem
from .residuals import project_points

COLLINEAR = "collinear"
TOO_FEW_POINTS = "too_few_points"
BEHIND_CAMERA = "behind_camera"
FOCAL_DEPTH_AMBIGUITY = "focal_depth_ambiguity"
OUTLIERS = "outliers"
DISTORTION_UNCONSTRAINED = "distortion_unconstrained"
PARALLEL_LINES = "parallel_lines"  # the segments of a direction pin are parallel in the image
DIRECTION_SIGN_AMBIGUOUS = "direction_sign_ambiguous"  # lines fit several rotations (half turns)
POSITION_UNCONSTRAINED = "position_unconstrained"  # only direction pins: the position cannot be seen
FOCAL_UNDETERMINED = "focal_undetermined"  # the lines leave the focal length undetermined
# a prior (core.priors) the solve leaves by more than DISAGREES sigma, by the prior's name
PRIOR_DISAGREES = {name: f"{name}_prior_disagrees" for name in PRIORS}  # focal_prior_disagrees, roll_...

_LINE = 1e-3  # second / first spread of the points below which they count as one line
_DEPTH = 0.03  # depth spread / mean depth below which focal length and distance trade off
_CORRELATION = 0.9999  # |correlation| of focal and distance along the view above which they do
_BEND = 5.0  # px: uncertainty of the lens's bend at the image corner, at 1 px pin noise, above which it is unseen


@dataclass(frozen=True)
class Warning:
    """code: stable, for code to test; message: a sentence for people; pins: the indices of the
    pins it is about, when it is about some (e.g. those that disagree most)."""

    code: str
    message: str
    pins: tuple = ()


def diagnose(points, targets, camera, *, weights=None, lock=(), solve_principal_point=False) -> list[Warning]:
    """What the active pins cannot determine, for a solve of the unlocked parameters at `camera`
    (the same lock and solve_principal_point as core.solve)."""
    P = np.asarray(points, dtype=float)
    w = np.ones(len(P)) if weights is None else np.asarray(weights, dtype=float)
    locked = {lock} if isinstance(lock, str) else set(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    return diagnose_problem(Problem(P, np.asarray(targets, dtype=float), w, frozenset(locked)), camera)


def diagnose_problem(problem: Problem, camera, pins_alone=None) -> list[Warning]:
    """diagnose() for a Problem; pins_alone: what the pins alone say of the priors' parameters
    (prior_warnings), when the solve found it."""
    P = np.unique(problem.points[problem.active], axis=0)  # pins on one point count once
    locked = problem.locked
    n_free = len(problem.free)
    out = []
    m = len(P)
    if 2 * m + len(problem.priors) < n_free:
        out.append(
            Warning(
                TOO_FEW_POINTS,
                f"{m} pin{'s' * (m != 1)} give{'s' * (m == 1)} {2 * m} equations for {n_free} free parameters: the "
                "camera is not determined and moves as little as it can; add pins or lock what you know",
            )
        )
    if on_one_line(P):
        out.append(
            Warning(
                COLLINEAR,
                "the pins lie on one line in the scene, which leaves the camera free to turn about it: "
                "pin a point off that line",
            )
        )
    known_focal = "focal" in problem.priors  # a focal prior settles the trade-off
    if "focal" not in locked and "position" not in locked and m >= 2 and not camera.orthographic and not known_focal:
        z = camera.to_camera(P)[:, 2]
        if np.all(z > 0):
            spread = (float(z.max()) - float(z.min())) / float(z.mean())
            if spread < _DEPTH or _focal_distance_correlation(P, camera) > _CORRELATION:
                out.append(
                    Warning(
                        FOCAL_DEPTH_AMBIGUITY,
                        "the pins cannot tell the focal length from the distance (they are all at much the same "
                        "depth), so a longer lens and a farther camera fit them alike: pin points nearer and "
                        "farther, or lock the focal length",
                    )
                )
    solved = list(problem.layout.coefficients)
    if solved and not camera.orthographic and camera.distortion is not None:
        found = unconstrained_lens(camera, _corner_bend_sigma(problem, camera, solved), solved)
        if found is not None:
            out.append(found)
    return out + prior_warnings(problem, camera, pins_alone)


def view_warnings(few, behind: int, need: str = "") -> list[Warning]:
    """A joint solve's warnings about its views: those with fewer pins than their own unknowns need
    (`few`: their indices; `need`: how many, for the text), and pins at or behind their camera."""
    out = []
    if len(few):
        text = (f"{len(few)} view(s) have fewer pins than their own unknowns need{need}: their cameras are not "
                "determined and move as little as they can")  # fmt: skip
        out.append(Warning(TOO_FEW_POINTS, text, tuple(int(v) for v in few)))
    if behind:
        out.append(Warning(BEHIND_CAMERA, f"{behind} pin(s) are at or behind their view's camera"))
    return out


def on_one_line(P) -> bool:
    """True for three or more points whose second spread is below _LINE of their first (collinear)."""
    if len(P) < 3:
        return False
    s = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return bool(s[0] > 0 and s[1] <= _LINE * s[0])


def prior_warnings(problem: Problem, camera, pins_alone=None) -> list[Warning]:
    """`<name>_prior_disagrees` for each prior the pins disagree with. pins_alone {name: (value,
    sigma)}: what the pins alone say of the prior's parameter (a solve without the priors, its
    sigma); a prior whose value lies more than DISAGREES sigma from that, both sigmas combined, is
    reported (the solved value stays near a tight prior even when the pins say otherwise; a name the
    pins alone do not determine is not). Without pins_alone (before a solve), the camera given
    against the prior."""
    out = []
    if not problem.priors:
        return out
    if pins_alone is None:
        z = {name: (z, None) for name, z in deviations(problem.priors, camera).items()}
    else:
        z = {}
        for name, (value, sd_alone) in pins_alone.items():
            prior, sd = problem.priors[name]
            z[name] = ((value - prior) / math.hypot(sd, sd_alone), (value, sd_alone))
    for name, (score, alone) in z.items():
        if abs(score) <= DISAGREES:
            continue
        value, sd = problem.priors[name]
        what = "focal length" if name == "focal" else "roll"
        shown = (lambda v: math.degrees(v)) if name == "roll" else (lambda v: v)
        if alone is None:
            text = (f"the pins pull the {what} {abs(score):.1f} sigma away from its prior ({shown(value):.4g} +- "
                    f"{shown(sd):.3g}): check the prior, or the pins")  # fmt: skip
        else:
            text = (f"the pins alone put the {what} at {shown(alone[0]):.4g} +- {shown(alone[1]):.3g}, "
                    f"{abs(score):.1f} sigma (both combined) from its prior ({shown(value):.4g} +- {shown(sd):.3g}): "
                    "check the prior, or the pins")  # fmt: skip
        out.append(Warning(PRIOR_DISAGREES[name], text))
    return out


def unconstrained_lens(camera, bend, coefficients) -> Warning | None:
    """DISTORTION_UNCONSTRAINED when `bend` (corner_bend: px at 1 px of pin noise) is above _BEND,
    for the solved `coefficients` (indices in the camera's distortion model); else None."""
    if not bend > _BEND:
        return None
    names = ", ".join(camera.distortion.names[c] for c in coefficients)
    shown = "beyond measure" if not np.isfinite(bend) else f"by {bend:.0f} px"
    return Warning(
        DISTORTION_UNCONSTRAINED,
        f"the pins cannot tell the lens distortion ({names}) apart from the focal length and pose: at 1 px "
        f"of pin noise its bend at the image corner is uncertain {shown}. Pin points nearer the edges "
        "and corners of the image, or solve fewer coefficients",
    )


def corner_bend(camera, cov, coefficients) -> float:
    """The standard deviation, in pixels, of the distortion's displacement at the image corner for
    the covariance `cov` of the solved `coefficients` (indices in the camera's distortion model;
    cov in their own units, len(coefficients) square)."""
    size = camera.distortion.image_size
    half = (0.5 * size[0], 0.5 * size[1]) if size else tuple(abs(c) for c in camera.principal_point)
    corner = np.array([[half[0] / camera.focal, half[1] / (camera.focal * camera.aspect)]])
    _, _, Dk, _ = camera.distortion.apply_derivatives(corner, camera.focal, camera.aspect)
    G = Dk[0][:, list(coefficients)] * camera.focal  # pixels per unit of each coefficient
    var = G @ cov @ G.T
    return float(np.sqrt(max(np.trace(var), 0.0)))


def _corner_bend_sigma(problem: Problem, camera, solved) -> float:
    """The standard deviation, in pixels, of the distortion's displacement at the image corner due
    to the solved coefficients, for pins with 1 px of noise ((J^T J)^-1, Sec. 5.1's system)."""
    active = problem.active
    P = problem.points[active]
    pr = project_points(P, camera.rotation_matrix, camera.position, camera.focal, camera.principal_point,
                        camera.aspect, camera.distortion, jacobian=True)  # fmt: skip
    if not np.all(pr.depth > 0):
        return 0.0  # behind the camera: other warnings and the envelope speak
    w = np.repeat(problem.weights[active], 2)
    J = pr.J.reshape(2 * len(P), -1)[:, list(problem.free)] * w[:, None]
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0.0] = 1.0
    s, Vt = np.linalg.svd(J / norms, full_matrices=False)[1:]
    if s[-1] <= 1e-12 * s[0]:
        return np.inf
    cov = (Vt.T / s**2) @ Vt / np.outer(norms, norms)
    where = list(problem.layout.coefficient_at)
    return corner_bend(camera, cov[np.ix_(where, where)], solved)


def _focal_distance_correlation(P, camera) -> float:
    """|correlation| of the focal length and the camera's distance along its view axis in
    (J^T J)^-1 at `camera`: near 1, the pins cannot tell a longer lens from a nearer camera."""
    if len(P) < 4:
        return 0.0
    X = camera.to_camera(P)
    J = full_jacobian(X, camera.rotation_matrix, camera.focal, camera.aspect, False, 7)
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return 1.0
    axis = camera.rotation_matrix[2]
    var_f, var_d, c = cov[0, 0], axis @ cov[1:4, 1:4] @ axis, cov[0, 1:4] @ axis
    return float(abs(c) / np.sqrt(var_f * var_d)) if var_f > 0 and var_d > 0 else 1.0
