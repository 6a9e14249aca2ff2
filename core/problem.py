"""The problem every solving step works on: the pins (points, targets, weights), what is locked,
the stiffness of what is free, and the free columns of the Jacobian. Plain data, no solving.

The columns of the Jacobian are core.blocks' layout (one view: its lens and its pose); `free` is
the problem's unknowns in that layout and `layout` where each free parameter is among them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .blocks import BASE, COLUMNS, PARAMETERS, Layout, parameter_columns  # noqa: F401 (COLUMNS: kept here too)
from .priors import check_priors


class _lazy:
    """A value computed from a frozen instance on first use and kept in its __dict__ (like
    functools.cached_property, without its lock: a problem is not shared between threads)."""

    def __init__(self, fn):
        self.fn, self.name, self.__doc__ = fn, fn.__name__, fn.__doc__

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


@dataclass(frozen=True)
class Problem:
    """points (m, 3) world; targets (m, 2) pixels; weights (m,) row weights >= 0 (Sec. 5.2), the
    pins with weight 0 are left out; locked: the names of PARAMETERS held exactly; stiffness: the
    column weight of each of PARAMETERS (Sec. 5.2); distortion_columns: which coefficients of the
    camera's distortion model are solved (indices in the model's order); edges: () or (ends
    (k, 2, 3) world, lines (k, 2, 2) two pixel points on each image line, weights (k,)) and
    directions: () or (dirs (j, 3) world, segments (j, 2, 2) pixels, weights (j,)), the line pins
    of issue 12 (core.lines; points may then be empty); priors: {name: (value, sigma)}, soft
    constraints (core.priors). free and active are derived."""

    points: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    locked: frozenset = frozenset({"principal_point"})
    stiffness: Mapping = field(default_factory=lambda: dict.fromkeys(PARAMETERS, 1.0))
    distortion_columns: tuple = ()
    edges: tuple = ()
    directions: tuple = ()
    priors: Mapping = field(default_factory=dict)
    free: tuple = field(init=False)
    active: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "locked", frozenset(self.locked))
        free = parameter_columns(set(PARAMETERS) - self.locked, self.distortion_columns)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "active", self.weights > 0.0)

    @_lazy
    def m(self) -> int:
        """How many pins count (weight > 0)."""
        return int(np.count_nonzero(self.active))

    @property
    def general(self) -> bool:
        """Does the problem need the general refinement (core.newton): lens coefficients solved, or line pins."""
        return self.lined or bool(self.priors) or any(c >= BASE for c in self.free)

    @property
    def lined(self) -> bool:
        """Has the problem edge or direction pins."""
        return bool(self.edges) or bool(self.directions)

    @_lazy
    def line_counts(self) -> tuple:
        """(edge pins, direction segments) that count (weight > 0)."""
        k = int(np.count_nonzero(self.edges[2] > 0.0)) if self.edges else 0
        j = int(np.count_nonzero(self.directions[2] > 0.0)) if self.directions else 0
        return k, j

    @property
    def redundancy(self) -> int:
        """Equations minus free parameters: 2m - n (Sec. 5.1; <= 0 is under- or exactly determined);
        an edge pin adds 2 equations, a direction segment 1 (its two residuals are opposite)."""
        if not self.lined:
            return 2 * self.m + len(self.priors) - len(self.free)
        k, j = self.line_counts
        return 2 * self.m + 2 * k + j + len(self.priors) - len(self.free)

    @_lazy
    def layout(self) -> Layout:
        """Where each free parameter is among the unknowns (core.blocks)."""
        return Layout(self.free)

    @_lazy
    def residual_rows(self) -> int:
        """The residual rows of the pins that count: two per point, two per edge pin, two per
        direction segment (the one number a cost "zero to the arithmetic" is counted over)."""
        k, j = self.line_counts if self.lined else (0, 0)
        return 2 * (self.m + k + j)

    @property
    def residual_rows_all(self) -> int:
        """The rows of every pin, counted or not (two per point, edge pin and direction segment)."""
        return 2 * (len(self.points) + (len(self.edges[0]) if self.edges else 0)
                    + (len(self.directions[0]) if self.directions else 0))  # fmt: skip

    @_lazy
    def active_points(self) -> np.ndarray:
        """(m, 3) the points of the pins that count (read only: it may be the points array itself)."""
        return self.points if self.m == len(self.points) else self.points[self.active]

    @_lazy
    def active_targets(self) -> np.ndarray:
        """(m, 2) the targets of the pins that count (read only: it may be the targets array itself)."""
        return self.targets if self.m == len(self.targets) else self.targets[self.active]

    @_lazy
    def world_points(self) -> np.ndarray:
        """(n, 3) the active points and the active edge pins' endpoints: what the camera sees in 3D
        (read only: it may be the points array itself)."""
        Pa = self.active_points
        if not self.edges:
            return Pa
        ends, _, w = self.edges
        ends = ends if self.line_counts[0] == len(ends) else ends[w > 0.0]
        return np.vstack([Pa, ends.reshape(-1, 3)])

    @_lazy
    def image_points(self) -> np.ndarray:
        """(n, 2) the active targets and the pixel points of the active line pins."""
        parts = [self.active_targets]
        for pins, on in zip((self.edges, self.directions), self.line_counts, strict=True):
            if pins:
                parts.append((pins[1] if on == len(pins[1]) else pins[1][pins[2] > 0.0]).reshape(-1, 2))
        return np.vstack(parts)

    # What every refinement of this problem reuses, computed on first use.

    @_lazy
    def uniform(self) -> bool:
        """All weights equal (then they do not change the least-squares solution)."""
        w = self.weights
        if self.lined:
            w = np.concatenate([w] + [pins[2] for pins in (self.edges, self.directions) if pins])
        return bool((w == w[0]).all())

    @_lazy
    def row_weights(self) -> np.ndarray:
        """The weight of every residual row: u, v of each point, then the two of each edge pin,
        then the two of each direction segment."""
        parts = [np.repeat(self.weights, 2)]
        for pins in (self.edges, self.directions):
            if pins:
                parts.append(np.repeat(pins[2], 2))
        return np.concatenate(parts)

    @_lazy
    def homogeneous(self) -> np.ndarray:
        """(m, 4) the points with a 1 appended."""
        P1 = np.empty((len(self.points), 4))
        P1[:, :3] = self.points
        P1[:, 3] = 1.0
        return P1

    @property
    def extent(self) -> float:
        """The largest absolute coordinate of an active target, pixels (the scale of the image's round-off)."""
        return self.target_box[1]

    @_lazy
    def largest_weight(self) -> float:
        if not self.lined:
            return float(self.weights.max())
        return max(float(w.max()) for w in [self.weights] + [pins[2] for pins in (self.edges, self.directions) if pins]
                   if len(w))  # fmt: skip

    @_lazy
    def spread(self) -> float:
        """rms distance of the active points from their centroid."""
        Pa = self.points[self.active]
        d = (Pa - Pa.mean(axis=0)).reshape(-1)
        return math.sqrt(float(d @ d) / len(Pa))

    @_lazy
    def extent_3d(self) -> tuple:
        """(the diagonal of the active points' bounding box, its centre): their extent (with line
        pins, of the edges' endpoints too; (0, origin) when nothing in 3D is pinned)."""
        Pa = self.active_points
        if self.lined:
            Pa = self.world_points
            if not len(Pa):
                return 0.0, (0.0, 0.0, 0.0)
        (x1, y1, z1), (x0, y0, z0) = _column_range(Pa)
        diagonal = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)
        return diagonal, (0.5 * (x1 + x0), 0.5 * (y1 + y0), 0.5 * (z1 + z0))

    @_lazy
    def target_box(self) -> tuple:
        """(half the diagonal of the active targets' bounding box: their spread, pixels; the
        largest absolute coordinate among them)."""
        Ta = self.active_targets
        if self.lined:
            Ta = self.image_points
        (u1, v1), (u0, v0) = _column_range(Ta)
        return 0.5 * math.hypot(u1 - u0, v1 - v0), max(u1, v1, -u0, -v0)

    @_lazy
    def target_spread(self) -> float:
        """rms distance of the active targets from their centroid, pixels."""
        Ta = self.active_targets
        if self.lined:
            Ta = self.image_points
        n = len(Ta)
        d = (Ta - (np.ones(n) @ Ta) / n).ravel()
        with np.errstate(over="ignore", invalid="ignore"):
            v = float(d @ d) / n
        return math.sqrt(v) if math.isfinite(v) else math.inf

    def rms_distance(self, position) -> float:
        """rms distance of the active points from `position` (1 when they are all on it; with line
        pins, of the edges' endpoints too, and 1 when nothing in 3D is pinned)."""
        if self.lined:
            d = (self.world_points - position).ravel()
            return math.sqrt(float(d @ d) / max(len(d) // 3, 1)) or 1.0
        d = (self.active_points - np.array(position, dtype=float)).ravel()
        return math.sqrt(float(d.dot(d)) / (len(d) // 3)) or 1.0

    def offset(self, principal_point) -> np.ndarray:
        """(m, 2) the principal point minus the targets."""
        return np.subtract(principal_point, self.targets)

    def with_weights(self, weights) -> Problem:
        """The same problem with other row weights (e.g. 0 for the pins left out)."""
        return self._with(self.points, self.targets, np.asarray(weights, dtype=float))

    def _with(self, points, targets, weights) -> Problem:
        """The same problem on other point pins (RANSAC's hot path: no dataclasses.replace)."""
        return Problem(points, targets, weights, self.locked, self.stiffness, self.distortion_columns, self.edges,
                       self.directions, self.priors)  # fmt: skip

    def with_line_weights(self, edge_weights=None, direction_weights=None) -> Problem:
        """The same problem with other weights on its edge and direction pins (None: as they are)."""
        edges, directions = self.edges, self.directions
        if edge_weights is not None and edges:
            edges = (edges[0], edges[1], np.asarray(edge_weights, dtype=float))
        if direction_weights is not None and directions:
            directions = (directions[0], directions[1], np.asarray(direction_weights, dtype=float))
        return dataclasses.replace(self, edges=edges, directions=directions)

    def subset(self, index) -> Problem:
        """The problem on some of the pins (an index or a mask into them)."""
        return self._with(self.points[index], self.targets[index], self.weights[index])


def _column_range(A) -> tuple:
    """(the largest, the smallest) value of each column of A, as lists (over the rows of a
    contiguous A^T for a tall A: numpy's reduction over axis 0 of a narrow array is slow)."""
    if len(A) <= 32:
        return np.maximum.reduce(A, axis=0).tolist(), np.minimum.reduce(A, axis=0).tolist()
    columns = np.ascontiguousarray(A.T)
    return columns.max(axis=1).tolist(), columns.min(axis=1).tolist()


def make_problem(points, targets, weights=None, lock=(), stiffness=None, solve_principal_point=False,
                 solve_distortion=(), distortion_names=(), edges=None, directions=None, edge_weights=None,
                 direction_weights=None, priors=None) -> Problem:  # fmt: skip
    """A Problem from solve()'s arguments, checked: raises ValueError saying what is wrong.
    solve_distortion: names of the coefficients to solve among distortion_names, the camera's
    model's (core.distortion.MODELS). edges (ends, lines), directions (dirs, segments) and their
    weights: the line pins (points may then be empty). priors: core.priors."""
    if edges is not None or directions is not None:
        problem = _lined_problem(points, targets, weights, lock, stiffness, solve_principal_point, solve_distortion,
                                 distortion_names, edges, directions, edge_weights, direction_weights)  # fmt: skip
        problem = dataclasses.replace(problem, priors=check_priors(priors)) if priors else problem
        if weights is None and edge_weights is None and direction_weights is None:  # every pin counts, with weight 1
            E, D = problem.edges, problem.directions
            problem.__dict__.update(uniform=True, largest_weight=1.0, m=len(problem.points),
                                    line_counts=(len(E[0]) if E else 0, len(D[0]) if D else 0))  # fmt: skip
        return problem
    P, T, w = check_arrays(points, targets, weights)
    locked = check_lock(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    columns = check_distortion(solve_distortion, distortion_names)
    problem = Problem(P, T, w, frozenset(locked), check_stiffness(stiffness), columns, priors=check_priors(priors))
    if weights is None:  # known without looking: every pin counts, with weight 1
        problem.__dict__.update(uniform=True, largest_weight=1.0, m=len(P))
    return problem


def _lined_problem(points, targets, weights, lock, stiffness, solve_principal_point, solve_distortion,
                   distortion_names, edges, directions, edge_weights, direction_weights) -> Problem:  # fmt: skip
    """make_problem with line pins: every kind may be empty, but something must count."""
    P = np.zeros((0, 3)) if points is None or len(points) == 0 else _as_array(points, "points", 3)
    T = np.zeros((0, 2)) if targets is None or len(targets) == 0 else _as_array(targets, "targets", 2)
    if len(P) != len(T):
        raise ValueError(f"points and targets must match: {len(P)} points but {len(T)} targets")
    w = _check_weights(weights, len(P), "weights", "point")
    E = () if edges is None else _line_pins(edges, edge_weights, "edges", (2, 3))
    D = () if directions is None else _line_pins(directions, direction_weights, "directions", (3,))
    if not ((w > 0).any() or (E and (E[2] > 0).any()) or (D and (D[2] > 0).any())):
        raise ValueError("nothing counts: at least one point, edge or direction pin must have a weight above 0")
    locked = check_lock(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    columns = check_distortion(solve_distortion, distortion_names)
    return Problem(P, T, w, frozenset(locked), check_stiffness(stiffness), columns, E, D)


def _line_pins(value, weights, name, shape) -> tuple:
    """(3D part, (n, 2, 2) pixel segments, (n,) weights) of an edges or directions argument, checked."""
    try:
        A, S = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair ({'ends, lines' if name == 'edges' else 'dirs, segments'})") from None
    try:
        A, S = np.asarray(A, dtype=float), np.asarray(S, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must hold numbers") from None
    if A.ndim != 1 + len(shape) or A.shape[1:] != shape or S.shape != (len(A), 2, 2):
        raise ValueError(
            f"{name}: the 3D part must be (n, {', '.join(map(str, shape))}) and the segments (n, 2, 2), got "
            f"{A.shape} and {S.shape}"
        )
    if not (np.isfinite(A).all() and np.isfinite(S).all()):
        raise ValueError(f"{name} must be finite")
    seg = S[:, 1] - S[:, 0]
    if not seg.any(axis=1).all():  # (finite: a segment of length 0 has both differences 0)
        bad = int(np.argmin(np.abs(seg).sum(axis=1)))
        raise ValueError(f"{name}: the two pixel points of a row must differ (row {bad})")
    if name == "directions" and not (np.linalg.norm(A, axis=1) > 0.0).all():
        raise ValueError("directions: a direction must not be zero")
    return A, S, _check_weights(weights, len(A), f"{name[:-1]}_weights", name[:-1])


def _check_weights(weights, n, name, what) -> np.ndarray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if w.shape != (n,):
        raise ValueError(f"{name} must hold one number per {what} ({n}), got {w.size}")
    if not np.isfinite(w).all():
        raise ValueError(f"{name} must be finite")
    if (w < 0).any():
        raise ValueError(f"{name} must be >= 0")
    return w


def check_arrays(points, targets, weights):
    P = _as_array(points, "points", 3)
    T = _as_array(targets, "targets", 2)
    if len(P) != len(T):
        raise ValueError(f"points and targets must match: {len(P)} points but {len(T)} targets")
    if weights is None:
        w = np.ones(len(P))
    else:
        w = np.asarray(weights, dtype=float).reshape(-1)
        if w.shape != (len(P),):
            raise ValueError(f"weights must hold one number per point ({len(P)}), got {w.size}")
        if not np.isfinite(w).all():
            raise ValueError("weights must be finite")
        if (w < 0).any():
            raise ValueError("weights must be >= 0")
        if not (w > 0.0).any():
            raise ValueError("all weights are zero: at least one point must count")
    return P, T, w


def _as_array(value, name, n):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (m, {n}) array of numbers") from None
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{name} must be an (m, {n}) array, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: at least one point is needed")
    if not np.isfinite(arr).all():
        bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
        raise ValueError(f"{name} must be finite: row {bad} is {arr[bad].tolist()}")
    return arr


def check_distortion(solve_distortion, names) -> tuple:
    if isinstance(solve_distortion, str):
        solve_distortion = (solve_distortion,)
    wanted = tuple(solve_distortion or ())
    if not wanted:
        return ()
    if not names:
        raise ValueError("solve_distortion needs a camera with a lens distortion model (core.Camera(distortion=...))")
    unknown = [k for k in wanted if k not in names]
    if unknown:
        raise ValueError(f"solve_distortion takes coefficients of the camera's model {tuple(names)}, got {unknown}")
    return tuple(sorted({names.index(k) for k in wanted}))


def check_lock(lock):
    if isinstance(lock, str):
        lock = (lock,)
    locked = set(lock)
    unknown = locked - set(PARAMETERS)
    if unknown:
        raise ValueError(f"lock takes {PARAMETERS}, got {sorted(unknown)}")
    return locked


def check_stiffness(stiffness):
    out = dict.fromkeys(PARAMETERS, 1.0)
    if stiffness is None:
        return out
    if isinstance(stiffness, Mapping):
        unknown = set(stiffness) - set(PARAMETERS)
        if unknown:
            raise ValueError(f"stiffness takes {PARAMETERS}, got {sorted(unknown)}")
        out.update(stiffness)
    else:
        values = list(stiffness)
        if len(values) not in (3, 4, 5):
            raise ValueError("stiffness must be a mapping or 3 to 5 numbers in the order of PARAMETERS")
        out.update(zip(PARAMETERS, values, strict=False))
    for k, v in out.items():
        v = float(v)
        if not math.isfinite(v) or v <= 0.0:
            raise ValueError(f"stiffness of {k} must be positive and finite, got {v!r}")
        out[k] = v
    return out
