"""Benchmark: core.stmap's STMaps of 1920x1080 and 3840x2160 plates, each direction, each of Blender's
four lens models, at the overscan size of an 8 px margin.

    .venv/bin/python -m benchmarks.bench_stmap

Targets (issue 23): an HD map in at most 1 s, a 4K one in at most 4 s (numpy, vectorised). The
time is the best of a few calls; the median is printed beside it.
"""

from __future__ import annotations

import sys

from benchmarks.harness import time_interleaved
from core import stmap
from core.distortion import Distortion

SIZES = {"HD": ((1920, 1080), 1500.0, 1.0), "4K": ((3840, 2160), 3000.0, 4.0)}  # size, focal, target s
MARGIN = 8


def lenses(size):
    return {
        "POLYNOMIAL": Distortion("POLYNOMIAL", (-0.2, 0.05, -0.01)),
        "DIVISION": Distortion("DIVISION", (-0.1, 0.02)),
        "NUKE": Distortion("NUKE", (0.05, 0.01), size),
        "BROWN": Distortion("BROWN", (-0.2, 0.05, 0.01, -0.002, 0.003, -0.002)),
    }


def main():
    print(f"STMaps at the overscan size of a {MARGIN} px margin (best / median of repeats, s)\n")
    print("| plate | model | direction | map size | best s | median s | target s |")
    print("|---|---|---|---|---:|---:|---:|")
    failed = []
    for label, (size, focal, target) in SIZES.items():
        pp = (0.52 * size[0], 0.48 * size[1])
        for model, lens in lenses(size).items():
            frame = stmap.overscan_frame(lens, focal, pp, 1.0, size, MARGIN)
            runs = {d: (lambda d=d: stmap.stmap(d, lens, focal, pp, 1.0, size, frame)) for d in stmap.DIRECTIONS}
            timings = time_interleaved(runs, 3)
            for direction, t in timings.items():
                shape = t.output.shape
                print(f"| {label} | {model} | {direction} | {shape[1]}x{shape[0]} | {t.best:.2f} | {t.median:.2f} "
                      f"| {target:.0f} |")  # fmt: skip
                if t.best > target:
                    failed.append(f"{label} {model} {direction}: {t.best:.2f} s > {target} s")
    if failed:
        print("\nover target:\n" + "\n".join(failed))
        sys.exit(1)


if __name__ == "__main__":
    main()
