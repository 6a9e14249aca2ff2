"""How well the pins determine the solved camera: standard deviations from the residuals and
(J^T W J)^-1, the covariance of a weighted least-squares estimate (Sec. 5.2's weighting).

s^2 (J^T W J)^-1, s^2 the residual variance, is the estimate's covariance when the model holds and
the pins are noisy. A fit that leaves more than the pins' noise (PIN_NOISE: a pin's pixel weighs
as 1 sigma, as a prior's sigma does, core.priors) is also a model that does not hold (one focal
length for a zoom, a pinhole for a bent lens): its error is not noise, and s^2 alone reports it as
if it were. The standard deviations then grow once more by s / PIN_NOISE (the Birge ratio of the
misfit), so a reported +- grows with the misfit and does not stand for a precision the model lacks.

Two more factors make sigma honest where s^2 itself misleads (measured: errors over sigma in rms,
on synthetic scenes with known noise, should be 1):
- few degrees of freedom: s^2 from dof residuals makes error / sigma Student's t with dof degrees,
  whose rms is sqrt(dof / (dof - 2)) (1.73 at 3, the photo workflow's 3 directions of 2 segments
  and 2 point pins): sigma takes that factor (small_sample);
- direction pins: s^2 pools every segment's scatter about its vanishing point, and hundreds of
  segments then hide that the vanishing points, each known closely from its own segments, do not
  meet one camera (real directions that are not quite parallel, or not quite the axes given). The
  cost the segments would save with each direction's vanishing point free, per degree of freedom
  that frees, over s^2, is the Birge ratio of that misfit; the direction pins' rows weigh less by it
  in the covariance (between_directions), the points' and edges' as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .blocks import BASE, START, width
from .lines import held_segments, stacked_system, vanishing_rows
from .priors import prior_rows, roll_of
from .problem import Problem
from .residuals import project_points

PIN_NOISE = 1.0  # px: the noise a pin's pixel residual is weighed for (1 px is 1 sigma, core.priors)


def misfit_scale(s2: float) -> float:
    """The factor the standard deviations of a fit leaving residual variance s2 (px^2 per
    coordinate) grow by for its misfit: s / PIN_NOISE when the fit leaves more than the pins'
    noise, else 1 (the module docstring)."""
    return max(1.0, math.sqrt(max(s2, 0.0)) / PIN_NOISE)


@dataclass(frozen=True)
class Sigma:
    """Standard deviations: focal (pixels, or pixels per unit when orthographic), position (3,
    world units, per axis), rotation (degrees, the root-sum-square over the three axes),
    principal point (2, pixels), distortion (coefficient name -> standard deviation, for the
    solved ones). Locked parameters have 0."""

    focal: float
    position: np.ndarray
    rotation: float
    principal_point: np.ndarray
    dof: int  # equations minus free parameters: the redundancy the estimate rests on
    distortion: dict = None


def small_sample(dof: int) -> float:
    """sqrt(dof / (dof - 2)), the rms of Student's t with dof degrees of freedom (the module
    docstring); below 3, where t has no variance, its value at 3."""
    return math.sqrt(dof / (dof - 2.0)) if dof >= 3 else math.sqrt(3.0)


def between_directions(problem: Problem, camera, s2: float) -> float:
    """The factor sigma grows by when the direction pins' vanishing points disagree with the solved
    camera by more than their own segments say (the module docstring): sqrt(the cost saved with
    each direction's vanishing point free (a Gauss-Newton step in v = K R d, over its segments) /
    (the degrees of freedom that frees: the rank of each direction's 3 x 3 system, less the free
    rotation, focal and principal point columns the vanishing points depend on) / s2), at least 1."""
    if not problem.directions or not s2 > 0.0:
        return 1.0
    dirs, _, wd = problem.directions
    keep = wd > 0.0
    mx, my, q = held_segments(problem, camera)
    held = (mx[keep], my[keep], q[:, keep])
    _, _, r1, G = vanishing_rows(dirs[keep], held, camera.rotation_matrix, camera.focal, camera.principal_point,
                                 camera.aspect)  # fmt: skip
    w = wd[keep]
    _, group = np.unique(np.asarray(dirs, dtype=float)[keep], axis=0, return_inverse=True)
    group = np.ravel(group)
    saved, freed = 0.0, 0
    for g in range(int(group.max()) + 1 if len(group) else 0):  # a loop over the directions, not the segments
        on = group == g
        Gw, rw = G[:, on] * w[on], r1[on] * w[on]
        H, b = 2.0 * Gw @ Gw.T, 2.0 * Gw @ rw  # the rows r1 and -r1 of each segment
        ev, V = np.linalg.eigh(H)
        big = ev > 1e-12 * max(float(ev.max()), 1e-300)
        c = V[:, big].T @ b
        saved += float(c @ (c / ev[big]))
        freed += int(np.count_nonzero(big))
    freed -= sum(1 for c in (0, 4, 5, 6, 7, 8) if c in problem.free)
    if freed <= 0:
        return 1.0
    return max(1.0, math.sqrt(saved / (freed * s2)))


def sigma(camera, problem: Problem) -> Sigma | None:
    """The parameters' standard deviations at `camera`, or None without redundancy (2m <= n)."""
    found = covariance(camera, problem)
    if found is None:
        return None
    cov, dof = found
    free = list(problem.free)
    names = camera.distortion.names if camera.distortion is not None else ()
    var = np.zeros(BASE + len(names))
    var[free] = np.clip(np.diag(cov), 0.0, None)
    sd = np.sqrt(var)
    f, c, o, p = (START[k] for k in ("focal", "position", "rotation", "principal_point"))
    rotation = math.degrees(math.sqrt(float(var[o : o + 3].sum())))
    solved = {names[i]: float(sd[BASE + i]) for i in problem.layout.coefficients}
    return Sigma(float(sd[f]), sd[c : c + 3].copy(), rotation, sd[p : p + 2].copy(), dof, solved)


