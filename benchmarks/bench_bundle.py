"""Benchmark: core.solve_bundle, cameras and unknown points solved jointly (issue 22), in one run.

    .venv/bin/python -m benchmarks.bench_bundle

1. Linear in points: 1,000 -> 10,000 points over 10 views (every tenth point known, the cameras and
   the rest started off the truth, 0.5 px noise): the median time of each size (interleaved blocks,
   benchmarks.harness) and the log-log slope from 1,000 to 10,000. Target: slope at most 1.1.
2. The Wadham survey solve (VGG's Wadham College: 5 views, 1,331 points, every third known, the
   cameras started from their known pins alone, each view's focal free): core beside scipy's
   least_squares with the Jacobian's sparsity on the same residuals, from the same start, with its
   default tolerances (the standard bundle-adjustment recipe), in the same blocks. Target: at least
   5x faster. Both optima are printed (the cost each reaches).
The table goes to stdout and benchmarks/results.md (section bench_bundle). Exit status 0.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import core
from benchmarks import sections
from benchmarks.harness import time_interleaved

HERE = Path(__file__).resolve().parent
SIZES = (1000, 2000, 5000, 10000)
VIEWS = 10
SLOPE = 1.1
FASTER = 5.0


def _points_case(n, seed=20):
    from tests.bundle_scenes import ring_scene

    rng = np.random.default_rng(seed)
    cams, P, obs = ring_scene(rng, n, VIEWS, 0.5, spread=90.0)
    free = np.ones(n, bool)
    free[::10] = False
    starts = [c.replace(position=tuple(np.asarray(c.position) + rng.normal(0.0, 0.05, 3)), focal=c.focal * 1.01)
              for c in cams]  # fmt: skip
    X, _ = core.triangulate(starts, obs)
    P0 = np.where(free[:, None], X, P)
    return lambda: core.solve_bundle(P0, obs, starts, free_points=free, shared=())


def _wadham():
    sys.path.insert(0, str(HERE.parent / "tests"))  # tests.vgg_lines imports its neighbours by name
    from tests.test_bundle import _independent, wadham_survey

    try:
        cams, published, obs, known, P0, starts = wadham_survey()
    except BaseException as absent:  # noqa: BLE001 (pytest's Skipped when the VGG data are not there)
        return str(absent), None
    ours = lambda: core.solve_bundle(P0, obs, starts, free_points=~known, shared=())  # noqa: E731
    try:
        from scipy.optimize import least_squares
    except ImportError:
        return ours, None
    x0, residuals, _, S = _independent(starts, P0, obs, ~known)
    S = S.tocsr()
    peer = lambda: least_squares(residuals, x0, jac_sparsity=S, x_scale="jac")  # noqa: E731
    return ours, peer


def main(argv=()) -> int:
    t0 = time.perf_counter()
    rows, failed = [], []
    runs = {f"{n} points": _points_case(n) for n in SIZES}
    for run in runs.values():
        run()
    t = time_interleaved(runs, 15)
    med = {n: t[f"{n} points"].median for n in SIZES}
    slope = math.log(med[SIZES[-1]] / med[SIZES[0]]) / math.log(SIZES[-1] / SIZES[0])
    for n in SIZES:
        out = t[f"{n} points"].output
        rows.append(f"| {n} points x {VIEWS} views | {med[n] * 1e3:.1f} | {out.iterations} | "
                    f"{'yes' if out.converged else 'NO'} | {float(np.sqrt(np.mean(out.rms ** 2))):.3f} |")  # fmt: skip
    verdict_slope = "PASS" if slope <= SLOPE else "FAIL"
    if slope > SLOPE:
        failed.append(f"slope {slope:.2f} > {SLOPE}")
    ours, peer = _wadham()
    wad = []
    if isinstance(ours, str):
        wad.append(f"the Wadham comparison is skipped: {ours}")
    elif peer is None:
        wad.append("scipy not installed: the Wadham comparison is skipped")
    else:
        for _ in range(2):
            ours(), peer()
        tw = time_interleaved({"core": ours, "scipy": peer}, 30)
        ratio = tw["scipy"].median / tw["core"].median
        res = tw["scipy"].output
        sol = tw["core"].output
        met = ratio >= FASTER
        if not met:
            failed.append(f"Wadham {ratio:.1f}x faster than scipy, target {FASTER:g}x")
        wad += ["| solver | median ms | best ms | cost (px^2) | evaluations |", "|---|---:|---:|---:|---:|",
                f"| core.solve_bundle | {tw['core'].median * 1e3:.1f} | {tw['core'].best * 1e3:.1f} | {sol.cost:.6f} | "
                f"{sol.iterations} iterations |",
                f"| scipy least_squares (jac_sparsity) | {tw['scipy'].median * 1e3:.1f} | "
                f"{tw['scipy'].best * 1e3:.1f} | {2 * res.cost:.6f} | {res.nfev} |", "",
                f"core is {ratio:.1f}x faster (target >= {FASTER:g}x): {'PASS' if met else 'FAIL'}"]  # fmt: skip
    head = ["# Bundle adjustment: cameras and unknown points (issue 22)", "",
            f"Python {sys.version.split()[0]}, numpy {np.__version__}", "",
            "## Linear in points", "", "| case | median ms | iterations | converged | rms px |",
            "|---|---:|---:|---:|---:|"]  # fmt: skip
    text = "\n".join(head + rows + ["", f"log-log slope 1,000 -> 10,000 points: {slope:.2f} (target <= {SLOPE}): "
                                        f"{verdict_slope}", "", "## The Wadham survey solve", ""] + wad)  # fmt: skip
    verdict = "PASS  every target" if not failed else "FAIL  " + "; ".join(failed)
    text += "\n\n" + verdict + f"\n\nTotal benchmark runtime: {time.perf_counter() - t0:.1f} s."
    print(text)
    sections.write_section(HERE / "results.md", "bench_bundle", text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
