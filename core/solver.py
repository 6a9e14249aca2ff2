"""Through-the-lens solving, the public entry point: core.solve checks its arguments into a
Problem and hands it to the restart policy (core.restart) or to RANSAC (core.robust).

Import graph (one way): blocks, quaternion, jacobian -> projection -> camera, problem, lines, the
residual kinds (residuals, edges, directions, priors) -> kinds, damped -> diagnostics, uncertainty ->
solution -> newton -> refine -> start -> restart -> robust -> solver; robust also takes the minimal
solvers (p3p; p4pf on quadrics; homography), the RANSAC driver (ransac) and the reclassification
(reclassify, which views shares).
"""

from __future__ import annotations

import dataclasses

from .camera import Camera
from .problem import PARAMETERS, make_problem
from .refine import refine
from .restart import solve_problem
from .robust import robust_solve
from .solution import Solution
from .uncertainty import FocalSpread, prior_estimates
from .uncertainty import focal_spread as _focal_spread

__all__ = ["PARAMETERS", "FocalSpread", "Solution", "solve", "focal_spread"]


def solve(
    points,
    targets,
    camera: Camera,
    *,
    weights=None,
    lock=(),
    stiffness=None,
    solve_principal_point: bool = False,
    solve_distortion=(),
    edges=None,
    directions=None,
    edge_weights=None,
    direction_weights=None,
    priors=None,
    initialize: bool = False,
    restart: bool = True,
    restart_rms: float = 4.0,
    robust: bool = False,
    threshold: float = 8.0,
    max_iterations: int = 100,
    tolerance: float = 1e-12,
) -> Solution:
    """Solve focal, position and rotation so the points project onto their targets.

    points: (m, 3) world coordinates; targets: (m, 2) pixels; camera: the start (its principal
        point, aspect and projection are kept; locked parameters are taken from it).
    weights: (m,) per-point row weights >= 0 (Sec. 5.2: rows scaled by the weight).
    lock: any of "focal", "position", "rotation", "principal_point", held exactly (the principal
        point is held anyway unless solve_principal_point).
    stiffness: per-parameter column weights (Sec. 5.2), a mapping with keys from PARAMETERS or a
        sequence in that order; higher means that parameter changes less. Focal and principal
        point are measured relative to the start focal, position relative to the distance to the
        points, rotation in radians, so stiffness 1 treats 10% of focal, 10% of distance and
        0.1 rad alike.
    solve_principal_point: also solve the principal point (cx, cy).
    solve_distortion: names of coefficients of the camera's lens distortion model to solve with
        the rest, e.g. ("k1",) or ("k1", "k2") (core.distortion.MODELS); the others stay as the
        camera has them. lock "distortion" holds every coefficient; stiffness "distortion" weighs
        them (a change of 0.1 in a coefficient counts like 10% of focal). Pins are always fitted
        through the camera's distortion: targets are positions in the image as the lens made it.
    edges: edge pins (issue 12), a pair (ends (k, 2, 3) world endpoints, lines (k, 2, 2) two pixel
        points on each image line): each projected endpoint's distance from its infinite image
        line is a residual (core.lines). directions: direction pins, a pair (dirs (j, 3) world
        directions, segments (j, 2, 2) pixel endpoints, one row per segment, the direction repeated
        for segments along one axis): each endpoint's distance from the line through its segment's
        midpoint and the direction's vanishing point. edge_weights (k,), direction_weights (j,):
        their row weights, as `weights` for points. With line pins `points` may be empty; they are
        solved with the point pins in one least-squares problem (core.newton); Solution then has
        edge_residuals and direction_residuals. Perspective cameras only.
    priors: what is known of the camera, softly (core.priors): {"focal": (f0 px, sigma px),
        "roll": (roll0 rad, sigma rad)}, each a residual (value - prior) / sigma weighed like a
        pin's pixel of 1 px standard deviation. rms and residuals stay the pins' own; a prior more
        than 3 sigma (its own and the pins' combined) from what the pins alone say (a solve without
        the priors, Solution.pins_alone; with restart False, the solved value) is a warning
        (focal_prior_disagrees, ...).
    initialize: start from `core.initialize` (the correspondences alone), not from camera.
    restart: a one-off solve (the default): also refine from the start computed from the pins
        alone (`initialize`) whenever they allow one (enough pins for it and more equations than
        free parameters) and keep the better optimum (when both fit exactly, the given start's);
        Solution.start says which won. False: a warm start (a drag's steps, an animation's later
        frames), refined from `camera` only. restart_rms is accepted and no longer used.
    robust: RANSAC over minimal sets, then refinement on the inliers (errors below threshold px).
    Raises ValueError for bad input. Never returns NaN: when it cannot converge it returns its
    best iterate with converged=False.
    """
    if not isinstance(camera, Camera):
        raise ValueError("camera must be a core.Camera")
    names = camera.distortion.names if camera.distortion is not None else ()
    problem = make_problem(points, targets, weights, lock, stiffness, solve_principal_point, solve_distortion, names,
                           edges, directions, edge_weights, direction_weights, priors)  # fmt: skip
    if problem.lined and camera.orthographic:
        raise ValueError("edge and direction pins need a perspective camera")
    if problem.priors and camera.orthographic:
        raise ValueError("priors need a perspective camera")
    max_iterations = int(max_iterations)
    if max_iterations < 0:
        raise ValueError("max_iterations must be >= 0")
    options = dict(
        initialize=initialize, restart=restart, restart_rms=restart_rms, max_iterations=max_iterations,
        tolerance=tolerance,
    )  # fmt: skip
    if robust:
        sol = robust_solve(problem, camera, float(threshold), **options)
    else:
        sol = solve_problem(problem, camera, **options)
    # A one-off solve judges its priors against the pins alone; a warm one (a drag's step) keeps its speed.
    return _with_pins_alone(sol, max_iterations, tolerance) if problem.priors and restart else sol


