"""Warnings for pin sets with line pins (issue 12): what edge and direction pins, with the point
pins, cannot determine. The point-pin checks of core.diagnostics, counted over every kind of pin,
and the line pins' own: parallel_lines, position_unconstrained, focal_undetermined."""

from __future__ import annotations

import numpy as np

from . import diagnostics
from .diagnostics import (
    COLLINEAR,
    FOCAL_UNDETERMINED,
    POSITION_UNCONSTRAINED,
    TOO_FEW_POINTS,
    Warning,
    on_one_line,
    prior_warnings,
)
from .problem import Problem, make_problem
from .vanishing import focal_and_centre, focal_from_vanishing_points, vanishing_points


def diagnose_lines(problem: Problem, camera, pins_alone=None) -> list[Warning]:
    """diagnose_problem for a Problem with line pins."""
    out = []
    locked = problem.locked
    m = len(np.unique(problem.points[problem.active], axis=0))
    k, j = problem.line_counts
    seen_in_3d = m + k > 0
    free = len(problem.free) - (3 if not seen_in_3d and "position" not in locked else 0)
    equations = 2 * m + 2 * k + j + len(problem.priors)
    if equations < free:
        out.append(
            Warning(
                TOO_FEW_POINTS,
                f"too few pins and lines to fix the camera: they set {equations} of the {free} values it needs "
                "(2 for each point or edge, 1 for each direction segment), so it moves as little as it can; "
                "add pins or lines, or lock what you know",
            )
        )
    if not seen_in_3d and "position" not in locked:
        out.append(
            Warning(
                POSITION_UNCONSTRAINED,
                "only direction pins: they fix the rotation and the lens, not where the camera is, so its "
                "position stays where it was; pin a point (two for the scale) or an edge",
            )
        )
    if on_one_line(problem.world_points):
        out.append(
            Warning(
                COLLINEAR,
                "the pinned points and edges lie on one line in the scene, which leaves the camera free to "
                "turn about it: pin something off that line",
            )
        )
    if problem.directions:
        dirs, segments, w = problem.directions
        vps, parallel = vanishing_points(dirs, segments, w)
        out += parallel
        if not seen_in_3d and "focal" not in locked and "focal" not in problem.priors:
            if "principal_point" in locked:
                found = focal_from_vanishing_points(vps, camera.principal_point, camera.aspect)
            else:
                found = focal_and_centre(vps, camera.aspect)
            if found is None:
                out.append(
                    Warning(
                        FOCAL_UNDETERMINED,
                        "the direction pins leave the focal length undetermined (they need two orthogonal "
                        "directions whose segments meet in the image, three with the principal point free): it "
                        "stays near the start; lock it or add lines",
                    )
                )
    return out + prior_warnings(problem, camera, pins_alone)


def diagnose(points, targets, camera, *, weights=None, lock=(), solve_principal_point=False, edges=None,
             directions=None, edge_weights=None, direction_weights=None) -> list[Warning]:  # fmt: skip
    """core.diagnose with line pins too (edges, directions and their weights as core.solve takes
    them): what the active pins cannot determine, before a solve. Without line pins it is
    core.diagnostics.diagnose."""
    if edges is None and directions is None:
        return diagnostics.diagnose(points, targets, camera, weights=weights, lock=lock,
                                    solve_principal_point=solve_principal_point)  # fmt: skip
    problem = make_problem(points, targets, weights, lock, None, solve_principal_point, edges=edges,
                           directions=directions, edge_weights=edge_weights,
                           direction_weights=direction_weights)  # fmt: skip
    return diagnose_lines(problem, camera)
