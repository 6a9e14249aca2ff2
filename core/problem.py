"""The problem every solving step works on: the pins (points, targets, weights), what is locked,
the stiffness of what is free, and the free columns of the Jacobian. Plain data, no solving.

Columns of the full Jacobian (Sec. 3.2, with the principal point appended): 0 focal, 1-3 the
camera position, 4-6 the angular velocity, 7-8 the principal point, 9.. the coefficients of the
camera's lens distortion (core.residuals' layout), of which `distortion_columns` are solved.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

PARAMETERS = ("focal", "position", "rotation", "principal_point", "distortion")
COLUMNS = {"focal": (0,), "position": (1, 2, 3), "rotation": (4, 5, 6), "principal_point": (7, 8)}
DISTORTION = 9  # the first distortion coefficient's column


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
    camera's distortion model are solved (indices in the model's order). free and active are
    derived."""

    points: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    locked: frozenset = frozenset({"principal_point"})
    stiffness: Mapping = field(default_factory=lambda: dict.fromkeys(PARAMETERS, 1.0))
    distortion_columns: tuple = ()
    free: tuple = field(init=False)
    active: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "locked", frozenset(self.locked))
        free = tuple(c for k in PARAMETERS if k not in self.locked for c in COLUMNS.get(k, ()))
        if "distortion" not in self.locked:
            free += tuple(DISTORTION + i for i in self.distortion_columns)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "active", self.weights > 0.0)

    @_lazy
    def m(self) -> int:
        """How many pins count (weight > 0)."""
        return int(np.count_nonzero(self.active))

    @property
    def general(self) -> bool:
        """Does the problem need the general refinement (core.newton): lens coefficients solved."""
        return any(c >= DISTORTION for c in self.free)

    @property
    def redundancy(self) -> int:
        """Equations minus free parameters: 2m - n (Sec. 5.1; <= 0 is under- or exactly determined)."""
        return 2 * self.m - len(self.free)

    # What every refinement of this problem reuses, computed on first use.

    @_lazy
    def uniform(self) -> bool:
        """All weights equal (then they do not change the least-squares solution)."""
        w = self.weights
        return bool((w == w[0]).all())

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
        return float(self.weights.max())

    @_lazy
    def spread(self) -> float:
        """rms distance of the active points from their centroid."""
        Pa = self.points[self.active]
        d = (Pa - Pa.mean(axis=0)).reshape(-1)
        return math.sqrt(float(d @ d) / len(Pa))

    @_lazy
    def extent_3d(self) -> tuple:
        """(the diagonal of the active points' bounding box, its centre): their extent."""
        Pa = self.points if self.m == len(self.points) else self.points[self.active]
        (x1, y1, z1), (x0, y0, z0) = _column_range(Pa)
        diagonal = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)
        return diagonal, (0.5 * (x1 + x0), 0.5 * (y1 + y0), 0.5 * (z1 + z0))

    @_lazy
    def target_box(self) -> tuple:
        """(half the diagonal of the active targets' bounding box: their spread, pixels; the
        largest absolute coordinate among them)."""
        Ta = self.targets if self.m == len(self.targets) else self.targets[self.active]
        (u1, v1), (u0, v0) = _column_range(Ta)
        return 0.5 * math.hypot(u1 - u0, v1 - v0), max(u1, v1, -u0, -v0)

    @_lazy
    def target_spread(self) -> float:
        """rms distance of the active targets from their centroid, pixels."""
        Ta = self.targets if self.m == len(self.targets) else self.targets[self.active]
        n = len(Ta)
        d = (Ta - (np.ones(n) @ Ta) / n).ravel()
        with np.errstate(over="ignore", invalid="ignore"):
            v = float(d @ d) / n
        return math.sqrt(v) if math.isfinite(v) else math.inf

    def rms_distance(self, position) -> float:
        """rms distance of the active points from `position` (1 when they are all on it)."""
        d = (self.points - position if self.m == len(self.points) else self.points[self.active] - position).ravel()
        return math.sqrt(float(d @ d) / (len(d) // 3)) or 1.0

    def offset(self, principal_point) -> np.ndarray:
        """(m, 2) the principal point minus the targets."""
        return np.subtract(principal_point, self.targets)

    def with_weights(self, weights) -> Problem:
        """The same problem with other row weights (e.g. 0 for the pins left out)."""
        return dataclasses.replace(self, weights=np.asarray(weights, dtype=float))

    def subset(self, index) -> Problem:
        """The problem on some of the pins (an index or a mask into them)."""
        return dataclasses.replace(
            self, points=self.points[index], targets=self.targets[index], weights=self.weights[index]
        )


def _column_range(A) -> tuple:
    """(the largest, the smallest) value of each column of A, as lists (column by column for a
    tall A: numpy's reduction over axis 0 of a narrow array is slow)."""
    if len(A) <= 64:
        return np.maximum.reduce(A, axis=0).tolist(), np.minimum.reduce(A, axis=0).tolist()
    columns = A.T
    return [float(c.max()) for c in columns], [float(c.min()) for c in columns]


def make_problem(points, targets, weights=None, lock=(), stiffness=None, solve_principal_point=False,
                 solve_distortion=(), distortion_names=()) -> Problem:  # fmt: skip
    """A Problem from solve()'s arguments, checked: raises ValueError saying what is wrong.
    solve_distortion: names of the coefficients to solve among distortion_names, the camera's
    model's (core.distortion.MODELS)."""
    P, T, w = _check_arrays(points, targets, weights)
    locked = _check_lock(lock)
    if not solve_principal_point:
        locked.add("principal_point")
    columns = _check_distortion(solve_distortion, distortion_names)
    problem = Problem(P, T, w, frozenset(locked), _check_stiffness(stiffness), columns)
    if weights is None:  # known without looking: every pin counts, with weight 1
        problem.__dict__.update(uniform=True, largest_weight=1.0, m=len(P))
    return problem


def _check_arrays(points, targets, weights):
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


def _check_distortion(solve_distortion, names) -> tuple:
    if isinstance(solve_distortion, str):
        solve_distortion = (solve_distortion,)
    wanted = tuple(solve_distortion or ())
    if not wanted:
        return ()
    if not names:
        raise ValueError("solve_distortion needs a camera with a lens distortion (core.Camera(distortion=...))")
    unknown = [k for k in wanted if k not in names]
    if unknown:
        raise ValueError(f"solve_distortion takes coefficients of the camera's model {tuple(names)}, got {unknown}")
    return tuple(sorted({names.index(k) for k in wanted}))


def _check_lock(lock):
    if isinstance(lock, str):
        lock = (lock,)
    locked = set(lock)
    unknown = locked - set(PARAMETERS)
    if unknown:
        raise ValueError(f"lock takes {PARAMETERS}, got {sorted(unknown)}")
    return locked


def _check_stiffness(stiffness):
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
