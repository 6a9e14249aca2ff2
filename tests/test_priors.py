"""Priors: what the artist knows (a focal length, a level camera) as soft constraints (core.priors)."""

import math

import numpy as np
import pytest

from core import Camera, solve
from core.diagnostics import FOCAL_DEPTH_AMBIGUITY
from core.priors import roll_of
from core.quaternion import from_matrix


def _looking_along_y(distance, roll=0.0):
    """A camera at (0, -distance, 1) looking along +Y at the facade y = 0, rolled by `roll`."""
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # x right, y down (world -Z), z along +Y
    c, s = math.cos(roll), math.sin(roll)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R
    return Camera(1000.0, (640.0, 360.0), from_matrix(R), (0.0, -distance, 1.0))


def test_a_focal_prior_settles_the_focal_distance_trade_off_of_a_flat_facade():
    rng = np.random.default_rng(6)
    truth = _looking_along_y(40.0)
    P = np.array([[-1.5, 0.0, 0.2], [1.5, 0.0, 0.3], [1.4, 0.02, 1.9], [-1.6, 0.0, 1.8]])  # 4 pins, one depth
    T = truth.project(P) + rng.normal(0.0, 0.5, (4, 2))
    start = truth.replace(focal=1400.0, position=(0.3, -30.0, 1.2))
    f0, sd = 1050.0, 30.0
    free = solve(P, T, start)
    assert abs(free.camera.focal - f0) > 5 * sd  # the noise alone moves focal and distance far (measured: 324)
    held = solve(P, T, start, priors={"focal": (f0, sd)})
    assert held.converged
    assert abs(held.camera.focal - f0) <= 2 * sd
    assert held.rms <= 1.5  # the pins stay within their noise (0.5 px per coordinate)
    assert FOCAL_DEPTH_AMBIGUITY not in [w.code for w in held.warnings]
    assert held.sigma is not None and held.sigma.focal <= sd  # the prior bounds the focal's uncertainty
    # the rms is the pins' own: the prior's term is not in it
    assert held.rms == pytest.approx(float(np.sqrt(np.mean(np.sum(held.residuals**2, axis=1)))))


def test_a_roll_prior_levels_a_camera_whose_roll_the_pins_cannot_see():
    truth = _looking_along_y(10.0)
    P = np.array([[0.0, 0.0, 1.0]])  # one pin on the optical axis: the camera may turn about it freely
    T = truth.project(P)
    start = _looking_along_y(10.0, roll=0.2)
    blind = solve(P, T, start, lock=("focal", "position"))
    assert abs(roll_of(blind.camera.rotation_matrix)) > 0.15  # moves as little as it can: the roll stays
    level = solve(P, T, start, lock=("focal", "position"), priors={"roll": (0.0, math.radians(1.0))})
    assert abs(roll_of(level.camera.rotation_matrix)) < 1e-6
    assert level.rms < 1e-6


def test_a_prior_the_pins_disagree_with_is_reported():
    rng = np.random.default_rng(2)
    truth = _looking_along_y(8.0)
    P = rng.uniform((-3, -2, -1), (3, 3, 3), (30, 3))
    T = truth.project(P) + rng.normal(0.0, 0.3, (30, 2))
    sol = solve(P, T, truth, priors={"focal": (1300.0, 20.0)})
    assert "focal_prior_disagrees" in [w.code for w in sol.warnings]
    agree = solve(P, T, truth, priors={"focal": (1005.0, 20.0)})
    assert "focal_prior_disagrees" not in [w.code for w in agree.warnings]


def test_bad_priors_are_refused():
    truth = _looking_along_y(8.0)
    P = np.eye(3) + (0, 0, 1)
    for bad in ({"lens": (1.0, 1.0)}, {"focal": (1000.0, 0.0)}, {"focal": (-5.0, 1.0)}, {"roll": (float("nan"), 1.0)},
                {"roll": 0.1}):  # fmt: skip
        with pytest.raises(ValueError, match="prior"):
            solve(P, truth.project(P), truth, priors=bad)


def test_a_prior_the_pins_disagree_with_is_reported_though_the_solve_stays_near_it():
    """12 pins in depth fix the focal at 1090 px (+- 11); a prior of 1417 +- 14 pulls the solve to
    1379, 2.7 of the prior's sigma: judged against the solved value the prior looks fine. The pins
    alone say 1095 +- 11, 18 sigma from it with both combined: reported."""
    from synthetic import random_scene

    rng = np.random.default_rng(1)
    P, truth = random_scene(rng, 12, focal=1090.0)
    T = truth.project(P) + rng.normal(0.0, 0.5, (12, 2))
    sol = solve(P, T, truth, priors={"focal": (1417.0, 14.0)})
    assert abs(sol.camera.focal - 1417.0) < 3.0 * 14.0 and sol.rms > 2.0  # near the prior, the pins 2.4 px off
    found = [w for w in sol.warnings if w.code == "focal_prior_disagrees"]
    assert len(found) == 1 and "the pins alone put the focal length at 1095" in found[0].message, found
    value, sd = sol.pins_alone["focal"]
    assert value == pytest.approx(solve(P, T, truth).camera.focal, rel=1e-7) and 5.0 < sd < 20.0
    agree = solve(P, T, truth, priors={"focal": (1100.0, 14.0)})
    assert "focal_prior_disagrees" not in [w.code for w in agree.warnings]
    # robust: judged on the inliers
    robust = solve(P, T, truth, priors={"focal": (1417.0, 14.0)}, robust=True)
    assert "focal_prior_disagrees" in [w.code for w in robust.warnings]
