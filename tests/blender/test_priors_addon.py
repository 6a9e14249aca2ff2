"""Priors in Blender: cam.tltc's focal prior (mm, with a sigma; 0 holds it) and level horizon,
through the one setup into core.solve's priors; the rms stays the pins' own."""

import math

import bpy
import numpy as np
import pytest

from scenes import add_camera, add_mesh, addon, aim, camera_state, pin_pixel_errors, pin_vertices


def facade(scene, rng):
    """4 pins on a wall seen from far (focal and distance trade off), 0.5 px of noise on each."""
    obj = add_mesh("Wall", [(-1.5, 0.0, 0.2), (1.5, 0.0, 0.3), (1.4, 0.0, 1.9), (-1.6, 0.0, 1.8)])
    cam = add_camera(lens=50.0)
    aim(cam, (0.0, -40.0, 1.0), (0.0, 0.0, 1.0))
    pin_vertices(cam, obj, range(4))
    for pin in cam.tltc.pins:
        pin.target = tuple(np.array(pin.target) + rng.normal(0.0, 0.5, 2) / (1280, 720))
    cam.data.lens = 70.0  # the start: off
    bpy.context.view_layer.update()
    return obj, cam


def test_a_focal_prior_brings_the_lens_within_two_sigma_and_keeps_the_rms_the_pins_own(empty_scene, rng):
    obj, cam = facade(empty_scene, rng)
    settings = cam.tltc
    settings.robust = False
    settings.use_focal_prior, settings.focal_prior, settings.focal_prior_sigma = True, 52.0, 1.5
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert abs(cam.data.lens - 52.0) <= 2 * 1.5
    assert settings.last_rms == pytest.approx(float(np.sqrt(np.mean(pin_pixel_errors(empty_scene, cam) ** 2))),
                                              abs=1e-3)  # fmt: skip
    assert settings.last_rms < 1.5
    assert abs(settings.last_prior_deviation[0]) <= 2.0
    assert settings.last_prior_deviation[0] == pytest.approx((cam.data.lens - 52.0) / 1.5, abs=0.01)


def test_a_focal_prior_of_sigma_zero_holds_the_lens_at_it(empty_scene, rng):
    obj, cam = facade(empty_scene, rng)
    cam.tltc.use_focal_prior, cam.tltc.focal_prior, cam.tltc.focal_prior_sigma = True, 47.5, 0.0
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    assert cam.data.lens == pytest.approx(47.5, abs=1e-4)


def test_a_level_horizon_takes_out_a_roll_the_pins_cannot_see(empty_scene):
    obj = add_mesh("Dot", [(0.0, 0.0, 1.0)])
    cam = add_camera(lens=35.0)
    aim(cam, (0.0, -10.0, 1.0), (0.0, 0.0, 1.0), roll=0.2)
    pin_vertices(cam, obj, [0])
    settings = cam.tltc
    settings.solve_focal = settings.solve_location = False
    settings.roll_prior, settings.roll_prior_sigma = True, 1.0
    assert bpy.ops.tltc.solve(keyframe=False) == {"FINISHED"}
    x_axis = np.array(cam.matrix_world.to_3x3().col[0])
    assert abs(math.asin(x_axis[2])) < 1e-4  # level
    assert cam.tltc.last_rms < 1e-3


def test_a_focal_prior_on_an_orthographic_camera_is_refused(empty_scene, rng):
    obj, cam = facade(empty_scene, rng)
    cam.data.type = "ORTHO"
    cam.tltc.use_focal_prior = True
    before = repr(camera_state(cam))
    outcome = addon("actions").solve_camera(bpy.context, keyframe=False)
    assert not outcome.ok and outcome.code == "prior_orthographic"
    assert repr(camera_state(cam)) == before
