"""Benchmark: an undistorted plate of 100 HD frames, tltc.export_undistorted against Blender rendering
the same frames through its own compositor (Movie Clip -> Movie Distortion (Undistort) -> output),
in the same run, alternating, each written as PNG to a folder of its own.

    .venv/bin/python -m benchmarks.bench_undistort_plate [--frames N] [--rounds R]

Target (issue 23): at most 3x Blender's compositor. The plate is an image sequence of 8-bit PNGs
with a POLYNOMIAL lens; the time is the wall clock of the whole run (best of the rounds).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

W, H = 1920, 1080
TARGET = 3.0


def make_plate(folder, frames):
    """An image sequence of noise and a grid, frames plate_0001.png ..., and its clip with a lens."""
    rng = np.random.default_rng(0)
    base = rng.uniform(0.0, 1.0, (H, W, 4)).astype(np.float32)
    base[..., 3] = 1.0
    base[::40, :, :3] = 1.0
    base[:, ::40, :3] = 1.0
    image = bpy.data.images.new("plate", W, H, alpha=True)
    for k in range(frames):
        image.pixels.foreach_set(np.roll(base, k, axis=1).ravel())
        image.filepath_raw = os.path.join(folder, f"plate_{k + 1:04d}.png")
        image.file_format = "PNG"
        image.save()
    bpy.data.images.remove(image)
    clip = bpy.data.movieclips.load(os.path.join(folder, "plate_0001.png"))
    tc = clip.tracking.camera
    tc.units = "PIXELS"
    tc.focal_length_pixels = 1500.0
    tc.principal_point_pixels = (980.0, 530.0)
    tc.distortion_model = "POLYNOMIAL"
    tc.k1, tc.k2, tc.k3 = -0.12, 0.02, 0.0
    return clip


def compositor_scene(clip, frames, folder):
    from bl_ext.user_default.tltc.tltc_addon import versions

    scene = bpy.data.scenes.new("Blender's compositor")
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, 100
    r.engine = "BLENDER_WORKBENCH"
    r.image_settings.file_format = "PNG"
    r.filepath = os.path.join(folder, "frame_")
    scene.frame_start, scene.frame_end = 1, frames
    if versions.COMPOSITOR_GROUP:
        tree = bpy.data.node_groups.new("Undistort", "CompositorNodeTree")
        versions.set_compositor(scene, tree)
    else:
        tree = versions.scene_tree(scene)
        tree.nodes.clear()
    out = versions.output_node(tree)
    source = tree.nodes.new("CompositorNodeMovieClip")
    source.clip = clip
    node = tree.nodes.new("CompositorNodeMovieDistortion")
    node.clip = clip
    versions.set_distortion_mode(node, "UNDISTORT")
    tree.links.new(source.outputs["Image"], node.inputs["Image"])
    tree.links.new(node.outputs["Image"], out.inputs[0])
    return scene


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    root = tempfile.mkdtemp(prefix="tltc-bench-plate-")
    try:
        os.makedirs(os.path.join(root, "plate"))
        clip = make_plate(os.path.join(root, "plate"), args.frames)
        ours = bpy.context.scene
        ours.render.resolution_x, ours.render.resolution_y = W, H
        ours.render.image_settings.file_format = "PNG"
        ours.frame_start, ours.frame_end = 1, args.frames
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        ours.collection.objects.link(cam)
        ours.camera = cam
        cam.tltc.clip = clip
        theirs = compositor_scene(clip, args.frames, os.path.join(root, "blender"))
        times = {"tltc.export_undistorted": [], "Blender's compositor": []}
        for _ in range(args.rounds):
            folder = os.path.join(root, "tltc")
            shutil.rmtree(folder, ignore_errors=True)
            os.makedirs(folder)
            t0 = time.perf_counter()
            assert bpy.ops.tltc.export_undistorted(directory=folder, frame_start=1, frame_end=args.frames) == {
                "FINISHED"}  # fmt: skip
            times["tltc.export_undistorted"].append(time.perf_counter() - t0)
            assert len(os.listdir(folder)) == args.frames
            t0 = time.perf_counter()
            with bpy.context.temp_override(scene=theirs):
                bpy.ops.render.render(animation=True)
            times["Blender's compositor"].append(time.perf_counter() - t0)
        print(f"\nUndistorted plate: {args.frames} frames of {W}x{H} PNG, POLYNOMIAL lens, Blender "
              f"{bpy.app.version_string} (best of {args.rounds} rounds, alternating)\n")  # fmt: skip
        print("| run | best s | per frame ms |")
        print("|---|---:|---:|")
        for name, t in times.items():
            print(f"| {name} | {min(t):.1f} | {1000 * min(t) / args.frames:.0f} |")
        ratio = min(times["tltc.export_undistorted"]) / min(times["Blender's compositor"])
        print(f"\nratio {ratio:.2f} (target at most {TARGET:g})")
        if ratio > TARGET:
            sys.exit(1)
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
