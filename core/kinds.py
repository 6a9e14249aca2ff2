"""The residual kinds and how a solve stacks them: one registry, one interface.

A kind is a module (core.residuals: point pins; core.edges: edge pins; core.directions: direction
pins; core.priors: priors; the joint solve's smoothing is core.smoothing) with
    NAME, EQUATIONS         its name, and the independent equations of one item (a minimal
                            sample for RANSAC is items whose equations reach the unknowns);
    world(problem)          the world points it needs projected (core.projection: one projection
                            of every kind's points per evaluation), (N, 3), maybe none;
    present(problem)        does the problem have items of the kind;
    weights(problem), count(problem)   its items' weights and how many count;
    prepare(problem, camera)           what it holds through one refinement (direction segments
                            with the start's lens taken out), or None;
    counted(problem)        which of its world points count (for the pins behind the camera);
    rows(problem, view, pixels, J, context) -> (r, J): its residual rows (unweighted) from the
                            projection of its world points, and their Jacobian over one view's
                            columns (core.blocks' layout; None unless view.jacobian);
    errors(problem, camera) each item's error, in pixels (a prior's in its sigmas);
    reweighted(problem, w)  the problem with its items weighed by w (RANSAC's inliers).
Adding a kind is adding its module and registering it in KINDS (and, for now, its data in
core.problem.Problem; see the README's engine notes).
"""

from __future__ import annotations

import math

import numpy as np

from . import directions, edges, priors, residuals
from .blocks import width
from .projection import project_points

KINDS = (residuals, edges, directions, priors)  # one view's kinds, in the order their rows stack


class View:
    """One view's camera as the kinds evaluate it: focal, R, C, principal point, aspect, lens (a
    core.Distortion or None), floor (a depth at or below counts as behind), jacobian (are the
    Jacobian's rows wanted), width (its columns, core.blocks.width), coefficients (are the lens's
    coefficients' columns read: False leaves them zero)."""

    __slots__ = ("f", "R", "C", "pp", "aspect", "lens", "floor", "jacobian", "width", "coefficients")

    def __init__(self, f, R, C, pp, aspect, lens, floor, jacobian, coefficients=True):
        self.f, self.R, self.C, self.pp, self.aspect, self.lens = f, R, C, pp, aspect, lens
        self.floor, self.jacobian, self.width, self.coefficients = floor, jacobian, width(lens), coefficients


def _plan(problem) -> tuple:
    """(kinds present, the stacked world points, each kind's slice of them, of the rows), once per problem."""
    cached = problem.__dict__.get("_plan")
    if cached is None:
        present = [k for k in KINDS if k.present(problem)]
        worlds = [k.world(problem) for k in present]
        at, slices = 0, []
        for W in worlds:
            slices.append(slice(at, at + len(W)))
            at += len(W)
        stacked = worlds[0] if len(worlds) == 1 else (np.vstack(worlds) if worlds else np.zeros((0, 3)))
        counts = [k.counted(problem) for k in present]
        on = counts[0] if len(counts) == 1 else np.concatenate(counts)
        cached = problem.__dict__["_plan"] = (tuple(present), stacked, tuple(slices), on)
    return cached


def row_weights(problem) -> np.ndarray:
    """The weight of every stacked row (two per point, edge pin and direction segment, one per
    prior at weight 1: its row is in sigmas already), once per problem."""
    cached = problem.__dict__.get("_row_weights")
    if cached is None:
        parts = []
        for k in _plan(problem)[0]:
            w = k.weights(problem)
            parts.append(w if k is priors else np.repeat(w, 2))
        cached = problem.__dict__["_row_weights"] = np.concatenate(parts) if parts else np.zeros(0)
    return cached


def prepare(problem, camera) -> tuple:
    """Each present kind's context for a refinement from `camera`."""
    return tuple(k.prepare(problem, camera) for k in _plan(problem)[0])


def stack(problem, view: View, contexts) -> tuple:
    """(r (rows,) every kind's rows unweighted, J (rows, width) or None, behind, parts: each
    kind's r): one projection of every kind's world points, then each kind's rows."""
    present, world, slices, on = _plan(problem)
    pr = None
    behind = 0
    if len(world):
        pr = project_points(world, view.R, view.C, view.f, view.pp, view.aspect, view.lens, jacobian=view.jacobian,
                            floor=view.floor, coefficients=view.coefficients)  # fmt: skip
        if pr.depth.min() <= view.floor:  # rare: count the points that count
            behind = int(np.count_nonzero(pr.depth[on] <= view.floor))
    if len(present) == 1 and pr is not None:  # one kind (point pins alone): its rows are the stack
        r, J = present[0].rows(problem, view, pr.pixels, pr.J, contexts[0])
        return r, J, behind, (r,)
    rs, Js = [], []
    for kind, where, context in zip(present, slices, contexts, strict=True):
        if pr is not None and where.stop > where.start:
            r, J = kind.rows(problem, view, pr.pixels[where], None if pr.J is None else pr.J[where], context)
        else:
            r, J = kind.rows(problem, view, None, None, context)
        rs.append(r)
        Js.append(J)
    if len(rs) == 1:
        return rs[0], Js[0], behind, rs
    r = np.concatenate(rs)
    J = np.concatenate(Js) if view.jacobian else None
    return r, J, behind, rs


def residuals_of(problem, parts) -> dict:
    """{kind name: its residuals}: the points' (m, 2), the edge pins' (k, 2), the direction
    segments' (j, 2), the priors' (p,), from stack's parts."""
    out = {}
    for kind, r in zip(_plan(problem)[0], parts, strict=True):  # (the plan's first item: the kinds)
        out[kind.NAME] = r if kind is priors else r.reshape(-1, 2)
    if residuals.NAME not in out:
        out[residuals.NAME] = np.zeros((0, 2))
    return out


def pin_rms(problem, found: dict) -> float:
    """rms over every item of a pin kind that counts: points (|residual|^2), edge pins and direction
    segments (d_1^2 + d_2^2 each)."""
    total, count = 0.0, 0
    for kind in _plan(problem)[0]:
        if kind is priors:
            continue
        r = found[kind.NAME]
        w = kind.weights(problem)
        on = w > 0.0
        r = r if on.all() else r[on]
        total += float(np.einsum("ij,ij->", r, r))
        count += len(r)
    return math.sqrt(total / count) if count else 0.0


def pin_errors(problem, camera) -> dict:
    """{kind name: (n,) each item's error in pixels at `camera`} for the pin kinds present
    (RANSAC's scores: inf for an item at or behind the camera)."""
    return {k.NAME: k.errors(problem, camera) for k in _plan(problem)[0] if k is not priors}


def reweighted(problem, weights: dict):
    """The problem with each named kind's items weighed by weights[name] (RANSAC's inliers)."""
    by_name = {k.NAME: k for k in KINDS}
    for name, w in weights.items():
        problem = by_name[name].reweighted(problem, w)
    return problem
