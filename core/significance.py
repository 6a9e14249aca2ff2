"""Is a larger model better than a smaller one nested in it, or only fitting the noise? The F
test on the two least-squares costs (a one-focal lens against a zoom, say).

For nested least-squares fits with Gaussian noise, the cost the larger model saves per unknown it
adds, over the noise it leaves per degree of freedom,
    F = ((C_small - C_large) / (dof_small - dof_large)) / (C_large / dof_large),
follows the F distribution with (dof_small - dof_large, dof_large) degrees of freedom when the
smaller model is right. Its distribution function is the regularized incomplete beta function,
    P(F <= x) = I_y(d1 / 2, d2 / 2),  y = d1 x / (d1 x + d2)  (Abramowitz & Stegun 26.6.2),
evaluated by its continued fraction (A&S 26.5.8, by the modified Lentz method, Numerical Recipes
Sec. 6.4); numpy has no F quantile, so the p-point is found by bisection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_TINY = 1e-300
_EPS = 1e-15
_TERMS = 100000  # the continued fraction needs O(sqrt(max(a, b))) terms


def _beta_fraction(a: float, b: float, y: float) -> float:
    """The continued fraction of I_y(a, b) (A&S 26.5.8), by the modified Lentz method (NR Sec. 6.4)."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * y / qap
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, _TERMS):
        m2 = 2 * m
        for num in (m * (b - m) * y / ((qam + m2) * (a + m2)), -(a + m) * (qab + m) * y / ((a + m2) * (qap + m2))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > _TINY else _TINY)
            c = 1.0 + num / c
            c = c if abs(c) > _TINY else _TINY
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            return h
    return h


def beta_regularized(a: float, b: float, y: float, complement: float | None = None) -> float:
    """I_y(a, b), the regularized incomplete beta function, for a, b > 0 and 0 <= y <= 1 (A&S 26.5.8
    with the symmetry I_y(a, b) = 1 - I_{1-y}(b, a) where the fraction converges faster);
    complement: 1 - y when the caller has it more precisely than 1 - y computes it."""
    if not (a > 0.0 and b > 0.0):
        raise ValueError(f"the beta function's parameters must be positive, got {a!r}, {b!r}")
    yc = 1.0 - y if complement is None else complement
    if y <= 0.0:
        return 0.0
    if yc <= 0.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(y) + b * math.log(yc))
    if y < (a + 1.0) / (a + b + 2.0):
        return front * _beta_fraction(a, b, y) / a
    return 1.0 - front * _beta_fraction(b, a, yc) / b


def f_cdf(x: float, d1: float, d2: float) -> float:
    """P(F <= x) for the F distribution with (d1, d2) degrees of freedom (A&S 26.6.2)."""
    if x <= 0.0:
        return 0.0
    if math.isinf(x):
        return 1.0
    s = d1 * x + d2
    return beta_regularized(0.5 * d1, 0.5 * d2, d1 * x / s, d2 / s)


def f_quantile(p: float, d1: float, d2: float) -> float:
    """The x with P(F <= x) = p (the F distribution's p-point, e.g. p = 0.99): by bisection on log x,
    where P(F <= x) is increasing, to the last bit."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be between 0 and 1, got {p!r}")
    if not (d1 > 0 and d2 > 0):
        raise ValueError(f"the degrees of freedom must be positive, got {d1!r}, {d2!r}")
    lo, hi = -1.0, 1.0
    while f_cdf(math.exp(lo), d1, d2) >= p and lo > -700.0:
        lo *= 2.0
    while f_cdf(math.exp(hi), d1, d2) < p and hi < 700.0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if f_cdf(math.exp(mid), d1, d2) < p:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


@dataclass(frozen=True)
class FTest:
    """The larger model against the smaller: F, the F distribution's `level` point for its degrees
    of freedom (d1, d2), and whether the larger is better at that level (F above the point)."""

    f: float
    point: float
    d1: int
    d2: int
    level: float
    better: bool


def nested_f_test(cost_small, dof_small, cost_large, dof_large, level=0.99) -> FTest | None:
    """The F test of a larger least-squares model (cost_large, dof_large: its cost and degrees of
    freedom, equations minus unknowns) against a smaller one nested in it; None when there is
    nothing to test (no unknown added, or no degree of freedom left to estimate the noise)."""
    d1, d2 = int(dof_small) - int(dof_large), int(dof_large)
    if d1 <= 0 or d2 <= 0:
        return None
    saved = max(float(cost_small) - float(cost_large), 0.0)
    noise = float(cost_large) / d2
    point = f_quantile(level, d1, d2)
    if noise > 0.0:
        f = (saved / d1) / noise
    else:  # the larger model fits exactly: better whenever the smaller does not
        f = math.inf if saved > 0.0 else 0.0
    return FTest(f, point, d1, d2, level, f > point)