def _with_pins_alone(sol: Solution, max_iterations: int, tolerance: float) -> Solution:
    """sol with what its pins alone say of the priors' parameters (Solution.pins_alone): the same
    problem (the same pins, inliers when robust) without the priors, refined from the solved camera,
    and its covariance carried through each prior's row (core.uncertainty.prior_estimates)."""
    problem = sol.problem
    if problem is None or sol.degenerate is not None:
        return sol
    bare = dataclasses.replace(problem, priors={})
    try:
        alone = refine(bare, sol.camera, max_iterations, tolerance)
    except ValueError:
        return sol
    if not alone.converged or alone.behind:
        return sol.replace(pins_alone={})
    return sol.replace(pins_alone=prior_estimates(alone.camera, bare, problem.priors))


def focal_spread(
    points,
    targets,
    camera: Camera,
    *,
    noise: float = 1.0,
    weights=None,
    lock=(),
    stiffness=None,
    solve_principal_point: bool = False,
    solve_distortion=(),
    edges=None,
    directions=None,
    edge_weights=None,
    direction_weights=None,
    priors=None,
) -> FocalSpread:
    """How well the pins determine the focal length at `camera`, with solve()'s arguments: the focal's
    standard deviation in pixels when every pin coordinate carries `noise` pixels of noise, and the
    redundancy (core.uncertainty.focal_spread; sigma inf when the pins cannot determine it, 0 when it
    is locked). Perspective cameras; raises ValueError for bad input as solve() does."""
    if not isinstance(camera, Camera):
        raise ValueError("camera must be a core.Camera")
    names = camera.distortion.names if camera.distortion is not None else ()
    problem = make_problem(points, targets, weights, lock, stiffness, solve_principal_point, solve_distortion, names,
                           edges, directions, edge_weights, direction_weights, priors)  # fmt: skip
    return _focal_spread(camera, problem, float(noise))
