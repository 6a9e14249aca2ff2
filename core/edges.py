"""The edge pins' residual kind (issue 12): a 3D segment and an image line through two pixel
points; each projected endpoint's signed perpendicular distance from the infinite image line is a
residual (notes, "Line Basics": l = p1 x p2, l . p the distance for a unit normal), two rows per
pin. The Jacobian is the chain rule through the one projection, n^T d(uv)/d(parameters) (analytic,
core.projection's). Registered in core.kinds.
"""

from __future__ import annotations

import numpy as np

from .lines import edge_distances, edge_lines

NAME = "edge"
EQUATIONS = 2  # per pin: its two endpoints


def present(problem) -> bool:
    return bool(problem.edges)


def world(problem) -> np.ndarray:
    """What the kind needs projected: each pin's two endpoints, (2k, 3)."""
    return problem.edges[0].reshape(-1, 3) if problem.edges else np.zeros((0, 3))


def weights(problem) -> np.ndarray:
    return problem.edges[2] if problem.edges else np.zeros(0)


def count(problem) -> int:
    return problem.line_counts[0] if problem.edges else 0


def line_rows(problem) -> tuple:
    """(normals (2k, 2), offsets (2k,), active (2k,)) of the pins' rows (each endpoint's line), once per problem."""
    cached = problem.__dict__.get("_edge_rows")
    if cached is None:
        L = edge_lines(problem)
        on = np.repeat(problem.edges[2] > 0.0, 2)
        cached = problem.__dict__["_edge_rows"] = (np.repeat(L[:, :2], 2, axis=0), np.repeat(L[:, 2], 2), on)
    return cached


def counted(problem) -> np.ndarray:
    """Which of its world points (the endpoints) count."""
    return line_rows(problem)[2]


def rows(problem, view, pixels, J, context=None) -> tuple:
    """(r (2k,), J (2k, width) or None): r = n . uv + c for the projected endpoints uv (each
    endpoint's row takes its edge's normal; the chain rule for J)."""
    n, c, _ = line_rows(problem)
    r = np.einsum("ij,ij->i", n, pixels)
    r += c
    return r, None if J is None else np.einsum("ij,ijp->ip", n, J)


def prepare(problem, camera):
    return None


def errors(problem, camera) -> np.ndarray:
    """(k,) each pin's larger endpoint distance from its line in pixels at `camera` (inf when an
    endpoint is at or behind it)."""
    if not problem.edges:
        return np.zeros(0)
    ends = problem.edges[0]
    depth = camera.to_camera(ends.reshape(-1, 3))[:, 2].reshape(-1, 2)
    d = np.abs(edge_distances(camera, ends, problem.edges[1])).max(axis=1)
    return np.where((depth > 0.0).all(axis=1), d, np.inf)


def reweighted(problem, w):
    return problem.with_line_weights(edge_weights=w)
