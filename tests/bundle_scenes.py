"""Synthetic scenes for the bundle tests and benchmarks: points in a box seen by cameras around it."""

import numpy as np

import core
from tests.synthetic import look_at


def ring_scene(rng, n_points=200, n_views=4, noise=0.5, focal=1000.0, distance=10.0, spread=60.0, size=(1280, 720),
               aspects=None):  # fmt: skip
    """(cameras, points (n, 3), observations (view, point, targets)): n points in a 4 x 4 x 2 box about
    the origin, seen by n_views cameras on an arc of `spread` degrees at `distance`, every point in
    every view, targets with Gaussian noise of `noise` px per coordinate."""
    points = rng.uniform(-1.0, 1.0, (n_points, 3)) * (2.0, 2.0, 1.0)
    cams = []
    for i in range(n_views):
        a = np.radians(-spread / 2 + spread * i / max(n_views - 1, 1))
        eye = np.array([distance * np.sin(a), -distance * np.cos(a), 2.0 + 0.3 * i])
        aspect = 1.0 if aspects is None else aspects[i]
        pp = (size[0] / 2 + 3 * i, size[1] / 2 - 2 * i)
        cams.append(core.Camera(focal * (1 + 0.05 * i), pp, look_at(eye, (0, 0, 0)), tuple(eye), aspect))
    view = np.repeat(np.arange(n_views), n_points)
    point = np.tile(np.arange(n_points), n_views)
    targets = np.concatenate([c.project(points) for c in cams]) + rng.normal(0.0, noise, (len(view), 2))
    return cams, points, (view, point, targets)
