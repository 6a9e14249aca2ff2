"""Priors: what the artist knows of the camera, as soft constraints in the same least squares.

A prior (value, sigma) on a parameter adds one residual (parameter - value) / sigma, weighed like
a pin's pixel residual of 1 px standard deviation (Sec. 5.2's weighting: a row scaled by the
inverse of its standard deviation). Pins' rms and errors stay pixel-only.

    "focal": (f0, sigma) in pixels: r = (f - f0) / sigma
    "roll":  (roll0, sigma) in radians, roll the angle of the camera's x axis out of the world's
             horizontal plane (world up +Z): roll = asin(r_1 . e_z), r_1 the first row of R
"""

from __future__ import annotations

import math

import numpy as np

from .blocks import FOCAL, ROTATION

PRIORS = ("focal", "roll")
DISAGREES = 3.0  # a prior the solve leaves by more than this many of its sigma is reported


def check_priors(priors) -> dict:
    """{name: (value, sigma)} from solve()'s `priors`, checked: raises ValueError saying what is wrong."""
    if not priors:
        return {}
    out = {}
    for name, pair in dict(priors).items():
        if name not in PRIORS:
            raise ValueError(f"priors take {PRIORS}, got {name!r}")
        try:
            value, sd = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"the {name} prior must be (value, sigma), got {pair!r}") from None
        if not (math.isfinite(value) and math.isfinite(sd) and sd > 0.0):
            raise ValueError(f"the {name} prior must have a finite value and a positive finite sigma, got {pair!r}")
        if name == "focal" and value <= 0.0:
            raise ValueError(f"the focal prior must be a positive number of pixels, got {value!r}")
        out[name] = (value, sd)
    return out


def roll_of(R) -> float:
    """The camera's roll (radians) for world-to-camera rotation R."""
    return math.asin(max(-1.0, min(1.0, float(R[0][2]))))


def prior_rows(priors, f, R, n_params, jacobian=True) -> tuple:
    """(r (p,), J (p, n_params) or None): the priors' residual rows in sigmas, in core.residuals'
    column layout."""
    r = np.empty(len(priors))
    J = np.zeros((len(priors), n_params)) if jacobian else None
    for i, (name, (value, sd)) in enumerate(priors.items()):
        if name == "focal":
            r[i] = (f - value) / sd
            if jacobian:
                J[i, FOCAL] = 1.0 / sd
        else:  # roll: d(r_13) = omega_y r_33 - omega_z r_23 under R <- (I + [omega]x) R (Sec. 3.1)
            roll = roll_of(R)
            r[i] = (roll - value) / sd
            if jacobian:
                c = max(math.cos(roll), 1e-12)
                J[i, ROTATION + 1] = float(R[2][2]) / (c * sd)
                J[i, ROTATION + 2] = -float(R[1][2]) / (c * sd)
    return r, J


def joint_rows(setup, x, R, jacobian: bool):
    """The priors' cost and, with `jacobian`, functions adding their rows to the normal equations
    (core.priors: r = (parameter - value) / sigma, weighed like a pixel; the roll's derivative from
    d r_13 = omega_y r_33 - omega_z r_23 under R <- (I + [omega]x) R, Sec. 3.1)."""
    cost, adders = 0.0, []
    own, shared = setup.own, setup.shared
    for name, (value, sd) in setup.priors.items():
        if name == "focal":
            if shared.at("focal") is not None:  # one lens: one residual on the shared focal
                j = shared.at("focal")
                r = (float(x["f"][0]) - value) / sd
                cost += r * r
                d = setup.inv_shared[j] / sd

                def add(D, gv, Hss, gs, j=j, r=r, d=d):
                    Hss[j, j] += d * d
                    gs[j] += r * d
            else:  # each view's own focal (held when locked: its rows carry no derivative)
                r = (x["f"] - value) / sd
                cost += float(r @ r)
                j = own.at("focal")
                if j is None:
                    continue
                d = setup.inv_view[:, j] / sd

                def add(D, gv, Hss, gs, j=j, r=r, d=d):
                    D[:, j, j] += d * d
                    gv[:, j] += r * d
        else:  # roll, of each view: asin(r_13)
            s13 = np.clip(R[:, 0, 2], -1.0, 1.0)
            r = (np.arcsin(s13) - value) / sd
            cost += float(r @ r)
            o = own.at("rotation")
            if o is None:
                continue
            c = np.maximum(np.sqrt(1.0 - s13 * s13), 1e-12)
            row = np.zeros((setup.F, 3))
            row[:, 1] = R[:, 2, 2] / (c * sd)
            row[:, 2] = -R[:, 1, 2] / (c * sd)
            row *= setup.inv_view[:, o : o + 3]

            def add(D, gv, Hss, gs, o=o, r=r, row=row):
                D[:, o : o + 3, o : o + 3] += row[:, :, None] * row[:, None, :]
                gv[:, o : o + 3] += r[:, None] * row
        adders.append(add)
    return cost, adders


# The priors as a residual kind (core.kinds): one row per prior, in sigmas (row weight 1).

NAME = "prior"
EQUATIONS = 1


def present(problem) -> bool:
    return bool(problem.priors)


def world(problem) -> np.ndarray:
    return np.zeros((0, 3))


def weights(problem) -> np.ndarray:
    return np.ones(len(problem.priors))


def count(problem) -> int:
    return len(problem.priors)


def prepare(problem, camera):
    return None


def counted(problem) -> np.ndarray:
    return np.zeros(0, bool)


def rows(problem, view, pixels, J, context=None) -> tuple:
    """(r (p,), J (p, width) or None): prior_rows at the view."""
    return prior_rows(problem.priors, view.f, view.R, view.width, view.jacobian)


def errors(problem, camera) -> np.ndarray:
    """(p,) each prior's deviation in its sigmas at `camera` (not pixels: a prior is no pin)."""
    return np.abs(np.array(list(deviations(problem.priors, camera).values()), dtype=float))


def deviations(priors, camera) -> dict:
    """{name: (solved - prior) / sigma} at `camera`."""
    out = {}
    for name, (value, sd) in priors.items():
        solved = camera.focal if name == "focal" else roll_of(camera.rotation_matrix)
        out[name] = (solved - value) / sd
    return out
