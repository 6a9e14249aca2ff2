"""What a solve found: the camera, how well it fits, and how it ended."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .diagnostics import Warning, diagnose_problem
from .line_diagnostics import diagnose_lines
from .problem import Problem
from .uncertainty import Sigma, sigma


@dataclass(frozen=True)
class Solution:
    """camera: the solved camera; rms (pixels, over the pins that count); iterations (Newton
    iterations, all of them when several starts or refinements ran); converged; residuals (m, 2),
    projected minus target, pixels; message: how it ended, for people (code reads the fields).

    start: which start won ("given" or "initialize"); inliers: (m,) bool when solved robustly;
    behind: how many pins that count ended at or behind the camera (0 for a good perspective
    solve); degenerate: a Warning when the result leaves the sane envelope (core.envelope: the
    solve then counts as failed, converged is False), else None; outliers: the robust solve's
    Warning items; problem: what was solved (for warnings and sigma).

    With line pins (issue 12): edge_residuals (k, 2) and direction_residuals (j, 2), the signed
    pixel distances of core.lines (None without line pins), rms over points, edge pins and
    direction segments alike; notes: Warning items of the start the solve came from (a direction
    pin's sign left ambiguous); edge_inliers (k,) and direction_inliers (j,) bool when solved
    robustly.

    pins_alone: with priors, what the pins alone say of each prior's parameter, {name: (value,
    sigma)} (core.uncertainty.prior_estimates of a solve without the priors; None when not found):
    the priors are judged against it (core.diagnostics.prior_warnings)."""

    camera: Camera
    rms: float
    iterations: int
    converged: bool
    residuals: np.ndarray
    message: str = ""
    start: str = "given"
    inliers: np.ndarray | None = None
    behind: int = 0
    degenerate: Warning | None = None
    outliers: tuple[Warning, ...] = ()
    problem: Problem | None = field(default=None, repr=False, compare=False)
    edge_residuals: np.ndarray | None = None
    direction_residuals: np.ndarray | None = None
    notes: tuple[Warning, ...] = ()
    edge_inliers: np.ndarray | None = None
    direction_inliers: np.ndarray | None = None
    pins_alone: dict | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def replace(self, **changes) -> Solution:
        """A copy with some fields changed (and its own cache of warnings and sigma)."""
        return dataclasses.replace(self, _cache={}, **changes)

    @property
    def errors(self) -> np.ndarray:
        """(m,) distance in pixels between each point's projection and its target."""
        return np.hypot(self.residuals[:, 0], self.residuals[:, 1])

    @property
    def warnings(self) -> tuple[Warning, ...]:
        """core.diagnostics.Warning items: what the pins cannot determine, outliers found, and
        the envelope the result left (computed on first use)."""
        if "warnings" not in self._cache:
            if self.problem is None:
                found = []
            elif self.problem.lined:
                found = diagnose_lines(self.problem, self.camera, self.pins_alone)
            else:
                found = diagnose_problem(self.problem, self.camera, self.pins_alone)
            found += [w for w in self.notes if w.code not in {f.code for f in found}]
            found += list(self.outliers)
            if self.degenerate is not None:
                found.append(self.degenerate)
            self._cache["warnings"] = tuple(found)
        return self._cache["warnings"]

    @property
    def sigma(self) -> Sigma | None:
        """core.uncertainty.Sigma: standard deviations of the solved parameters, or None when the
        pins leave no redundancy to estimate them from (computed on first use)."""
        if "sigma" not in self._cache:
            self._cache["sigma"] = None if self.problem is None else sigma(self.camera, self.problem)
        return self._cache["sigma"]