def origin_sigma(camera, problem: Problem) -> float | None:
    """The standard deviation (root-sum-square over its three axes, world units) of the world origin's
    place relative to the solved camera: for a view solved in a tracked object's frame (issue 21), the
    object's position as the held camera sees it. None without redundancy."""
    found = covariance(camera, problem)
    if found is None:
        return None
    cov, _dof = found
    R, C = camera.rotation_matrix, np.asarray(camera.position, dtype=float)
    x = -R @ C  # the origin in the camera frame, x = R (0 - C)
    # d x = -[x]_x omega - R dC, from the update R' = exp([omega]_x) R (Sec. 4.1)
    cross = np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])
    J = np.zeros((3, width(camera.distortion)))
    c, o = START["position"], START["rotation"]
    J[:, c : c + 3], J[:, o : o + 3] = -R, -cross
    Jf = J[:, list(problem.free)]
    return math.sqrt(max(float(np.trace(Jf @ cov @ Jf.T)), 0.0))


def covariance(camera, problem: Problem) -> tuple | None:
    """(cov, dof): the covariance of the free parameters (problem.free's order) at `camera`, the
    one sigma() reports, and the degrees of freedom it rests on; None without redundancy."""
    if problem.lined:
        return _covariance_lines(camera, problem)
    free = list(problem.free)
    dof = problem.redundancy
    if dof <= 0 or not free:
        return None
    active = problem.active
    Pa, Ta, wa = problem.points[active], problem.targets[active], problem.weights[active]
    X = camera.to_camera(Pa)
    if not camera.orthographic and np.any(X[:, 2] <= 0):
        return None
    # through the lens, with the distortion's columns (core.projection)
    pr = project_points(Pa, camera.rotation_matrix, camera.position, camera.focal, camera.principal_point,
                        camera.aspect, camera.distortion, jacobian=True, orthographic=camera.orthographic)  # fmt: skip
    J = pr.J.reshape(2 * len(Pa), -1)
    J = J[:, free]
    rw = np.repeat(wa, 2)
    r = (camera.project(Pa) - Ta).reshape(-1) * rw
    Jw = J * rw[:, None]
    r_p = J_p = None
    if problem.priors:  # their rows are in sigmas already (core.priors)
        r_p, J_p = prior_rows(problem.priors, camera.focal, camera.rotation_matrix, width(camera.distortion))
        J_p = J_p[:, free]
    s2 = _variance(r, r_p, dof)  # the residual variance per weighted coordinate
    scale = math.sqrt(s2) * misfit_scale(s2) * small_sample(dof)
    # Covariance of the estimate: s^2 (J^T W^2 J)^-1, through the SVD for a rank-deficient J.
    U, s, Vt = np.linalg.svd(_scaled(Jw, J_p, scale), full_matrices=False)
    keep = s > 1e-10 * s[0]
    if not np.all(keep) and not camera.orthographic:
        return None
    # An orthographic view cannot see the distance along its axis: that direction is left out
    # (the pseudo-inverse), so the position's standard deviation is the one across the view.
    cov = (Vt[keep].T / (s[keep] ** 2)) @ Vt[keep]
    return cov, dof


def _variance(r, r_prior, dof) -> float:
    """s^2, the residual variance per weighted coordinate: the pins' rows and the priors' (in their
    sigmas, core.priors) over the degrees of freedom."""
    total = float(r @ r) + (float(r_prior @ r_prior) if r_prior is not None else 0.0)
    return total / dof


def _scaled(J, J_prior, scale) -> np.ndarray:
    """The rows whose normal equations are the inverse covariance: the pins' rows over their
    noise's scale (s, grown as the module docstring says), the priors' rows as they are (a prior's
    sigma is what the artist knows, not something the residuals estimate)."""
    if not scale > 0.0:
        scale = 1e-150  # an exact fit: the pins know their parameters exactly
    A = J / scale
    return A if J_prior is None else np.vstack([A, J_prior])


