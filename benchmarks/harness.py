"""The timing harness: every solver of one size timed in interleaved blocks, and the sweep over
the sizes that turns each solver's last output into its time, rms and convergence."""

from __future__ import annotations

import gc
import math
import statistics
import sys
import time
from dataclasses import dataclass

from benchmarks import scenes

SIZES = (20, 100, 1000, 10000, 100000)
# Most repeats per size, and the wall-clock budget of one (solver, m) cell: a solver stops
# repeating once it has done MIN_REPEATS and spent the budget, so a slow one is not run dozens
# of times.
REPEATS = {20: 300, 100: 200, 1000: 50, 10000: 15, 100000: 7}
MIN_REPEATS = 5
CELL_BUDGET = 4.0  # seconds
ROUNDS = 3  # the repeats of each size are split into this many interleaved blocks per solver


@dataclass
class Timing:
    best: float  # seconds
    median: float  # seconds
    repeats: int
    output: object  # of the last call


def time_interleaved(runs, max_repeats, rounds=ROUNDS) -> dict[str, Timing]:
    """{name: Timing} for the runs of one size.

    Like timeit.repeat: each solver runs in blocks of back-to-back calls (warm caches, as in a
    tight loop) and the best single call counts; the median of the same calls is kept too. The
    blocks take turns across the solvers over `rounds` rounds (ROUNDS unless told), so that a slow
    spell of the machine does not land on one solver only. A solver drops out after max_repeats calls, or once it has
    done MIN_REPEATS and spent CELL_BUDGET seconds (a single call longer than the budget is made
    only once). The garbage collector is off while timing, as in timeit.
    """
    block = max(1, math.ceil(max_repeats / rounds))
    times = {name: [] for name in runs}
    spent = dict.fromkeys(runs, 0.0)
    last = dict.fromkeys(runs)
    active = list(runs)
    enabled = gc.isenabled()
    gc.disable()
    try:
        while active:
            for name in list(active):
                for _ in range(block):
                    t0 = time.perf_counter()
                    out = runs[name]()
                    dt = time.perf_counter() - t0
                    times[name].append(dt)
                    spent[name] += dt
                    last[name] = out
                    n = len(times[name])
                    done = n >= max_repeats or (spent[name] > CELL_BUDGET and (n >= MIN_REPEATS or dt > CELL_BUDGET))
                    if done:
                        active.remove(name)
                        break
    finally:
        if enabled:
            gc.enable()
    return {name: Timing(min(ts), statistics.median(ts), len(ts), last[name]) for name, ts in times.items()}


def warm_up(solvers, truth, start):
    """One untimed run of each solver on a small scene: imports, caches, first-call costs."""
    points, targets = scenes.scene(SIZES[0], truth)
    for s in solvers:
        run, finish = s.make(points, targets, start)
        finish(run())


def measure(solvers, truth, start, log=sys.stderr) -> dict[int, dict[str, dict]]:
    """results[m][name] = dict(time (best s), median (s), repeats, rms, converged, iterations,
    at_optimum) for every size and every solver that runs at it, all from the same start."""
    results = {}
    for m in SIZES:
        points, targets = scenes.scene(m, truth)
        runs, finishers = {}, {}
        for s in solvers:
            if s.runs_at(m):
                runs[s.name], finishers[s.name] = s.make(points, targets, start)
        results[m] = {}
        for name, t in time_interleaved(runs, REPEATS[m]).items():
            o = finishers[name](t.output)
            r = results[m][name] = dict(
                time=t.best,
                median=t.median,
                repeats=t.repeats,
                rms=scenes.rms(o.focal, o.R, o.C, start.principal_point, points, targets),
                converged=o.converged,
                iterations=o.iterations,
            )
            print(
                f"  m={m:>6} {name:>6}: {t.best * 1e3:10.3f} ms  median {t.median * 1e3:10.3f} ms  "
                f"rms {r['rms']:.9f}  (x{t.repeats})",
                file=log,
                flush=True,
            )
        # "At the optimum": within 1e-6 relative of the best rms among the solvers of equal DOF.
        for dof in (6, 7):
            group = [s.name for s in solvers if s.dof == dof and s.name in results[m]]
            best = min(results[m][n]["rms"] for n in group)
            for n in group:
                results[m][n]["at_optimum"] = results[m][n]["rms"] <= best * (1 + 1e-6)
    return results
