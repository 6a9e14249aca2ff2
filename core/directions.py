"""The direction pins' residual kind (issue 12): a world direction and an image segment along it;
the signed distances of the segment's two endpoints from the line through its midpoint and the
direction's vanishing point v = K R d (notes, "Image Center using Vanishing Points"), taken
homogeneous (l = m x v) so a vanishing point at infinity is no special case. Two rows per segment
(opposite: one equation); the Jacobian is analytic (core.lines.direction_block). The segments are
held with the start's lens taken out through a refinement (`prepare`). Registered in core.kinds.
"""

from __future__ import annotations

import numpy as np

from .lines import direction_block, held_segments

NAME = "direction"
EQUATIONS = 1  # per segment: its two residuals are opposite


def present(problem) -> bool:
    return bool(problem.directions)


def world(problem) -> np.ndarray:
    """Nothing to project: the kind sees directions, not points."""
    return np.zeros((0, 3))


def weights(problem) -> np.ndarray:
    return problem.directions[2] if problem.directions else np.zeros(0)


def count(problem) -> int:
    return problem.line_counts[1] if problem.directions else 0


def prepare(problem, camera):
    """The segments with `camera`'s lens taken out, held through a refinement (core.lines)."""
    return held_segments(problem, camera)


def counted(problem) -> np.ndarray:
    return np.zeros(0, bool)


def rows(problem, view, pixels, J, context=None) -> tuple:
    """(r (2j,), J (2j, width) or None)."""
    r, Jd = direction_block(problem.directions[0], context, view.R, view.f, view.pp, view.aspect, view.width,
                            view.jacobian)  # fmt: skip
    return r.reshape(-1), None if Jd is None else Jd.reshape(-1, view.width)


def errors(problem, camera) -> np.ndarray:
    """(j,) each segment's larger endpoint distance in pixels at `camera`."""
    if not problem.directions:
        return np.zeros(0)
    held = held_segments(problem, camera)
    R, f, pp, a = camera.rotation_matrix, camera.focal, camera.principal_point, camera.aspect
    return np.abs(direction_block(problem.directions[0], held, R, f, pp, a, 9, False)[0]).max(axis=1)


def reweighted(problem, w):
    return problem.with_line_weights(direction_weights=w)
