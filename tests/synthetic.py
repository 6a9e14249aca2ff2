"""Synthetic scenes for the core tests (plain numpy)."""

import math

import numpy as np

import core
from core import quaternion


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """World-to-camera quaternion of a CV camera (x right, y down, z forward) at eye looking at target."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, (0.0, 1.0, 0.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return quaternion.from_matrix(np.stack([x, y, z]))


def random_scene(rng, m, focal=1200.0, distance=8.0, size=(1280, 720)):
    """m points in a 4 x 4 x 2 box about the origin, seen by a camera `distance` away."""
    points = rng.uniform(-1.0, 1.0, (m, 3)) * (2.0, 2.0, 1.0)
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2]) + 0.3
    direction /= np.linalg.norm(direction)
    eye = direction * distance
    camera = core.Camera(focal, (size[0] / 2, size[1] / 2), look_at(eye, (0, 0, 0)), eye)
    return points, camera


def pose_errors(a, b, distance=8.0):
    """How far camera a is from b: (relative focal, position over the scene's distance, rotation in radians)."""
    return (
        abs(a.focal / b.focal - 1),
        np.linalg.norm(np.subtract(a.position, b.position)) / distance,
        quaternion.angle_between(a.rotation, b.rotation),
    )


def perturbed(rng, camera, degrees, focal_fraction, distance_fraction, distance):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    q = quaternion.multiply(quaternion.exp_map(axis * math.radians(degrees)), camera.rotation)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    sign = rng.choice([-1.0, 1.0])
    return camera.replace(
        focal=camera.focal * (1.0 + sign * focal_fraction),
        rotation=q,
        position=np.asarray(camera.position) + d * distance_fraction * distance,
    )


def glitching_shot(rng, focal=1500.0, size=(1920, 1080), frames=200, tracks=30, noise=0.5):
    """(points, targets per frame, true cameras, {frame: glitched tracks}): a dolly arc round
    `tracks` points, one lens, `noise` px on the tracks, 3 tracks 30 px off on 5 frames each."""
    points = rng.uniform(-1.0, 1.0, (tracks, 3)) * (3.0, 3.0, 1.5)
    cameras, targets = [], []
    for i in range(frames):
        s = i / (frames - 1)
        eye = np.array([10.0 * math.cos(0.6 * s), 10.0 * math.sin(0.6 * s), 2.0 + 1.0 * s])  # a dolly arc
        cam = core.Camera(focal, (size[0] / 2, size[1] / 2), look_at(eye, (0.2 * s, 0.0, 0.0)), eye)
        cameras.append(cam)
        targets.append(cam.project(points) + rng.normal(0.0, noise, (tracks, 2)))
    glitches = {}
    for track, first in ((3, 20), (11, 90), (25, 150)):  # 3 tracks, 5 frames each, 30 px off
        for i in range(first, first + 5):
            d = rng.normal(size=2)
            targets[i][track] += 30.0 * d / np.linalg.norm(d)
            glitches.setdefault(i, []).append(track)
    return points, targets, cameras, glitches


def jitter(cameras):
    """RMS of the camera path's second differences (its frame-to-frame shake)."""
    C = np.array([c.position for c in cameras])
    d2 = C[:-2] - 2.0 * C[1:-1] + C[2:]
    return math.sqrt(float((d2 * d2).sum(axis=1).mean()))
