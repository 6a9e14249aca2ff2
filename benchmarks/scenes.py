"""The synthetic scene the benchmarks share.

A 1280 x 720 camera with focal ~1200 px about 8 units from the origin, looking at it a little from
above; m points uniform in a 4 x 4 x 2 box about the origin; sigma = 1 px gaussian pixel noise on
their targets. The start camera is the truth rotated 10 degrees about a random axis, its focal 10%
low and its position moved by 5% of the distance.
"""

from __future__ import annotations

import math

import numpy as np

import core
from core import quaternion

SEED = 20240611
IMAGE = (1280, 720)  # width, height in pixels
FOCAL = 1200.0
DISTANCE = 8.0
NOISE = 1.0  # pixels
START_DEGREES, START_FOCAL, START_DISTANCE = 10.0, 0.10, 0.05


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-to-camera rotation of a CV camera (x right, y down, z forward) at eye facing target."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def camera_rotation(eye, target) -> np.ndarray:
    """World-to-camera quaternion of a CV camera at eye facing target (look_at's rotation)."""
    return quaternion.from_matrix(look_at(eye, target))


def cameras(rng) -> tuple[core.Camera, core.Camera]:
    """The true camera (DISTANCE from the origin, looking at it, a little from above) and the
    start: rotated START_DEGREES about a random axis, focal off by START_FOCAL, moved by
    START_DISTANCE of the distance in a random direction."""
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2]) + 0.3
    eye = direction / np.linalg.norm(direction) * DISTANCE
    principal = (IMAGE[0] / 2.0, IMAGE[1] / 2.0)
    truth = core.Camera(FOCAL, principal, camera_rotation(eye, (0.0, 0.0, 0.0)), eye)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    turn = quaternion.exp_map(axis * math.radians(START_DEGREES))
    shift = rng.normal(size=3)
    shift /= np.linalg.norm(shift)
    start = truth.replace(
        focal=FOCAL * (1.0 - START_FOCAL),
        rotation=quaternion.multiply(turn, truth.rotation),
        position=eye + shift * START_DISTANCE * DISTANCE,
    )
    return truth, start


def scene(m: int, truth: core.Camera) -> tuple[np.ndarray, np.ndarray]:
    """m points in the 4 x 4 x 2 box about the origin and their noisy pixel targets."""
    rng = np.random.default_rng([SEED, m])  # each size its own stream, independent of the others
    points = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
    targets = truth.project(points) + rng.normal(scale=NOISE, size=(m, 2))
    return points, targets


def rms(focal, R, C, pp, points, targets) -> float:
    """sqrt(mean over points of |projection - target|^2), pixels, in float64 for every solver."""
    X = (points - C) @ np.asarray(R).T
    e = focal * X[:, :2] / X[:, 2:3] + pp - targets
    return math.sqrt(float(np.mean(np.einsum("ij,ij->i", e, e))))
