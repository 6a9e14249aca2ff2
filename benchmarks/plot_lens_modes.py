"""docs/lens_modes.png: one noisy footage shot solved Per Frame and with a Fixed lens, side by side.

    .venv/bin/python -m benchmarks.plot_lens_modes

The shot (benchmarks.blender_scenes.tracked_shot): 200 frames of a fixed 35 mm lens dollying round
16 survey points, tracked with 0.5 px of noise, three tracks jumping by 30 px on 5 frames each.
tltc.solve_animation solves it with cam.tltc.lens_mode PER_FRAME (every frame on its own, with its
own focal length) and FIXED (one focal length for the whole shot, robust, smoothing 1). The plot
shows the focal length keyed on every frame, and the camera's depth (its distance to the survey's
centre) minus the truth's, for both.
"""

import contextlib
import importlib
import io
import tempfile
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.blender_scenes import tracked_shot  # noqa: E402

FRAMES = 200
LENS_MM = 35.0
OUT = Path(__file__).resolve().parent.parent / "docs" / "lens_modes.png"


def keyed(id_data, path, index, frames):
    versions = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.versions")
    fc = next(c for c in versions.fcurves(id_data) if c.data_path == path and c.array_index == index)
    return np.array([fc.evaluate(float(f)) for f in frames])


def solve(cam, lens_mode):
    runs = importlib.import_module("bl_ext.user_default.tltc.tltc_addon.runs")
    with contextlib.redirect_stdout(io.StringIO()):
        outcome = runs.solve_animation(bpy.context, frame_start=1, frame_end=FRAMES, lens_mode=lens_mode)
    assert outcome.ok, outcome.message
    frames = np.arange(1, FRAMES + 1)
    lens = keyed(cam.data, "lens", 0, frames)
    position = np.stack([keyed(cam, "location", i, frames) for i in range(3)], axis=1)
    return lens, position, outcome.message


def main():
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    scene, cam, truths, glitch_at = tracked_shot(FRAMES)
    centre = np.mean([tuple(v.co) for v in cam.tltc.pins[0].object.data.vertices], axis=0)
    true_depth = np.array([np.linalg.norm(np.array(M.translation) - centre) for M in truths])
    runs = {}
    for mode in ("PER_FRAME", "FIXED"):
        cam.tltc.smoothing = 1.0 if mode == "FIXED" else 0.0
        runs[mode] = solve(cam, mode)
        print(runs[mode][2])
    frames = np.arange(1, FRAMES + 1)
    glitches = sorted({int(f) for at in glitch_at.values() for f in at})
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.2), sharex=True, dpi=110)
    styles = {"PER_FRAME": dict(color="#d9534f", lw=1.0, label="Per Frame (every frame on its own)"),
              "FIXED": dict(color="#2a7ab9", lw=2.0, label="Fixed lens (one focal, robust, smoothing 1)")}  # fmt: skip
    for mode, (lens, position, _) in runs.items():
        depth = np.linalg.norm(position - centre, axis=1)
        top.plot(frames, lens, **styles[mode])
        bottom.plot(frames, (depth - true_depth) * 1e3, **styles[mode])
        err = np.abs(lens - LENS_MM)
        print(f"{mode}: focal error median {np.median(err):.4f} mm, max {err.max():.4f} mm; depth error rms "
              f"{np.sqrt(np.mean((depth - true_depth) ** 2)) * 1e3:.2f} mm")  # fmt: skip
    top.axhline(LENS_MM, color="black", lw=0.8, ls="--", label="truth (35 mm)")
    bottom.axhline(0.0, color="black", lw=0.8, ls="--")
    for ax in (top, bottom):
        for f in glitches:
            ax.axvline(f, color="#e8b04a", lw=1.0, alpha=0.6, zorder=0)
        ax.grid(alpha=0.3)
    top.set_ylabel("focal length (mm)")
    bottom.set_ylabel("depth error (mm, at ~9.6 m)")
    bottom.set_xlabel("frame (orange: a track jumps by 30 px there)")
    top.set_title("200 frames, 16 tracks, 0.5 px noise, 3 tracks glitching: Per Frame against a Fixed lens")
    top.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    OUT.parent.mkdir(exist_ok=True)
    fig.savefig(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
