"""How well the pins determine the solved camera: standard deviations from the residuals and
(J^T W J)^-1, the covariance of a weighted least-squares estimate (Sec. 5.2's weighting)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jacobian import full_jacobian
from .lines import stacked_system
from .priors import prior_rows
from .problem import DISTORTION, Problem
from .residuals import columns, project_points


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


def sigma(camera, problem: Problem) -> Sigma | None:
    """The parameters' standard deviations at `camera`, or None without redundancy (2m <= n)."""
    free = list(problem.free)
    if problem.lined:
        return _sigma_lines(camera, problem)
    dof = problem.redundancy
    if dof <= 0 or not free:
        return None
    active = problem.active
    Pa, Ta, wa = problem.points[active], problem.targets[active], problem.weights[active]
    X = camera.to_camera(Pa)
    if not camera.orthographic and np.any(X[:, 2] <= 0):
        return None
    if camera.orthographic:
        J = full_jacobian(X, camera.rotation_matrix, camera.focal, camera.aspect, True, 9)
    else:  # through the lens, with the distortion's columns (core.residuals)
        pr = project_points(Pa, camera.rotation_matrix, camera.position, camera.focal, camera.principal_point,
                            camera.aspect, camera.distortion, jacobian=True)  # fmt: skip
        J = pr.J.reshape(2 * len(Pa), -1)
    J = J[:, free]
    rw = np.repeat(wa, 2)
    r = (camera.project(Pa) - Ta).reshape(-1) * rw
    Jw = J * rw[:, None]
    if problem.priors:  # their rows are in sigmas already (core.priors)
        r_p, J_p = prior_rows(problem.priors, camera.focal, camera.rotation_matrix, columns(camera.distortion))
        r, Jw = np.concatenate([r, r_p]), np.vstack([Jw, J_p[:, free]])
    s2 = float(r @ r) / dof  # the residual variance per weighted coordinate
    # Covariance of the estimate: s^2 (J^T W^2 J)^-1, through the SVD for a rank-deficient J.
    U, s, Vt = np.linalg.svd(Jw, full_matrices=False)
    keep = s > 1e-10 * s[0]
    if not np.all(keep) and not camera.orthographic:
        return None
    # An orthographic view cannot see the distance along its axis: that direction is left out
    # (the pseudo-inverse), so the position's standard deviation is the one across the view.
    cov = (Vt[keep].T / (s[keep] ** 2)) @ Vt[keep] * s2
    names = camera.distortion.names if camera.distortion is not None else ()
    var = np.zeros(DISTORTION + len(names))
    var[free] = np.clip(np.diag(cov), 0.0, None)
    sd = np.sqrt(var)
    rotation = math.degrees(math.sqrt(float(var[4:7].sum())))
    solved = {names[c - DISTORTION]: float(sd[c]) for c in free if c >= DISTORTION}
    return Sigma(float(sd[0]), sd[1:4].copy(), rotation, sd[7:9].copy(), dof, solved)


def _sigma_lines(camera, problem: Problem) -> Sigma | None:
    """sigma() with line pins (core.lines): J and r stacked over points, edges and directions.
    A free parameter no pin sees (the position, with direction pins alone) has an infinite
    standard deviation and takes no degree of freedom."""
    J, r, equations = stacked_system(problem, camera)
    if J is None:
        return None
    if problem.priors:
        r_p, J_p = prior_rows(problem.priors, camera.focal, camera.rotation_matrix, J.shape[1])
        J, r, equations = np.vstack([J, J_p]), np.concatenate([r, r_p]), equations + len(r_p)
    free = list(problem.free)
    J = J[:, free]
    seen = np.abs(J).max(axis=0) > 0.0
    dof = equations - int(np.count_nonzero(seen))
    if dof <= 0 or not seen.any():
        return None
    U, s, Vt = np.linalg.svd(J[:, seen], full_matrices=False)
    if not np.all(s > 1e-10 * s[0]):
        return None
    cov = (Vt.T / s**2) @ Vt * (float(r @ r) / dof)
    names = camera.distortion.names if camera.distortion is not None else ()
    var = np.zeros(DISTORTION + len(names))
    cols = np.array(free)
    var[cols[seen]] = np.clip(np.diag(cov), 0.0, None)
    var[cols[~seen]] = np.inf
    sd = np.sqrt(var)
    rotation = math.degrees(math.sqrt(float(var[4:7].sum())))
    solved = {names[c - DISTORTION]: float(sd[c]) for c in free if c >= DISTORTION}
    return Sigma(float(sd[0]), sd[1:4].copy(), rotation, sd[7:9].copy(), dof, solved)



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
