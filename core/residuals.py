"""The point pins' residual kind: each pin's projection (core.projection, through the lens) minus
its target, in pixels, two rows per pin; their Jacobian is the projection's. Registered in
core.kinds.
"""

from __future__ import annotations

import numpy as np

from .blocks import BASE  # noqa: F401 (core.residuals' name for the layout's first coefficient column)
from .projection import Projection, project_points  # noqa: F401 (the projection, as core.residuals named it)

NAME = "point"
EQUATIONS = 2  # per pin: u and v


def present(problem) -> bool:
    return len(problem.points) > 0


def world(problem) -> np.ndarray:
    """What the kind needs projected: the pins' points."""
    return problem.points


def weights(problem) -> np.ndarray:
    return problem.weights


def count(problem) -> int:
    return problem.m


def counted(problem) -> np.ndarray:
    """Which of its world points count (for the pins behind the camera)."""
    return problem.active


def rows(problem, view, pixels, J, context=None) -> tuple:
    """(r (2m,), J (2m, width) or None) from the pins' projection (pixels (m, 2), J (m, 2, width)
    or None): F(x) = V_P(x) - H_0 (Sec. 4.2), u and v of each pin."""
    return (pixels - problem.targets).reshape(-1), None if J is None else J.reshape(-1, J.shape[2])


def prepare(problem, camera):
    return None


def errors(problem, camera) -> np.ndarray:
    """(m,) each pin's distance from its target in pixels at `camera` (inf at or behind it)."""
    P = problem.points
    e = np.full(len(P), np.inf)
    X = camera.to_camera(P)
    ok = np.ones(len(P), bool) if camera.orthographic else X[:, 2] > 0.0
    if ok.any():
        e[ok] = np.hypot(*(camera.project(P[ok]) - problem.targets[ok]).T)
    return e


def reweighted(problem, w):
    """The problem with the pins weighed by w (0: left out)."""
    return problem.with_weights(w)
