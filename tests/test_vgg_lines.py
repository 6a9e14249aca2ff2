"""Line pins on real data: the Oxford VGG multi-view sequences' detected 2D segments, their 3D
segments and the published cameras (../shared/external/vgg-multiview, SOURCE.md). Each view is
solved from its pins alone (from nothing), compared with the published camera and with the
least-squares optimum of the same residuals (the solve started at the published camera)."""

import math

import numpy as np
import pytest
from vgg_lines import COLLEGES, direction_groups, views

import core
from core import quaternion, vanishing

NONE = (np.zeros((0, 3)), np.zeros((0, 2)))


def _compare(cam, ref, scene):
    """(focal relative difference, position difference / distance to the scene, rotation degrees)."""
    distance = np.linalg.norm(scene.mean(axis=0) - np.asarray(ref.position))
    return (
        abs(cam.focal / ref.focal - 1.0),
        np.linalg.norm(np.subtract(cam.position, ref.position)) / distance,
        math.degrees(quaternion.angle_between(cam.rotation, ref.rotation)),
    )


def _bounds(name):
    """How near the published camera a square-pixel, zero-skew camera can come (SOURCE.md: the
    Model House's views 7-9 and the Corridor's later views have skews of 8-26 px)."""
    if name.startswith("Model-House") and name[-3:] in ("007", "008", "009"):
        return 0.05, 0.04, 2.5
    if name.startswith(("Model-House", "Corridor")):
        return 0.015, 0.015, 2.5
    return 0.015, 0.015, 0.2


def _start(pub):
    return core.Camera(1000.0, pub.principal_point, aspect=pub.aspect)


@pytest.mark.parametrize("with_points", [False, True], ids=["edges", "edges+points"])
def test_views_from_edge_pins_from_nothing(with_points):
    solved = 0
    for name, pub, ends, lines, P, T in views():
        pts = (P, T) if with_points else NONE
        sol = core.solve(*pts, _start(pub), edges=(ends, lines), initialize=True)
        opt = core.solve(*pts, pub, edges=(ends, lines), restart=False)
        assert sol.converged and opt.converged, name
        # the least-squares optimum of the same residuals, reached from nothing
        assert sol.rms == pytest.approx(opt.rms, rel=1e-7), name
        f, d, r = _compare(sol.camera, opt.camera, ends.reshape(-1, 3))
        assert f < 1e-5 and d < 1e-5 and r < 1e-4, name
        # and near the published camera
        bf, bd, br = _bounds(name)
        f, d, r = _compare(sol.camera, pub, ends.reshape(-1, 3))
        assert f < bf and d < bd and r < br, (name, f, d, r)
        assert sol.edge_residuals.shape == (len(ends), 2)
        solved += 1
    assert solved == 38


def test_robust_finds_the_bad_matches():
    """Every segment more than 5 px off its line at the published camera is found (threshold
    4 px), and few others; the camera without them is nearer the published one."""
    found_bad = total_bad = 0
    for name, pub, ends, lines, _, _ in views(COLLEGES):
        sol = core.solve(*NONE, _start(pub), edges=(ends, lines), initialize=True, robust=True, threshold=4.0)
        assert sol.converged, name
        off = np.abs(core.lines.edge_distances(pub, ends, lines)).max(axis=1)
        bad = set(np.flatnonzero(off > 5.0))
        found = set(np.flatnonzero(~sol.edge_inliers))
        assert bad <= found and len(found - bad) <= 6, (name, sorted(bad), sorted(found))
        plain = core.solve(*NONE, pub, edges=(ends, lines), restart=False)
        if bad:
            assert [w.code for w in sol.outliers] == ["outliers"]
            assert (
                _compare(sol.camera, pub, ends.reshape(-1, 3))[0]
                <= _compare(plain.camera, pub, ends.reshape(-1, 3))[0] + 0.005
            )
        found_bad += len(bad & found)
        total_bad += len(bad)
    assert total_bad > 50 and found_bad == total_bad


def _up_to_half_turns(cam, ref, dirs):
    """The rotation difference (degrees) up to the half turns about the grouped directions
    (directions alone cannot tell them apart, and the VGG frames' +Z is not up)."""
    R = cam.rotation_matrix
    G = [d for d, _ in vanishing.group_directions(dirs)]
    cands = [R] + [R @ (2.0 * np.outer(g, g) - np.eye(3)) for g in G]
    return min(math.degrees(quaternion.angle_between(quaternion.from_matrix(c), ref.rotation)) for c in cands)


def test_college_views_from_direction_pins_alone():
    """The 3D segments grouped by direction (the walls run along three), only their directions
    kept: focal and rotation from the image segments, the position left where it was."""
    for name, pub, ends, lines, _, _ in views(COLLEGES):
        dirs, rows = direction_groups(ends)
        assert len({tuple(d) for d in dirs}) >= 2
        start = _start(pub)
        sol = core.solve(*NONE, start, directions=(dirs, lines[rows]), initialize=True)
        opt = core.solve(*NONE, pub, directions=(dirs, lines[rows]), restart=False)
        assert sol.converged, name
        assert "position_unconstrained" in [w.code for w in sol.warnings]
        assert np.allclose(sol.camera.position, start.position)
        assert sol.rms <= 1.03 * opt.rms, name
        assert abs(sol.camera.focal / opt.camera.focal - 1) < 0.01, name
        assert abs(sol.camera.focal / pub.focal - 1) < 0.12, name
        assert _up_to_half_turns(sol.camera, pub, dirs) < 2.0, name
        # a warm solve from near the published camera (a drag) stays with it, not with a half turn
        near = pub.replace(rotation=quaternion.multiply(quaternion.exp_map((0.1, -0.1, 0.1)), pub.rotation))
        warm = core.solve(*NONE, near, directions=(dirs, lines[rows]), restart=False)
        assert math.degrees(quaternion.angle_between(warm.camera.rotation, pub.rotation)) < 2.0, name


def test_direction_pins_sigma_on_the_college_views():
    """Direction pins and 2 point pins against the published cameras. The focal is 1-8% off (a
    degree of error in a direction's world axis moves it 5%: the facades' lines are not quite the
    axes given), which the segments' scatter alone (s^2 pooled over 160-300 segments) reported with
    a sigma of 0.8-1.2%: up to 10 sigma (rms 4.8 over the views). Sigma now grows by the
    disagreement of the directions' vanishing points with one camera (core.uncertainty): up to 5.3
    sigma, rms 2.2. What is left is the error of the axes themselves, which no fit can see."""
    z = []
    for name, pub, ends, lines, P, T in views(COLLEGES):
        dirs, rows = direction_groups(ends)
        sol = core.solve(P[:2], T[:2], _start(pub), directions=(dirs, lines[rows]), initialize=True)
        assert sol.converged, name
        z.append((sol.camera.focal - pub.focal) / sol.sigma.focal)
    z = np.abs(z)
    print(f"direction pins: |error| / sigma up to {z.max():.2f}, rms {np.sqrt(np.mean(z**2)):.2f}")
    assert z.max() < 6.0 and float(np.sqrt(np.mean(z**2))) < 2.6
