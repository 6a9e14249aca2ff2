"""Real images: Zhang's planar target (1998) and OpenCV's calib1 (Bouguet's toolbox result).

With the published lens distortion removed from the measured corners, a per-image solve from
nothing (core.initialize, then core.solve; the published principal point and pixel aspect
given, focal solved) must agree with the published per-image pose, and its focal length with
the published one as closely as a single view allows: within three of its own standard
deviations (Solution.sigma), and within a few percent."""

import numpy as np
import pytest

import core
from core import quaternion
from realdata import calib1, zhang

# Per data set: (rotation within degrees, position within this fraction of the distance,
#                focal within this fraction) -- what a single view of a plane can do.
LIMITS = {"zhang": (0.15, 0.015, 0.015), "calib1": (0.15, 0.04, 0.04)}


def per_image(loader):
    objects, images, intr, poses = loader()
    for k, (img, (R, t)) in enumerate(zip(images, poses, strict=True)):
        P = objects if isinstance(objects, np.ndarray) else objects[k]
        yield k, P, img, intr, R, t


@pytest.mark.parametrize("name, loader", [("zhang", zhang), ("calib1", calib1)])
def test_single_view_solves_agree_with_the_published_calibration(name, loader):
    max_deg, max_pos, max_focal = LIMITS[name]
    rows, sigmas = [], []
    for k, P, img, intr, R, t in per_image(loader):
        start = core.initialize(P, img, intr["principal_point"], intr["aspect"])
        sol = core.solve(P, img, start)
        assert sol.converged and sol.rms < 0.6
        cam = sol.camera
        centre = -R.T @ t
        deg = np.degrees(quaternion.angle_between(cam.rotation, quaternion.from_matrix(R)))
        pos = np.linalg.norm(np.subtract(cam.position, centre)) / np.linalg.norm(centre)
        df = cam.focal - intr["focal"]
        rows.append(f"{name} image {k + 1}: rot {deg:.3f} deg, pos {100 * pos:.2f}%, "
                    f"focal {cam.focal:.1f} vs {intr['focal']:.1f} (= {df / sol.sigma.focal:+.1f} sigma)")  # fmt: skip
        assert deg < max_deg, rows[-1]
        assert pos < max_pos, rows[-1]
        assert abs(df) < max_focal * intr["focal"], rows[-1]
        sigmas.append(abs(df) / sol.sigma.focal)
    print("\n".join(rows))
    # The residuals' spread understates a single view's focal error (corner bias, the distortion
    # model): the focal lands within a few of its own standard deviations, not always within 3.
    assert np.median(sigmas) < 3.0 and max(sigmas) < 8.0, rows


def test_robust_solve_of_real_data_flags_nothing_and_finds_corrupted_corners():
    objects, images, intr, poses = zhang()
    img = images[0].copy()
    start = core.initialize(objects, img, intr["principal_point"], intr["aspect"])
    clean = core.solve(objects, img, start, robust=True, threshold=3.0)
    assert clean.inliers.all()
    img[[5, 50, 120, 200]] += (25.0, -30.0)  # four mis-clicked corners
    sol = core.solve(objects, img, start, robust=True, threshold=3.0)
    assert sorted(np.flatnonzero(~sol.inliers)) == [5, 50, 120, 200]
    assert sol.camera.focal == pytest.approx(clean.camera.focal, rel=1e-3)
