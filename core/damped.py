"""The one damped iteration: Levenberg-Marquardt with step acceptance over any least-squares model
(Sec. 4-6 of the paper made dependable), for every solve in core: the one-view pinhole fast path
(core.refine), the dense general path (core.newton) and the joint path over many views
(core.views, block-arrowhead).

A model knows its unknowns and residuals; this module knows how to descend. The model gives
- `evaluate(x, linear)`: a Trial at x: the cost (sum of the weighted squared rows), how many pins
  that count are at or behind their camera, and with `linear` its scaled linear system (a
  `system` with `g`, `diagonal` (of A = J_s^T J_s), `diag_max` and `solve(lam)`, the damped step
  s = -(A + lam I)^-1 g in the scaled unknowns, or None where it cannot be had);
- `step(x, s, linear)`: x moved by the scaled step s and its Trial (`evaluate` there), or None when
  the step leaves the model's domain (a focal <= 0, numbers that are not finite);
- `reaim(x, trial)`: a start with fewer pins behind its camera (core.alignment's closed form), with
  the sentence that says so, or None;
- `rows`, `scale`, `largest_weight`: what a cost "zero to the arithmetic" is of (`exact_cost`);
- `cost_first`: whether the cost alone is cheaper than the cost with the system (then a step
  expected to end the iteration is tried by its cost first);
- `weak`: whether some unknowns are weakly determined (a lens's coefficients, many views' small
  gains adding up): the iteration then settles only on quadratic convergence;
- `watch(x, x_new, cost, cost_new)`: an optional check on each step taken that ends the iteration
  as stalled (a message) when the model sees it run off.

One acceptance rule: a step is taken when it leaves fewer pins behind, or as many and a lower cost,
or when the cost no longer changes and the step is below anything that matters (the paper's stop).
One stopping rule: converged when the cost no longer changes (Sec. 6 step 6) and the step is small,
when a step gained what the linear model predicted and that was almost nothing and it converged
fast (`settled`), or at a cost zero to the arithmetic; when no damped step helps, converged at a
stationary point (MINPACK's gtol). One damping: Nielsen's update
(H. B. Nielsen, "Damping parameter in Marquardt's method", IMM-REP-1999-05), starting at 1e-8 of
A's largest diagonal entry (the paper's undamped Newton step, damped only when it fails).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arrowhead import solve_arrowhead
from .gufuncs import cholesky_solve
from .gufuncs import eigh as _eigh
from .gufuncs import solve as _solve

LAMBDA_START = 1e-8  # of A's largest diagonal entry
LAMBDA_FLOOR = 1e-4  # after a failed step, at least this of it
LAMBDA_LIMIT = 1e30  # beyond this of it no damped step will help
SETTLED = 1e-8  # a taken step predicted to gain at most this of the cost ends the iteration
STILL_STEP = 1e-12  # ... and the paper's stop needs the scaled step squared below this as well
QUADRATIC = 1e-2  # a settled step's square at most this of the one before (ten times shorter) ...
QUADRATIC_WEAK = 1e-6  # ... where some unknowns are weakly determined: a thousand times shorter ...
TINY = 1e-20  # ... or at most this per unknown (1e-10 of the focal, of the distance, a radian)
GTOL = 1e-6  # MINPACK's gtol: the cosine between the residual and every column
REAIMED = "re-aimed the start camera (points were behind it); "


class Trial:
    """The model at one point: cost, pins behind the camera, the scaled linear system (None when
    not asked for), and what the model keeps of it (residuals, ...). normal: the Trial a step
    before, with its system, when this one was reached by a step tried by its cost alone (for the
    covariance: a step below round-off away)."""

    __slots__ = ("cost", "behind", "system", "data", "normal")

    def __init__(self, cost, behind, system=None, data=None):
        self.cost, self.behind, self.system, self.data, self.normal = cost, behind, system, data, None


@dataclass
class Outcome:
    """x, its Trial, iterations, converged, message (for people)."""

    x: object
    trial: Trial
    iterations: int
    converged: bool
    message: str


class Model:
    """A model for `iterate` from its functions and facts (see the module's docstring)."""

    __slots__ = ("evaluate", "step", "reaim", "rows", "scale", "largest_weight", "cost_first", "unknowns", "weak",
                 "watch")  # fmt: skip

    def __init__(self, evaluate, step, reaim, rows, scale, largest_weight, *, cost_first=True, unknowns=1,
                 weak=False, watch=None):  # fmt: skip
        self.evaluate, self.step, self.reaim = evaluate, step, reaim
        self.rows, self.scale, self.largest_weight = rows, scale, largest_weight
        self.cost_first, self.unknowns, self.weak, self.watch = cost_first, unknowns, weak, watch


def exact_cost(rows: int, scale: float, largest_weight: float) -> float:
    """A cost this small is zero to the arithmetic: `rows` residuals of pixels of size `scale`
    (focal plus the targets' extent) carry ~1e-13 relative round-off, times the largest weight."""
    return rows * (1e-13 * scale * largest_weight) ** 2


def stationary(g, diagonal, cost, behind, exact) -> tuple:
    """When no damped step lowers the cost: (converged, message). Converged at a stationary point
    (the cosine between the residual and every column, g / sqrt(diag(A) cost), vanishes: MINPACK's
    gtol) or at a cost zero to the arithmetic, with nothing behind the camera."""
    gcos = float(np.max(np.abs(g) / np.sqrt(diagonal * cost + 1e-300))) if g.size else 0.0
    converged = behind == 0 and (gcos <= GTOL or cost <= exact)
    return converged, "converged (no further decrease)" if converged else "stalled before the optimum"


def iterate(model, x, max_iterations=100, tolerance=1e-12, free=True) -> Outcome:
    """The damped iteration from x on `model` (see the module's docstring); free: are there unknowns."""
    trial = model.evaluate(x, True)
    message = ""
    if trial.behind:  # pins behind the start camera: re-aim it first (closed form), then iterate
        found = model.reaim(x, trial)
        if found is not None:
            x_try, said = found
            tried = model.evaluate(x_try, True)
            if tried.behind < trial.behind or (tried.behind == trial.behind and tried.cost < trial.cost):
                x, trial, message = x_try, tried, said
    exact = exact_cost(model.rows, model.scale, model.largest_weight)
    lam = None
    nu = 2.0
    iterations = 0
    converged = False
    taken = math.inf  # the squared scaled size of the last step taken
    small = TINY * model.unknowns
    quadratic = QUADRATIC_WEAK if model.weak else QUADRATIC
    cost_first = model.cost_first
    watch = model.watch
    if not free:
        converged, message = True, message + "everything is locked"
    elif trial.cost <= exact:
        converged, message = True, message + "already on target"
    evaluate, step = model.evaluate, model.step
    isfinite = math.isfinite
    while not converged and iterations < max_iterations:
        iterations += 1
        if trial.system is None:  # reached by a step expected to be the last: its system now
            trial = evaluate(x, True)
        system = trial.system
        g = system.g
        if lam is None:
            lam = LAMBDA_START * system.diag_max  # start as the paper's undamped Newton step; damp only when it fails
        cost, behind = trial.cost, trial.behind
        accepted = stalled = False
        top = None
        while True:
            s = system.solve(lam)
            moved = None
            if s is not None:
                ss = float(s.dot(s))
                # the linear model's drop of the cost for s = -(A + lam I)^-1 g: -(2 g.s + s.A.s) = lam s.s - g.s
                predicted = lam * ss - float(g.dot(s))
                if isfinite(predicted):
                    last = cost_first and 0.0 < predicted <= SETTLED * cost
                    moved = step(x, s, not last)
            if moved is not None:
                new, tried = moved
                cost_new, behind_new = tried.cost, tried.behind
                if isfinite(cost_new):
                    better = behind_new < behind or (behind_new == behind and cost_new < cost)
                    # The paper's stop (Sec. 6, step 6): the error no longer changes, and the step is small.
                    # "No longer changes" is within the tolerance or within the cost's own round-off, about
                    # 2 |r| |d| for the residuals' round-off d (|d|^2 = exact): a cost of float32 targets'
                    # quantisation (1e-5 px) cannot tell its last steps apart, however small they are
                    # (first order: the cost |r|^2 moves by 2 r.d for residuals moved by d).
                    still = behind_new == behind == 0 and ss <= STILL_STEP and \
                        abs(cost - cost_new) <= tolerance * cost + 2.0 * math.sqrt(cost * exact)  # fmt: skip
                    if better or still:
                        rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
                        # A step that gained what the linear model predicted, and that was almost
                        # nothing, and ten times shorter than the one before (fast convergence: what
                        # is left is of second order in it, Sec. 4.1; a thousand times where some
                        # unknowns are weakly determined) or below 1e-10 per unknown. Where
                        # Gauss-Newton converges only linearly (large residuals, a lens's k1 against
                        # k2) a small gain is no sign of the optimum: the cost can no longer tell
                        # the last digits apart, the shrinking steps can.
                        settled = (better and behind_new == behind == 0 and rho > 0.5 and predicted <= SETTLED * cost
                                   and (ss <= quadratic * taken or ss <= small))  # fmt: skip
                        # A step the cost cannot tell from none (still) is taken too: it is below
                        # anything that matters, and the linear model is sharper than the cost's
                        # round-off there (along a weakly determined direction, the last digits).
                        if better or still:
                            if watch is not None and better:
                                stalled = watch(x, new, cost, cost_new)
                            if tried.system is None:  # the system a step away (for a covariance)
                                tried.normal = trial
                            x, trial, taken = new, tried, ss
                        lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)  # Nielsen's update
                        nu = 2.0
                        accepted = True
                        if stalled:
                            message += stalled
                        elif still or settled or (trial.behind == 0 and trial.cost <= exact):
                            converged, message = True, message + "converged"
                        break
            if top is None:
                top = system.diag_max
            lam = max(lam * nu, LAMBDA_FLOOR * top)
            nu *= 2.0
            if lam > LAMBDA_LIMIT * top:
                break
        if stalled:
            break
        if not accepted:
            converged, verdict = stationary(g, system.diagonal, trial.cost, trial.behind, exact)
            message += verdict
            break
    else:
        if not converged:
            message += f"stopped after {iterations} iterations"
    return Outcome(x, trial, iterations, converged, message)


