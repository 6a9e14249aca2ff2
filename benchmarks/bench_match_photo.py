"""Benchmark: Match Photo on a real photo and on a 12-megapixel one, upright as stored and stored
sideways (EXIF orientation 6, where it writes an upright PNG copy), next to Pillow doing the same
image work (open, exif_transpose, save PNG) and reading the same metadata, in one run.

    .venv/bin/python -m benchmarks.bench_match_photo

The photo is ../shared/external/exif-samples/hdr_canon_hdr_NO.jpg (2048 x 1536, orientation 6),
and the same picture at twice the size (4096 x 3072) written here; nothing is written beside the
shared data (copies go to a temporary folder).
"""

import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from devtools import blender_extension

blender_extension.isolate_user_folder()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from exif_writer import with_exif  # noqa: E402

from realdata import EXTERNAL  # noqa: E402

ROUNDS = 3
SAMPLE = EXTERNAL / "exif-samples" / "hdr_canon_hdr_NO.jpg"


def median_seconds(fn, rounds=ROUNDS):
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bigger(path, out_dir):
    """The sample's stored pixels at twice the size, as a JPEG with the sample's metadata (orientation 6)."""
    img = bpy.data.images.load(str(path), check_existing=False)
    w, h = img.size
    a = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(a)
    bpy.data.images.remove(img)
    a = np.repeat(np.repeat(a.reshape(h, w, 4), 2, axis=0), 2, axis=1)
    out = bpy.data.images.new("big", 2 * w, 2 * h, alpha=False)
    out.pixels.foreach_set(a.ravel())
    out.filepath_raw, out.file_format = str(out_dir / "plain.jpg"), "JPEG"
    out.save()
    bpy.data.images.remove(out)
    data = (out_dir / "plain.jpg").read_bytes()
    return with_exif(data, orientation=6, focal=57.019, make="Canon", model="Canon PowerShot SX60 HS"), data


def bench_match(path):
    def run():
        bpy.ops.wm.read_homefile(use_empty=True)
        for clip in list(bpy.data.movieclips):
            bpy.data.movieclips.remove(clip)
        bpy.ops.tltc.match_photo(filepath=str(path), new_camera=True)

    return median_seconds(run)


def bench_pillow(path, out_dir):
    from PIL import Image, ImageOps

    def run():
        with Image.open(path) as im:
            im.getexif()
            ImageOps.exif_transpose(im).save(out_dir / "pillow.upright.png")

    return median_seconds(run)


def bench_metadata(path):
    import exifread
    from PIL import Image

    def ours():
        with open(path, "rb") as f:
            exifread.process_file(f, details=False, extract_thumbnail=False)

    def theirs():
        with Image.open(path) as im:
            exif = im.getexif()
            exif.get_ifd(0x8769)

    return median_seconds(ours, 20), median_seconds(theirs, 20)


def main():
    if not SAMPLE.is_file():
        print(f"skipped: {SAMPLE} not found (set TLTC_EXTERNAL_DATA)")
        return
    blender_extension.install(blender_extension.build(Path(tempfile.mkdtemp())))
    work = Path(tempfile.mkdtemp(prefix="tltc-bench-photo-"))
    rotated_small = Path(shutil.copy(SAMPLE, work / "small6.jpg"))
    rotated_big, upright_big = bigger(SAMPLE, work)
    (work / "big6.jpg").write_bytes(rotated_big)
    (work / "big1.jpg").write_bytes(with_exif(upright_big, orientation=1, focal=57.019))
    rows = []
    for label, path in (
        ("2048 x 1536, orientation 6 (the real photo)", rotated_small),
        ("4096 x 3072, orientation 1", work / "big1.jpg"),
        ("4096 x 3072, orientation 6", work / "big6.jpg"),
    ):
        ours = bench_match(path)
        theirs = bench_pillow(path, work) if "orientation 6" in label else None
        rows.append((label, ours, theirs))
    ours_meta, theirs_meta = bench_metadata(rotated_small)
    print("| photo | tltc.match_photo | Pillow: open, exif_transpose, save PNG |")
    print("|---|---:|---:|")
    for label, ours, theirs in rows:
        print(f"| {label} | {ours:.2f} s | {'' if theirs is None else f'{theirs:.2f} s'} |")
    print(f"| metadata only (ExifRead, bundled) vs Pillow getexif | {ours_meta * 1e3:.2f} ms | "
          f"{theirs_meta * 1e3:.2f} ms |")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
