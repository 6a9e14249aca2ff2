"""The plot for the README (issue 11): a FIXED lens run next to a PER_FRAME run on one noisy shot,
focal length and camera depth over the frames.

    .venv/bin/python -m benchmarks.plot_views

The shot: 200 frames of a dolly arc round 30 tracked points, one lens (1500 px), tracks with
0.5 px noise and 3 tracks glitching by 30 px on 5 frames each. PER_FRAME: core.solve on each
frame, warm from the frame before, robust (the paper's animation). FIXED: core.solve_views with
the focal length shared, smoothing 1, robust, from the PER_FRAME cameras. Writes
benchmarks/views_shot.png and prints the numbers under it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import core  # noqa: E402
from tests.synthetic import glitching_shot, jitter  # noqa: E402

HERE = Path(__file__).resolve().parent
FOCAL = 1500.0
SIZE = (1920, 1080)


def depth(cam, points):
    """The distance along the view axis from the camera to the points' centroid."""
    return float(cam.to_camera(points.mean(axis=0, keepdims=True))[0, 2])


def main():
    rng = np.random.default_rng(12345)
    points, targets, truth, _ = glitching_shot(rng, FOCAL, SIZE)
    cam = truth[0].replace(focal=1300.0, position=np.asarray(truth[0].position) * 1.1)
    per_frame = []
    for T in targets:
        cam = core.solve(points, T, cam, robust=True, restart=False).camera
        per_frame.append(cam)
    fixed = core.solve_views([points] * len(targets), targets, per_frame, shared=("focal",), smoothing=1.0,
                             robust=True).cameras  # fmt: skip
    frames = np.arange(len(targets))
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(frames, [c.focal for c in per_frame], lw=1, label="PER_FRAME (core.solve per frame)")
    a.plot(frames, [c.focal for c in fixed], lw=2, label="FIXED (core.solve_views, smoothing 1)")
    a.axhline(FOCAL, color="k", lw=0.8, ls="--", label="truth")
    a.set_ylabel("focal length (px)")
    a.legend(fontsize=8)
    a.set_title("One lens, 200 frames, 0.5 px track noise, 3 tracks glitching 30 px on 5 frames")
    b.plot(frames, [depth(c, points) for c in per_frame], lw=1, label="PER_FRAME")
    b.plot(frames, [depth(c, points) for c in fixed], lw=2, label="FIXED")
    b.plot(frames, [depth(c, points) for c in truth], "k--", lw=0.8, label="truth")
    b.set_ylabel("depth to the set (units)")
    b.set_xlabel("frame")
    b.legend(fontsize=8)
    fig.tight_layout()
    path = HERE / "views_shot.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)

    pf = [abs(c.focal - FOCAL) for c in per_frame]
    print(f"PER_FRAME: median |focal error| {np.median(pf):.2f} px, jitter {jitter(per_frame):.5f}")
    print(f"FIXED:     |focal error| {abs(fixed[0].focal - FOCAL):.2f} px, jitter {jitter(fixed):.5f}, "
          f"truth jitter {jitter(truth):.5f}")  # fmt: skip
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