# The linear solvers, chosen by the structure of the problem.

_EYE = [np.eye(k) for k in range(40)]


class DenseSystem:
    """One view's scaled normal equations A y = -g, dense (n <= a few dozen unknowns). The first
    damped step is one solve of (A + lam I) s = -g; once a step fails and the damping must grow,
    the steps come from the eigenbasis of A (the same step, V diag(1 / (s^2 + lam)) V^T g, the
    minimum-norm one of Sec. 5.1 where A is rank-deficient), computed once: from eigh(A), or where
    A is numerically singular (or not formed: fewer rows than unknowns) from the SVD of J_s itself
    (`jacobian()` gives (J_s, r))."""

    __slots__ = ("A", "g", "quick", "jacobian", "basis")

    def __init__(self, A, g, quick=True, jacobian=None, basis=None):
        self.A, self.g, self.quick, self.jacobian, self.basis = A, g, quick, jacobian, basis

    @property
    def diag_max(self) -> float:
        """A's largest diagonal entry (between its largest eigenvalue / n and it; 1 when none)."""
        top = float(self.A.diagonal().max()) if len(self.g) else 1.0
        return top if top > 0.0 else 1.0

    @property
    def diagonal(self):
        return self.A.diagonal()

    def solve(self, lam):
        g = self.g
        n = len(g)
        if self.quick:
            self.quick = False  # the next step of this system (this one failed) from the eigenbasis
            try:
                # from 8 unknowns up OpenBLAS threads LAPACK's solve: one Cholesky without it (core.gufuncs)
                s = (cholesky_solve if n >= 8 else _solve)(self.A + lam * _EYE[n], g)
                return np.negative(s, out=s)
            except np.linalg.LinAlgError:
                pass
        if self.basis is None:
            self.basis = self._basis()
        V, s2, c = self.basis
        return V @ (-c / (s2 + lam)) if s2.size else np.zeros(n)

    def _basis(self):
        """(V, s^2, V^T g), ascending, over the directions the rows see."""
        if self.A is not None and len(self.g):
            s2, V = _eigh(self.A)
            if s2[0] > 1e-11 * s2[-1]:
                return V, s2, V.T @ self.g
        if self.jacobian is None:
            s2, V = _eigh(self.A)
            keep = s2 > 1e-20 * max(float(s2[-1]), 1e-300)
            return V[:, keep], s2[keep], V[:, keep].T @ self.g
        return svd_basis(*self.jacobian())