def _covariance_lines(camera, problem: Problem) -> tuple | None:
    """covariance() with line pins (core.lines): J and r stacked over points, edges and directions.
    A free parameter no pin sees (the position, with direction pins alone) has an infinite
    variance and takes no degree of freedom."""
    J, r, equations = stacked_system(problem, camera)
    if J is None:
        return None
    free = list(problem.free)
    r_p = J_p = None
    if problem.priors:
        r_p, J_p = prior_rows(problem.priors, camera.focal, camera.rotation_matrix, J.shape[1])
        J_p = J_p[:, free]
        equations += len(r_p)
    J = J[:, free]
    seen = (np.abs(J).max(axis=0) > 0.0) | (np.abs(J_p).max(axis=0) > 0.0 if J_p is not None else False)
    dof = equations - int(np.count_nonzero(seen))
    if dof <= 0 or not seen.any():
        return None
    s2 = _variance(r, r_p, dof)
    scale = math.sqrt(s2) * misfit_scale(s2) * small_sample(dof)
    J = J[:, seen]
    directions = 2 * problem.line_counts[1]  # the last rows: the direction pins' (core.lines.stacked_system)
    if directions:  # their rows weigh less by the misfit between their vanishing points (between_directions)
        J = J.copy()
        J[len(J) - directions :] /= between_directions(problem, camera, s2)
    A = _scaled(J, None if J_p is None else J_p[:, seen], scale)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if not np.all(s > 1e-10 * s[0]):
        return None
    cov = np.zeros((len(free), len(free)))
    cov[np.ix_(seen, seen)] = (Vt.T / s**2) @ Vt
    cov[~seen, ~seen] = np.inf
    return cov, dof


def prior_estimates(camera, problem: Problem, priors) -> dict:
    """{name: (value, sigma)} of each prior's parameter (core.priors: the focal in pixels, the roll
    in radians) as `camera` and the problem's pins (and its own priors, if any) say it, for the
    `priors` whose parameter is free and seen: covariance() carried through the prior's row."""
    found = covariance(camera, problem) if priors else None
    if found is None:
        return {}
    cov, _ = found
    free = list(problem.free)
    _, J = prior_rows(priors, camera.focal, camera.rotation_matrix, max(free) + 1)
    out = {}
    for i, (name, (_, sd)) in enumerate(priors.items()):
        g = J[i, free] * sd  # the parameter's derivative over the free columns
        on = g != 0.0
        if not on.any():
            continue
        block = cov[np.ix_(on, on)]
        if not np.isfinite(block).all():
            continue
        value = camera.focal if name == "focal" else roll_of(camera.rotation_matrix)
        out[name] = (value, math.sqrt(max(float(g[on] @ block @ g[on]), 0.0)))
    return out


@dataclass(frozen=True)
class FocalSpread:
    """How well pins determine the focal length: sigma, its standard deviation in pixels at the given
    pin noise (inf when they cannot determine it, 0 when it is not solved); redundancy, equations
    minus free parameters (<= 0: under- or exactly determined, where a minimum-norm step moves the
    focal as little as any change can)."""

    sigma: float
    redundancy: int


def focal_spread(camera, problem: Problem, noise: float = 1.0) -> FocalSpread:
    """How well the pins determine the focal length at `camera`: its standard deviation (pixels) when
    each pin coordinate carries `noise` pixels of independent noise (a pin of weight w: noise / w),
    the focal's entry of noise^2 (J^T W^2 J)^-1 over the free parameters, priors' rows included in
    their sigmas (the covariance of a weighted least-squares estimate, Sec. 5.2's weighting). Unlike
    sigma() it does not scale by the residuals: pins that fit exactly still leave the focal loose
    when they cannot tell it from the distance. sigma is inf when they cannot determine it at all
    (fewer equations than free parameters, a rank-deficient J, a pin behind the camera), 0 when it
    is not solved. Perspective cameras."""
    free = list(problem.free)
    redundancy = problem.redundancy
    if 0 not in free:
        return FocalSpread(0.0, redundancy)
    if camera.orthographic:
        raise ValueError("focal_spread is for perspective cameras")
    J, _r, equations = stacked_system(problem, camera)
    if J is None:
        return FocalSpread(math.inf, redundancy)
    if problem.priors:
        _r_p, J_p = prior_rows(problem.priors, camera.focal, camera.rotation_matrix, J.shape[1])
        J, equations = np.vstack([J, J_p]), equations + len(J_p)
    J = J[:, free]
    if equations < len(free) or not np.all(np.isfinite(J)):
        return FocalSpread(math.inf, redundancy)
    _U, s, Vt = np.linalg.svd(J, full_matrices=False)
    if s[0] <= 0.0 or not np.all(s > 1e-10 * s[0]):
        return FocalSpread(math.inf, redundancy)
    column = free.index(0)  # cov = V diag(1/s^2) V^T: its focal entry
    return FocalSpread(float(noise * math.sqrt(np.sum((Vt[:, column] / s) ** 2))), redundancy)
