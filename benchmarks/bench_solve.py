"""Benchmark: core.solve against OpenCV, scipy and the Gleicher-Witkin formulation.

Run from the repository root:

    .venv/bin/python -m benchmarks.bench_solve

For each number of points m it builds one noisy scene (benchmarks.scenes) and times every solver
(benchmarks.solvers) from the same perturbed start camera (10 degrees, 10% focal, 5% of the
distance off the truth). Each time is the best of several repeats, the median kept as well
(time.perf_counter, garbage collector off, as timeit does), in blocks of back-to-back calls that
take turns across the solvers so that machine noise hits them alike; only the solver call is
timed, the input arrays are prepared beforehand in the layout each library wants
(benchmarks.harness).

Solvers, 7 DOF = focal + position + rotation, 6 DOF = focal held at the start's:
    core7     core.solve(points, targets, start), the default call (restart=True): "one-off"
    core6     core.solve(points, targets, start, lock=("focal",))
    cv7       cv2.calibrateCamera, one view, everything but the focal fixed (computes its own
              initial pose: it takes no extrinsic guess, only the start's focal)
    pnp6      cv2.solvePnP(SOLVEPNP_ITERATIVE, useExtrinsicGuess=True) from the start pose
    scipy7    scipy.optimize.least_squares(method="lm"), numerical (2-point) jacobian
    gw8       Gleicher & Witkin's formulation: (f, t, q), q a non-unit quaternion, the step
              dx = J^T lambda with (J J^T) lambda = -F, a 2m x 2m system (m <= 1000 only)
    core7r    core.solve(..., restart=False), the refinement alone, "core7 refine"; and core6r
              with lock=("focal",): at the smallest and largest m only, reported as medians next
              to the one-off call and OpenCV's

rms is sqrt(mean over points of the squared pixel distance), evaluated the same way (float64)
for every solver's final camera. The results go to stdout, benchmarks/results.md and a log-log
plot benchmarks/solve_time.png (benchmarks.report). The target checks at the end are a report:
the exit status is 0.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from benchmarks import harness, report, scenes, sections, solvers
from benchmarks.peers import gleicher_witkin

HERE = Path(__file__).resolve().parent


def main() -> int:
    t_start = time.perf_counter()
    gleicher_witkin.check_jacobian()
    main_solvers, refine_solvers = solvers.lineup(harness.SIZES)
    everyone = main_solvers + refine_solvers
    truth, start = scenes.cameras(np.random.default_rng(scenes.SEED))
    harness.warm_up(everyone, truth, start)
    results = harness.measure(everyone, truth, start)

    main_table, conv_table = report.tables(results, main_solvers)
    refine_table = report.median_table(results)
    checks = report.target_checks(results)
    elapsed = time.perf_counter() - t_start

    print(main_table)
    print()
    print(refine_table)
    print()
    print(conv_table)
    print()
    for line in report.check_lines(checks):
        print(line)
    print()
    for n in report.notes():
        print("note:", n)
    sections.write_section(HERE / "results.md", "bench_solve",
                         report.markdown(main_table, refine_table, conv_table, checks, elapsed))  # fmt: skip
    report.plot(results, main_solvers, HERE / "solve_time.png")
    print(f"\nwrote {HERE / 'results.md'} and {HERE / 'solve_time.png'}; total {time.perf_counter() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
