"""Lens distortion: Blender's four tracking-camera models (libmv), in core's frame.

Each model maps a normalised image point (x, y) = (X/Z, Y/Z), core's y running down, to its
distorted normalised point (xd, yd); a pixel is then (f xd + cx, a f yd + cy) with a the pixel
aspect (libmv's focal_length_y = a f). The formulas are libmv's
(intern/libmv/libmv/simple_pipeline/distortion_models.h, Blender's tracker), with t = x^2 + y^2:

    POLYNOMIAL (k1, k2, k3)          xd = x (1 + k1 t + k2 t^2 + k3 t^3)
    DIVISION   (k1, k2)              xd = x / (1 + k1 t + k2 t^2)
    NUKE       (k1, k2)              x = xd / (1 + k1 T + k2 T^2), T = s^2 (xd^2 + yd^2) (closed form
                                     from distorted to undistorted), s = f / H, H half the larger side
                                     of the image in pixels, its height taken as int(h / a)
    BROWN      (k1, k2, k3, k4, p1, p2)  radial 1 + k1 t + .. + k4 t^4, tangential
                                     (p1 (t + 2x^2) + 2 p2 x y, p2 (t + 2y^2) + 2 p1 x y)

Blender applies them in its image frame, y up; only BROWN's tangential terms are not symmetric in
y, so BROWN evaluates them on (x, -y) and flips the result back (p2 acts with the other sign on
core's y). Blender's NUKE also has anamorphic terms (nuke_p1, nuke_p2), not modelled here.

`undistort` and `distort` are exact inverses (Newton to round-off) on the monotonic branch of the
radial map; where a point, or with image_size the image's farthest corner, lies beyond the radius
at which the map folds (or the map has no inverse there), they raise ValueError naming the model.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

MODELS = {
    "POLYNOMIAL": ("k1", "k2", "k3"),
    "DIVISION": ("k1", "k2"),
    "NUKE": ("k1", "k2"),
    "BROWN": ("k1", "k2", "k3", "k4", "p1", "p2"),
}

_CHUNK = 8192  # points per block of the iterative inversions


def _smallest_positive_root(coefficients) -> float:
    """The smallest positive real root of sum c_i t^i (c in increasing powers), or inf."""
    c = np.trim_zeros(np.asarray(coefficients, dtype=float)[::-1], "f")
    if len(c) < 2:
        return np.inf
    roots = np.roots(c)
    real = roots.real[(np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots.real))) & (roots.real > 0.0)]
    return float(real.min()) if len(real) else np.inf


def _solve_increasing(fun, target, hi, model):
    """r in [0, hi) with fun(r) = target, fun increasing there with fun(0) = 0, vectorised over
    `target`: plain Newton from r = target, then Newton kept inside a bisection bracket for the
    points it left unsolved. fun(r) returns (value, derivative)."""
    target = np.asarray(target, dtype=float)
    hi = np.broadcast_to(np.asarray(hi, dtype=float), target.shape)
    tol = 1e-14 * np.maximum(target, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        g = fun(np.minimum(target, 0.5 * hi))[0]
        r = np.where(g > 0.0, target * target / g, target)  # start: one fixed-point step, r = rd / (g(rd) / rd)
    r = np.minimum(r, 0.5 * hi)
    bounded = bool(np.isfinite(hi).any())
    big = 1e-9 * float(target.max(initial=0.0))  # Newton: what is left after a step is of the order of step^2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(30):
            value, slope = fun(r)
            step = (value - target) / slope
            r = r - step
            if bounded:
                r = np.minimum(np.maximum(r, 0.0), hi)
            if not np.abs(step).max(initial=0.0) > big:
                break
        value, slope = fun(r)
        left = ~(np.abs(value - target) <= tol) | ~(slope > 0.0) | ~(r < hi)
    if left.any():
        r[left] = _bracketed(fun, target[left], hi[left], tol[left], model)
        value, slope = fun(r)
    return r - (value - target) / slope  # one polishing Newton step (slope > 0 on the branch)


def _bracketed(fun, target, hi, tol, model):
    lo = np.zeros_like(target)
    hi = hi.copy()
    unbounded = ~np.isfinite(hi)
    if unbounded.any():  # grow a bracket with fun(hi) >= target
        want = target[unbounded]
        h = np.maximum(2.0 * want, 1e-300)
        for _ in range(200):
            short = fun(h)[0] < want
            if not short.any():
                break
            h = np.where(short, 2.0 * h, h)
        hi[unbounded] = h
    r = np.minimum(target, 0.5 * hi)
    for _ in range(200):
        value, slope = fun(r)
        err = value - target
        done = np.abs(err) <= tol
        if done.all():
            return r
        lo = np.where(err < 0.0, r, lo)
        hi = np.where(err > 0.0, r, hi)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            step = r - err / slope
        bad = ~np.isfinite(step) | (step <= lo) | (step >= hi)
        r = np.where(done, r, np.where(bad, 0.5 * (lo + hi), step))
    raise ValueError(f"{model} distortion: the radial inversion did not converge")


@dataclass(frozen=True)
class Distortion:
    """A lens distortion of one of MODELS with its coefficients (a tuple in the model's order, full
    length) and the image size (w, h) in pixels, which NUKE's normalisation needs."""

    model: str
    coefficients: tuple
    image_size: tuple | None = None

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"distortion model must be one of {tuple(MODELS)}, got {self.model!r}")
        names = MODELS[self.model]
        c = tuple(float(v) for v in self.coefficients)
        if len(c) != len(names):
            raise ValueError(f"{self.model} distortion takes {len(names)} coefficients {names}, got {len(c)}")
        if not all(np.isfinite(c)):
            raise ValueError(f"{self.model} distortion coefficients must be finite, got {c}")
        object.__setattr__(self, "coefficients", c)
        if self.image_size is not None:
            w, h = (float(v) for v in self.image_size)
            if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
                raise ValueError(f"image_size must be two positive pixel counts, got {self.image_size!r}")
            object.__setattr__(self, "image_size", (w, h))
        elif self.model == "NUKE":
            raise ValueError("NUKE distortion needs image_size: it normalises by half the larger image side")

    @property
    def names(self) -> tuple:
        return MODELS[self.model]

    @property
    def identity(self) -> bool:
        """True when every coefficient is zero: the ideal pinhole."""
        return not any(self.coefficients)

    def same_lens(self, other, aspect=1.0) -> bool:
        """True when `other` bends rays as this lens does: the same model and coefficients and, for
        NUKE (normalised by half the image's larger side, libmv's NukeCameraIntrinsics), the same
        normalising side. The image size means nothing to the other models, nor to a pinhole."""
        if other is None or other.model != self.model or other.coefficients != self.coefficients:
            return False
        return self.model != "NUKE" or self.identity or self._nuke_half(aspect) == other._nuke_half(aspect)

    def with_values(self, values) -> Distortion:
        """A copy with the coefficients named in `values` (name -> value) replaced."""
        unknown = set(values) - set(self.names)
        if unknown:
            raise ValueError(f"{self.model} distortion has no coefficient {sorted(unknown)}; it has {self.names}")
        merged = (float(values.get(n, v)) for n, v in zip(self.names, self.coefficients, strict=True))
        return replace(self, coefficients=tuple(merged))

    # -- the radial profile -------------------------------------------------------------------

    def _nuke_half(self, aspect) -> float:
        w, h = self.image_size
        return 0.5 * max(int(w), int(h / aspect))  # libmv: max(width, int(height / pixel_aspect)) / 2

    def _radial(self, r):
        """(g(r), g'(r)): undistorted radius -> distorted radius (not NUKE)."""
        k = self.coefficients
        t = r * r
        if self.model == "DIVISION":  # libmv distortion_models.h, ApplyDivisionDistortionModel, radially
            den = 1.0 + t * (k[0] + t * k[1])
            return r / den, (1.0 - t * (k[0] + 3.0 * t * k[1])) / (den * den)
        ks = k[:3] if self.model == "POLYNOMIAL" else k[:4]  # libmv Apply{Polynomial,Brown}: radial part
        poly, dpoly = 0.0, 0.0
        for i in range(len(ks), 0, -1):  # Horner: sum k_i t^i and sum (2i + 1) k_i t^i
            poly = (poly + ks[i - 1]) * t
            dpoly = (dpoly + (2 * i + 1) * ks[i - 1]) * t
        return r * (1.0 + poly), 1.0 + dpoly

    def _nuke_h(self, d):
        """(h(D), h'(D)) in NUKE's units: distorted radius -> undistorted radius."""
        k1, k2 = self.coefficients
        t = d * d
        den = 1.0 + t * (k1 + t * k2)  # libmv distortion_models.h, InvertNukeDistortionModel, radially
        return d / den, (1.0 - t * (k1 + 3.0 * t * k2)) / (den * den)

    def reach(self, focal, aspect) -> tuple:
        """(undistorted, distorted): the normalised radii (pixels / focal) beyond which the lens has no
        ray, one way and the other (inf where it has no limit; NUKE's own units converted)."""
        fold = self._fold()
        if self.model == "NUKE":
            s = focal / self._nuke_half(aspect)  # NUKE normalises by half the larger side: s = f / H
            return self._fold_value(fold) / s, fold / s
        return fold, self._fold_value(fold)

    def _fold(self) -> float:
        """The radius (normalised; NUKE: distorted, in its own units) beyond which the map folds
        back or meets a pole: the domain of the monotonic branch (computed once per lens)."""
        cached = self.__dict__.get("_fold_radius")
        if cached is None:
            cached = self.__dict__["_fold_radius"] = self._fold_radius()
        return cached

    def _fold_radius(self) -> float:
        k = self.coefficients
        if self.model in ("DIVISION", "NUKE"):
            fold = _smallest_positive_root((1.0, -k[0], -3.0 * k[1]))  # (r / den)' = 0
            pole = _smallest_positive_root((1.0, k[0], k[1]))  # 1 + k1 t + k2 t^2 = 0
            return float(np.sqrt(min(fold, pole)))
        ks = k[:3] if self.model == "POLYNOMIAL" else k[:4]
        return float(np.sqrt(_smallest_positive_root((1.0,) + tuple((2 * i + 1) * v for i, v in enumerate(ks, 1)))))

    def _fold_value(self, fold):
        """The map's value at the fold: the largest radius it reaches (inf at a pole)."""
        if not np.isfinite(fold):
            return np.inf
        if self.model in ("DIVISION", "NUKE"):
            k1, k2 = self.coefficients
            if 1.0 + fold * fold * (k1 + fold * fold * k2) <= 1e-12:
                return np.inf
        value = (self._nuke_h if self.model == "NUKE" else self._radial)(np.array(fold))[0]
        return float(value)

    def _beyond(self, what, radius, limit):
        if np.any(radius >= limit):
            raise ValueError(
                f"{self.model} distortion {self.coefficients} is not invertible there: the radial map folds (or "
                f"meets a pole) at {what} radius {limit:.6g} and {np.sum(radius >= limit)} point(s) lie at or "
                f"beyond it (largest {np.max(radius):.6g})")  # fmt: skip

    # -- normalised coordinates ---------------------------------------------------------------

    def apply(self, xy, focal, aspect=1.0) -> np.ndarray:
        """(m, 2) normalised points -> (m, 2) distorted normalised points (libmv's Apply*)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.identity:
            return xy.copy()
        if self.model == "NUKE":
            return self._nuke_apply(xy, focal, aspect)
        return self._formula(xy)[0]

    def _formula(self, xy, derivatives=False, coefficients=True):
        """The closed-form models on (m, 2) points: xd, and with derivatives d xd/d xy, d xd/d k (None
        unless `coefficients`)."""
        x, y = xy[:, 0], xy[:, 1]
        k = self.coefficients
        m = len(xy)
        if self.model == "BROWN":
            y = -y  # Blender's frame, y up
        t = x * x + y * y
        if self.model == "DIVISION":
            den = 1.0 + t * (k[0] + t * k[1])  # libmv distortion_models.h, ApplyDivisionDistortionModel
            xd = xy / den[:, None]
            if not derivatives:
                return (xd,)
            dden = (k[0] + 2.0 * t * k[1]) * 2.0  # d den / d t * 2: den_x = dden x
            J = np.zeros((m, 2, 2))
            inv = 1.0 / den
            J[:, 0, 0] = inv - xy[:, 0] * dden * xy[:, 0] * inv * inv
            J[:, 0, 1] = -xy[:, 0] * dden * xy[:, 1] * inv * inv
            J[:, 1, 0] = -xy[:, 1] * dden * xy[:, 0] * inv * inv
            J[:, 1, 1] = inv - xy[:, 1] * dden * xy[:, 1] * inv * inv
            if not coefficients:
                return xd, J, None
            Dk = -xd[:, :, None] * (inv[:, None] * np.stack([t, t * t], axis=1))[:, None, :]
            return xd, J, Dk
        ks = k[:3] if self.model == "POLYNOMIAL" else k[:4]
        top = len(ks)  # Horner from the highest coefficient that is not 0 (the same numbers: 0 t + k is k)
        while top > 2 and ks[top - 1] == 0.0:  # (two at least: radial and dradial come out as arrays)
            top -= 1
        radial = ks[top - 1]  # Horner: 1 + k1 t + k2 t^2 + ..., and its derivative in t
        dradial = top * ks[top - 1]
        for i in range(top - 1, 0, -1):
            radial = radial * t + ks[i - 1]
            dradial = dradial * t + i * ks[i - 1]
        radial = radial * t + 1.0  # libmv Apply{Polynomial,Brown}DistortionModel's radial term
        u = np.stack([x, y], axis=1) if self.model == "BROWN" else xy  # the formula's frame
        xd = u * radial[:, None]
        if self.model == "BROWN":
            p1, p2 = k[4], k[5]
            xy2 = 2.0 * x * y
            xd[:, 0] += p1 * (t + 2.0 * x * x) + p2 * xy2  # libmv ApplyBrownDistortionModel
            xd[:, 1] += p2 * (t + 2.0 * y * y) + p1 * xy2
            xd[:, 1] *= -1.0  # back to core's y down
        if not derivatives:
            return (xd,)
        # d xd / d xy = radial I + 2 dradial/dt (x, y)(x, y)^T, in the formula's frame
        J = (2.0 * dradial)[:, None, None] * (u[:, :, None] * u[:, None, :])
        J[:, 0, 0] += radial
        J[:, 1, 1] += radial
        brown = self.model == "BROWN"
        if brown:
            p1, p2 = k[4], k[5]
            J[:, 0, 0] += 6.0 * p1 * x + 2.0 * p2 * y
            J[:, 0, 1] += 2.0 * p1 * y + 2.0 * p2 * x
            J[:, 1, 0] += 2.0 * p2 * x + 2.0 * p1 * y
            J[:, 1, 1] += 6.0 * p2 * y + 2.0 * p1 * x
        Dk = None
        if coefficients:
            K = len(self.names)
            powers = t[:, None] ** np.arange(1, len(ks) + 1)  # t, t^2, ...
            Dk = np.zeros((m, 2, K)) if K > len(ks) else np.empty((m, 2, K))
            Dk[:, :, : len(ks)] = u[:, :, None] * powers[:, None, :]
            if brown:
                Dk[:, 0, 4], Dk[:, 1, 4] = t + 2.0 * x * x, 2.0 * x * y
                Dk[:, 0, 5], Dk[:, 1, 5] = 2.0 * x * y, t + 2.0 * y * y
                Dk[:, 1, :] *= -1.0  # back to core's frame: y_core = -y_blender on both input and output
        if brown:
            J[:, 0, 1] *= -1.0
            J[:, 1, 0] *= -1.0
        return xd, J, Dk

    def _nuke_scale(self, focal, aspect, m):
        s = np.asarray(focal, dtype=float) / self._nuke_half(aspect)  # s = f / H
        return np.broadcast_to(s, (m,)) if s.ndim else s

    def _nuke_apply(self, xy, focal, aspect):
        """NUKE's forward map: solve h(D) = U radially (libmv inverts its closed form the same way)."""
        if len(xy) > _CHUNK:
            f = np.asarray(focal, dtype=float)
            return np.concatenate([self._nuke_apply(xy[i:i + _CHUNK], f[i:i + _CHUNK] if f.ndim else f, aspect)
                                   for i in range(0, len(xy), _CHUNK)])  # fmt: skip
        s = self._nuke_scale(focal, aspect, len(xy))
        u = np.hypot(xy[:, 0], xy[:, 1]) * s
        fold = self._fold()
        limit = self._fold_value(fold)
        self._beyond("undistorted NUKE", u, limit)
        d = _solve_increasing(self._nuke_h, u, fold, self.model)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(u > 0.0, d / u, 1.0)
        return xy * ratio[:, None]

    def invert(self, xd, focal, aspect=1.0) -> np.ndarray:
        """(m, 2) distorted normalised points -> (m, 2) normalised points (libmv's Invert*)."""
        xd = np.asarray(xd, dtype=float).reshape(-1, 2)
        if self.identity:
            return xd.copy()
        if len(xd) > _CHUNK:  # iterate on cache-sized blocks (a few times faster than whole arrays)
            f = np.asarray(focal, dtype=float)
            return np.concatenate([self.invert(xd[i:i + _CHUNK], f[i:i + _CHUNK] if f.ndim else f, aspect)
                                   for i in range(0, len(xd), _CHUNK)])  # fmt: skip
        fold = self._fold()
        if self.model == "NUKE":
            s = self._nuke_scale(focal, aspect, len(xd))
            d = np.hypot(xd[:, 0], xd[:, 1]) * s
            self._beyond("distorted NUKE", d, fold)
            t = d * d
            k1, k2 = self.coefficients
            return xd / (1.0 + t * (k1 + t * k2))[:, None]  # NUKE's closed form
        if self.model != "BROWN":
            rd = np.hypot(xd[:, 0], xd[:, 1])
            self._beyond("distorted", rd, self._fold_value(fold))
            r = _solve_increasing(self._radial, rd, fold, self.model)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(rd > 0.0, r / rd, 1.0)
            return xd * ratio[:, None]
        return self._brown_invert(xd, fold)

    def _brown_invert(self, xd, fold):
        """BROWN has no radial symmetry: vectorised 2-D Newton on (x, y) in Blender's frame,
        started at the distorted point."""
        k1, k2, k3, k4, p1, p2 = self.coefficients
        u, v = xd[:, 0], -xd[:, 1]  # Blender's frame, y up
        t = u * u + v * v  # start: one fixed-point step of the radial part
        start = 1.0 / (1.0 + t * (k1 + t * (k2 + t * (k3 + t * k4))))
        x, y = u * start, v * start
        tol = 1e-9 * max(1.0, float(np.abs(xd).max(initial=0.0)))
        # d(x, y) = (x, y) (R + 2 (p . (x, y))) + p t, p = (p1, p2): libmv's tangential terms regrouped
        c1, c2, c3, c4 = 2.0 * k1, 4.0 * k2, 6.0 * k3, 8.0 * k4
        q1, q2, h1, h2 = 2.0 * p1, 2.0 * p2, 4.0 * p1, 4.0 * p2
        converged = False
        with np.errstate(all="ignore"):
            for _ in range(40):
                x2, y2 = x * x, y * y
                t = x2 + y2
                radial = 1.0 + t * (k1 + t * (k2 + t * (k3 + t * k4)))
                dradial = c1 + t * (c2 + t * (c3 + t * c4))  # 2 dR/dt
                m = radial + (q1 * x + q2 * y)
                ex = x * m + p1 * t - u
                ey = y * m + p2 * t - v
                a = m + x2 * dradial + h1 * x
                d = m + y2 * dradial + h2 * y
                b = x * y * dradial + (q2 * x + q1 * y)
                inv = 1.0 / (a * d - b * b)
                sx = (d * ex - b * ey) * inv
                sy = (a * ey - b * ex) * inv
                x -= sx
                y -= sy
                step = max(np.abs(sx).max(initial=0.0), np.abs(sy).max(initial=0.0))
                if step <= tol:  # Newton: the error left is of the order of step^2
                    converged = True
                    break
        det = 1.0 / inv
        bad = ~(det > 0.0) | ~(np.maximum(np.abs(sx), np.abs(sy)) <= tol)
        if not converged or bad.any():
            raise ValueError(f"BROWN distortion {self.coefficients}: the inversion did not converge on a "
                             f"monotonic branch for {int(bad.sum())} point(s)")  # fmt: skip
        self._beyond("undistorted", np.hypot(x, y), fold)
        return np.stack([x, -y], axis=1)

    def apply_derivatives(self, xy, focal, aspect=1.0):
        """xd (m, 2), d xd/d xy (m, 2, 2), d xd/d coefficients (m, 2, K), d xd/d focal (m, 2): zero
        except for NUKE, whose normalisation is by the image size, not the focal length."""
        xd, J, Dk, Df = self.derivatives(xy, focal, aspect)
        return xd, J, Dk, np.zeros((len(xd), 2)) if Df is None else Df

    def derivatives(self, xy, focal, aspect=1.0, coefficients=True):
        """apply_derivatives with d xd/d focal None where it is zero (every model but NUKE), and d xd/d
        coefficients None unless `coefficients` (a solve that holds the lens does not read them)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        m = len(xy)
        if self.model != "NUKE":
            xd, J, Dk = self._formula(xy, True, coefficients)
            return xd, J, Dk, None
        # F = xy - xd / N(q, s) = 0, q = |xd|^2, N = 1 + k1 s^2 q + k2 s^4 q^2 (implicit derivatives)
        k1, k2 = self.coefficients
        xd = self.apply(xy, focal, aspect)
        H = self._nuke_half(aspect)
        s = self._nuke_scale(focal, aspect, m)
        q = np.einsum("ij,ij->i", xd, xd)
        s2 = s * s
        N = 1.0 + k1 * s2 * q + k2 * s2 * s2 * q * q
        Nq = k1 * s2 + 2.0 * k2 * s2 * s2 * q
        c = 2.0 * Nq / N
        # A = (I - c xd xd^T) / N, A^-1 = N (I + c xd xd^T / (1 - c q))  (Sherman-Morrison)
        outer = xd[:, :, None] * xd[:, None, :]
        J = N[:, None, None] * (np.eye(2) + (c / (1.0 - c * q))[:, None, None] * outer)
        Ns = 2.0 * k1 * s * q + 4.0 * k2 * s2 * s * q * q
        base = np.einsum("mij,mj->mi", J, xd) / (N * N)[:, None]  # A^-1 xd / N^2
        Dk = None
        if coefficients:
            Dk = base[:, :, None] * np.stack([s2 * q, s2 * s2 * q * q], axis=1)[:, None, :]
        Df = base * (Ns / H)[:, None]  # ds/df = 1/H
        return xd, J, Dk, Df

    # -- pixels -------------------------------------------------------------------------------

    def _normalise(self, pixels, focal, principal_point, aspect):
        p = np.asarray(pixels, dtype=float).reshape(-1, 2)
        scale = float(focal) * np.array([1.0, float(aspect)])
        return (p - np.asarray(principal_point, dtype=float)) / scale, scale

    def _check_image(self, focal, principal_point, aspect):
        """With image_size: the farthest image corner must lie on the monotonic branch."""
        if self.image_size is None or self.identity:
            return
        w, h = self.image_size
        corners = np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]])
        xd, _ = self._normalise(corners, focal, principal_point, aspect)
        fold = self._fold()
        if self.model == "NUKE":
            self._beyond("the image corner's distorted NUKE", np.hypot(*xd.T) * float(focal) / self._nuke_half(aspect),
                         fold)  # fmt: skip
        else:
            self._beyond("the image corner's distorted", np.hypot(*xd.T), self._fold_value(fold))

    def distort(self, pixels, focal, principal_point, aspect=1.0) -> np.ndarray:
        """(m, 2) core pixels of the ideal pinhole -> (m, 2) core pixels through the lens."""
        xy, scale = self._normalise(pixels, focal, principal_point, aspect)
        if self.identity:
            return xy * scale + principal_point
        self._check_image(focal, principal_point, aspect)
        if self.model == "NUKE":
            xd = self._nuke_apply(xy, focal, aspect)
        else:
            self._beyond("undistorted", np.hypot(xy[:, 0], xy[:, 1]), self._fold())
            xd = self._formula(xy)[0]
        return xd * scale + np.asarray(principal_point, dtype=float)

    def undistort(self, pixels, focal, principal_point, aspect=1.0) -> np.ndarray:
        """(m, 2) core pixels through the lens -> (m, 2) core pixels of the ideal pinhole."""
        xd, scale = self._normalise(pixels, focal, principal_point, aspect)
        if not self.identity:
            self._check_image(focal, principal_point, aspect)
        return self.invert(xd, focal, aspect) * scale + np.asarray(principal_point, dtype=float)


def trusted_distortion(distortion, coefficients):
    """The same lens model with other (finite) coefficients, an array (None stays None), without
    checking again what the constructor checked: the solvers' hot path (cf. core.camera.trusted_camera)."""
    if distortion is None:
        return None
    lens = object.__new__(type(distortion))
    object.__setattr__(lens, "model", distortion.model)
    object.__setattr__(lens, "coefficients", tuple(coefficients.tolist()))
    object.__setattr__(lens, "image_size", distortion.image_size)
    return lens
