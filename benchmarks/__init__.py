"""Benchmarks of tltc (not part of make test, never shipped in the extension). Run from the
repository root as modules, e.g. `.venv/bin/python -m benchmarks.bench_solve`, or all with `make bench`.

    scenes            the synthetic scene every benchmark shares: cameras, points, noisy targets, rms
    solvers           the lineup of bench_solve: core's solves and the peers, as timed factories
    peers/            one module per peer: OpenCV, scipy, Gleicher-Witkin
    harness           the interleaved timing of one size, and the sweep over the sizes
    report            the tables, target checks, notes, results.md and solve_time.png
    bench_solve       core.solve against the peers (main of the above)
    bench_robust      from nothing and with outliers, against OpenCV
    bench_drag        one viewport drag step in bpy
    bench_animation   solve_animation in bpy against the bare frame loop
    bench_object      object tracking (Solve For Object): its drag step against a camera's, and
                      its solve_animation against the frame loop
"""