def svd_basis(Js, r) -> tuple:
    """(V, s^2, V^T J_s^T r), ascending, from the SVD of J_s: the directions the rows see (singular
    values above 1e-10 of the largest), for the minimum-norm step of Sec. 5.1."""
    U, s, Vt = np.linalg.svd(Js, full_matrices=False)
    keep = s > 1e-10 * s[0] if s.size and s[0] > 0 else np.zeros(s.shape, bool)
    s, U, V = s[keep][::-1], U[:, keep][:, ::-1], Vt[keep][::-1].T  # ascending, as eigh gives
    return V, s * s, s * (U.T @ r)


class ArrowheadSystem:
    """The joint problem's scaled normal equations, block-arrowhead (core.arrowhead): D (F, b, b)
    the views' blocks (E1, E2 the smoothing's bands, or None), W (F, b, k; compact with frame_of, as
    core.arrowhead's frames), Hss (k, k), gv (F, b), gs (k,). A step is (the views' columns, raveled,
    then the shared ones)."""

    __slots__ = ("D", "W", "Hss", "gv", "gs", "E1", "E2", "frame_of", "g", "diag_max", "_eye")

    def __init__(self, D, W, Hss, gv, gs, E1=None, E2=None, frame_of=None):
        self.D, self.W, self.Hss, self.gv, self.gs, self.E1, self.E2 = D, W, Hss, gv, gs, E1, E2
        self.frame_of = frame_of  # W compact over frames (core.arrowhead), or None
        b, k = D.shape[1], Hss.shape[0]
        self.g = np.concatenate([gv.ravel(), gs])
        self.diag_max = max(float(D.diagonal(axis1=1, axis2=2).max()) if b else 0.0,
                            float(Hss.diagonal().max()) if k else 0.0, 1e-300)  # fmt: skip
        self._eye = (np.eye(b), np.eye(k))

    @property
    def diagonal(self):
        return np.concatenate([self.D.diagonal(axis1=1, axis2=2).ravel(), self.Hss.diagonal()])

    def solve(self, lam):
        eye_v, eye_s = self._eye
        try:
            yv, ys = solve_arrowhead(self.D + lam * eye_v, self.W, self.Hss + lam * eye_s, -self.gv, -self.gs, self.E1,
                                     self.E2, self.frame_of)  # fmt: skip
        except np.linalg.LinAlgError:
            return None
        return np.concatenate([yv.ravel(), ys])
