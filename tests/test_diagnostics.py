"""core.diagnostics: Solution.warnings and core.diagnose, what the pins cannot determine."""

import numpy as np

import core
from synthetic import perturbed, random_scene


def codes(sol):
    return [w.code for w in sol.warnings]


def test_warnings(rng):
    points, truth = random_scene(rng, 12)
    targets = truth.project(points)
    assert codes(core.solve(points, targets, truth)) == []
    assert "too_few_points" in codes(core.solve(points[:3], targets[:3], truth))
    assert "too_few_points" not in codes(core.solve(points[:3], targets[:3], truth, lock=("focal",)))
    line = np.outer(np.linspace(-1, 1, 8), [1.0, 0.4, 0.1])
    assert "collinear" in codes(core.solve(line, truth.project(line), truth))
    # A small patch far away, facing the camera: focal and distance trade off.
    far = core.Camera(2000.0, (640, 360), (1, 0, 0, 0), (0, 0, -60))
    patch = rng.uniform(-1, 1, (15, 3)) * (2, 2, 0.3)
    sol = core.solve(patch, far.project(patch), perturbed(rng, far, 1, 0.02, 0.01, 60))
    assert "focal_depth_ambiguity" in codes(sol)
    assert "focal_depth_ambiguity" not in codes(core.solve(patch, far.project(patch), far, lock=("focal",)))
    for w in sol.warnings:
        assert len(w.message.split()) >= 8 and w.message == w.message.strip()  # a sentence for the user


def test_diagnose_before_solving(rng):
    points, truth = random_scene(rng, 2)
    found = core.diagnose(points, truth.project(points), truth)
    assert [w.code for w in found] == ["too_few_points"]
    assert "4 equations for 7" in found[0].message


def test_focal_depth_ambiguity_from_far_away_and_not_when_the_distance_is_known(rng):
    points, far = random_scene(rng, 20, distance=80.0)
    targets = far.project(points)
    assert "focal_depth_ambiguity" in codes(core.solve(points, targets, far))
    assert "focal_depth_ambiguity" not in codes(core.solve(points, targets, far, lock=("position",)))
    points, near = random_scene(rng, 20, distance=8.0)
    assert "focal_depth_ambiguity" not in codes(core.solve(points, near.project(points), near))


def test_pins_on_one_point_count_once(rng):
    points, truth = random_scene(rng, 1)
    many = np.repeat(points, 10, axis=0)
    found = core.diagnose(many, truth.project(many), truth)
    assert "too_few_points" in [w.code for w in found]
