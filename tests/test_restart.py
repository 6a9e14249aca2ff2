"""core.restart: a one-off solve also tries the start from the pins alone and keeps the better
optimum; a warm start never jumps; when both starts fit exactly the given one stays."""

import math

import numpy as np

import core
from core import quaternion
from synthetic import look_at, random_scene


def facade_view(rng):
    """4 pins on a facade (the plane y = 0), an oblique view of it, and a start at the same place
    facing the other way with a lens at 30% of the true one."""
    pins = np.column_stack([rng.uniform(-3, 3, 4), np.zeros(4), rng.uniform(0, 4, 4)])
    azimuth = math.radians(rng.uniform(20, 70)) * rng.choice([-1, 1])
    elevation = math.radians(rng.uniform(0, 30))
    eye = rng.uniform(8, 20) * np.array(
        [math.sin(azimuth) * math.cos(elevation), -math.cos(azimuth) * math.cos(elevation), math.sin(elevation)]
    ) + (0, 0, 2)
    aim = (rng.uniform(-1, 1), 0.0, rng.uniform(1, 3))
    truth = core.Camera(rng.uniform(800, 2000), (960, 540), look_at(eye, aim), eye)
    away = quaternion.multiply(quaternion.exp_map((0.0, math.pi, 0.0)), truth.rotation)
    return pins, truth, truth.replace(rotation=away, focal=0.3 * truth.focal)


def exact(sol, truth):
    return (
        sol.converged
        and sol.rms < 1e-6
        and abs(sol.camera.focal / truth.focal - 1) < 1e-6
        and np.linalg.norm(np.subtract(sol.camera.position, truth.position)) < 1e-6 * np.linalg.norm(truth.position)
        and quaternion.angle_between(sol.camera.rotation, truth.rotation) < 1e-6
    )


def test_four_coplanar_pins_from_a_start_facing_away_reach_the_exact_camera(rng):
    found, warm_wrong = 0, 0
    for _ in range(100):
        pins, truth, start = facade_view(rng)
        sol = core.solve(pins, truth.project(pins), start)
        found += exact(sol, truth)
        warm = core.solve(pins, truth.project(pins), start, restart=False)
        assert warm.start == "given"  # a warm start never jumps to the pins-alone start
        warm_wrong += not exact(warm, truth)
    assert found == 100
    assert warm_wrong > 0  # the scene is the hard one: from the given start alone some go wrong


def test_far_starts_in_every_direction_reach_the_exact_camera(rng):
    wins = 0
    for _ in range(100):
        points, truth = random_scene(rng, 12)
        d = rng.normal(size=3)
        start = truth.replace(position=tuple(d / np.linalg.norm(d) * 1e5))
        sol = core.solve(points, truth.project(points), start)
        assert exact(sol, truth), sol.message
        wins += sol.start == "initialize"
    assert wins > 0  # Solution.start says which start won


def test_when_both_starts_fit_exactly_the_given_one_stays(rng):
    points, cam = random_scene(rng, 10)
    sol = core.solve(points, cam.project(points), cam)
    assert sol.start == "given" and sol.camera == cam
    # Targets of a nearby camera: both starts reach it to round-off, and the given start's result is kept.
    for _ in range(30):
        points, cam = random_scene(rng, 6)
        moved = cam.replace(focal=cam.focal * 1.02, position=np.add(cam.position, (0.1, 0.0, -0.05)))
        targets = moved.project(points)
        sol = core.solve(points, targets, cam)
        warm = core.solve(points, targets, cam, restart=False)
        assert warm.rms < 1e-9 and sol.start == "given" and sol.camera == warm.camera


def test_without_redundancy_there_is_no_second_start(rng):
    points, cam = random_scene(rng, 3)
    targets = cam.project(points) + (5.0, 0.0)
    sol = core.solve(points, targets, cam)
    assert sol.start == "given" and sol.iterations == core.solve(points, targets, cam, restart=False).iterations
