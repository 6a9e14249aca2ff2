"""The report of bench_solve: the markdown tables, the target checks, the notes, and the files
benchmarks/results.md and benchmarks/solve_time.png."""

from __future__ import annotations

import math
import os
import platform

import cv2
import matplotlib
import numpy as np
import scipy

from benchmarks import harness, scenes
from benchmarks.peers import gleicher_witkin

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

SIZES = harness.SIZES
REFINE_MS = 0.15  # target for the refinement with 20 pins, 7 and 6 DOF (median)
# The refinement at m = 100,000 must stay no slower than before the work on it: the best-of
# figures of benchmarks/results.md as of commit 9b88d95 (core.solve's default call, which did
# not restart there, so the refinement alone), with an allowance for machine noise.
BEFORE_BIG = {"core7r": 63.6e-3, "core6r": 60.3e-3}
NOISE_ALLOWANCE = 0.05
# The median table: (column, solver), the refinements next to the one-off call and OpenCV.
MEDIAN_COLUMNS = [
    ("core7 refine", "core7r"),
    ("core7 one-off", "core7"),
    ("cv7", "cv7"),
    ("core6 refine", "core6r"),
    ("core6 one-off", "core6"),
    ("pnp6", "pnp6"),
]


def fmt_ms(seconds):
    return "—" if seconds is None else f"{seconds * 1e3:.3g}" if seconds < 1 else f"{seconds * 1e3:.0f}"


def fmt_rms(value):
    return "—" if value is None else f"{value:.9f}"


def fmt_ratio(a, b):
    return "—" if a is None or b is None else f"{a / b:.2f}"


def _row(cells):
    return "| " + " | ".join(cells) + " |"


def tables(results, solvers):
    """The markdown tables: times and rms side by side, and the convergence of each run."""
    names = [s.name for s in solvers]
    head = ["m"]
    for name in names:
        head += [f"{name} ms", f"{name} rms"]
    head += ["OpenCV7/core7", "solvePnP/core6"]
    lines = [_row(head), "|" + "---:|" * len(head)]
    for m in SIZES:
        row = [str(m)]
        for name in names:
            r = results[m].get(name)
            row += [fmt_ms(r and r["time"]), fmt_rms(r and r["rms"])]
        t = {n: results[m][n]["time"] for n in names if n in results[m]}
        row += [fmt_ratio(t.get("cv7"), t.get("core7")), fmt_ratio(t.get("pnp6"), t.get("core6"))]
        lines.append(_row(row))

    conv = [_row(["m", *names]), "|" + "---:|" * (len(names) + 1)]
    for m in SIZES:
        row = [str(m)]
        for name in names:
            r = results[m].get(name)
            if r is None:
                row.append("—")
                continue
            own = {True: "yes", False: "NO", None: "n/a"}[r["converged"]]
            opt = "opt" if r["at_optimum"] else "NOT opt"
            it = "" if r["iterations"] is None else f", {r['iterations']} {'fev' if name == 'scipy7' else 'it'}"
            row.append(f"{own}/{opt}{it}, x{r['repeats']}")
        conv.append(_row(row))
    return "\n".join(lines), "\n".join(conv)


def median_table(results):
    """The refinement (restart=False) and the one-off call (default restart=True) of core next to
    OpenCV, medians of the same run, at the sizes the refinements were timed."""
    head = ["m", *[f"{col} ms" for col, _ in MEDIAN_COLUMNS], "cv7/core7 refine", "pnp6/core6 refine"]
    lines = [_row(head), "|" + "---:|" * len(head)]
    for m in SIZES:
        if "core7r" not in results[m]:
            continue
        med = {n: r["median"] for n, r in results[m].items()}
        row = [str(m), *[fmt_ms(med.get(name)) for _, name in MEDIAN_COLUMNS]]
        row += [fmt_ratio(med.get("cv7"), med.get("core7r")), fmt_ratio(med.get("pnp6"), med.get("core6r"))]
        lines.append(_row(row))
    return "\n".join(lines)


def target_checks(results):
    """(label, passed, detail) for each target."""
    checks = []
    small, big = SIZES[0], SIZES[-1]
    c7, o7 = results[small]["core7"], results[small]["cv7"]
    checks.append(
        (
            f"m={small}: core 7-DOF < 0.5 ms and <= OpenCV 7-DOF",
            c7["time"] < 0.5e-3 and c7["time"] <= o7["time"],
            f"core7 {fmt_ms(c7['time'])} ms, OpenCV7 {fmt_ms(o7['time'])} ms",
        )
    )
    c7, o7 = results[big]["core7"], results[big]["cv7"]
    checks.append(
        (
            f"m={big}: core 7-DOF at least 3x faster than OpenCV 7-DOF",
            o7["time"] >= 3.0 * c7["time"],
            f"OpenCV7/core7 = {o7['time'] / c7['time']:.2f}",
        )
    )
    # The target is at m = 100,000; below that solvePnP's C++ loop beats numpy's per-call
    # overhead, and the ratios at every m are printed so that stays visible.
    ratios = ", ".join(f"{m}: {results[m]['pnp6']['time'] / results[m]['core6']['time']:.2f}" for m in SIZES)
    checks.append(
        (
            f"m={big}: core 6-DOF no slower than solvePnP",
            results[big]["core6"]["time"] <= results[big]["pnp6"]["time"],
            f"solvePnP/core6 = {ratios}",
        )
    )
    lo = SIZES[2]
    slope = math.log(results[big]["core7"]["time"] / results[lo]["core7"]["time"]) / math.log(big / lo)
    checks.append(
        (
            f"core 7-DOF time grows linearly in m (log-log slope from m={lo} to {big} at most 1.1)",
            slope <= 1.1,
            f"slope {slope:.2f}",
        )
    )
    for ours, theirs in (("core7", "cv7"), ("core6", "pnp6")):
        worse = [m for m in SIZES if results[m][ours]["rms"] > results[m][theirs]["rms"] * (1 + 1e-9)]
        rel = ", ".join(
            f"{m}: {(results[m][ours]['rms'] - results[m][theirs]['rms']) / results[m][theirs]['rms']:+.1e}"
            for m in SIZES
        )
        checks.append(
            (
                f"{ours} rms <= {theirs} rms (+1e-9 relative, every m)",
                not worse,
                f"(ours - theirs) / theirs = {rel}" + (f"; worse at m = {worse}" if worse else ""),
            )
        )
    checks += refinement_checks(results)
    return checks


def refinement_checks(results):
    """The targets of the refinement (restart=False): fast with 20 pins, no slower at m = 100,000."""
    small, big = SIZES[0], SIZES[-1]
    s = results[small]
    checks = [
        (
            f"m={small}: core refinement ≤ {REFINE_MS:g} ms (7 and 6 DOF)",
            max(s["core7r"]["median"], s["core6r"]["median"]) <= REFINE_MS * 1e-3,
            f"medians: core7 refine {fmt_ms(s['core7r']['median'])} ms, core6 refine "
            f"{fmt_ms(s['core6r']['median'])} ms; one-off core7 {fmt_ms(s['core7']['median'])} ms, core6 "
            f"{fmt_ms(s['core6']['median'])} ms; OpenCV7 {fmt_ms(s['cv7']['median'])} ms, solvePnP "
            f"{fmt_ms(s['pnp6']['median'])} ms",
        )
    ]
    b = results[big]
    limit = {n: t * (1 + NOISE_ALLOWANCE) for n, t in BEFORE_BIG.items()}
    checks.append(
        (
            f"m={big}: no slower than before",
            all(b[n]["time"] <= limit[n] for n in BEFORE_BIG),
            f"best of repeats: core7 refine {fmt_ms(b['core7r']['time'])} ms (before "
            f"{fmt_ms(BEFORE_BIG['core7r'])}), core6 refine {fmt_ms(b['core6r']['time'])} ms (before "
            f"{fmt_ms(BEFORE_BIG['core6r'])}), {NOISE_ALLOWANCE:.0%} allowed for machine noise; medians "
            f"{fmt_ms(b['core7r']['median'])} and {fmt_ms(b['core6r']['median'])} ms; one-off best "
            f"{fmt_ms(b['core7']['time'])} and {fmt_ms(b['core6']['time'])} ms",
        )
    )
    return checks


def environment():
    return (
        f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__} "
        f"({cv2.getNumThreads()} threads), scipy {scipy.__version__}; {platform.machine()}, "
        f"{platform.processor() or 'cpu'}, {os.cpu_count()} cores"
    )


def notes():
    R = harness.REPEATS
    return [
        f"Scene: m points uniform in a 4 x 4 x 2 box, camera {scenes.DISTANCE:g} units away, focal "
        f"{scenes.FOCAL:g} px, principal point at the centre of {scenes.IMAGE[0]} x {scenes.IMAGE[1]}, gaussian "
        f"noise σ = {scenes.NOISE:g} px, seed {scenes.SEED}. Start: {scenes.START_DEGREES:g}° rotation, focal "
        f"{scenes.START_FOCAL:.0%} low, position {scenes.START_DISTANCE:.0%} of the distance off; the same start "
        f"for every solver.",
        "Times: best of repeats (up to "
        + ", ".join(f"{R[m]} at m={m}" for m in SIZES)
        + f"; at least {harness.MIN_REPEATS} unless one run exceeds the {harness.CELL_BUDGET:g} s cell budget), "
        f"in back-to-back blocks taking turns across the solvers ({harness.ROUNDS} rounds), solver call only "
        f"(inputs prepared beforehand).",
        "core7 / core6 (the main table; 'one-off' in the median table): core.solve with its default restart=True, "
        "the call of a one-off solve. Today it refines the given start and tries a second start from "
        "core.initialize only when that fails (no convergence or rms > 4 px), which does not happen here; it is "
        "to try that second start on every one-off solve. 'refine': core.solve(..., restart=False), the "
        "refinement of the given start alone (what a drag step calls).",
        f"Median table: medians of the same timed calls (one-off, cv7, pnp6 are the main table's runs); the "
        f"refinements are timed in the same run, taking turns with the others, at m={SIZES[0]} and m={SIZES[-1]} "
        f"only. 'no slower than before' compares best of repeats with the best-of figures recorded before "
        f"(commit 9b88d95: {fmt_ms(BEFORE_BIG['core7r'])} ms 7-DOF, {fmt_ms(BEFORE_BIG['core6r'])} ms 6-DOF), "
        f"measured in an earlier run, so a change in the speed of the machine shows up there too.",
        "cv7 (calibrateCamera) takes no extrinsic guess: it computes its own initial pose (DLT + LM) from "
        "the start's focal, then refines all 7 parameters; criteria (COUNT+EPS, 100, 1e-12).",
        "pnp6 (solvePnP ITERATIVE) uses OpenCV's fixed internal LM termination (20 iterations).",
        "scipy7: least_squares(method='lm'), 2-point numerical jacobian, default tolerances (1e-8).",
        f"gw8: the Gleicher-Witkin 2m x 2m Lagrange system, solved with np.linalg.lstsq (J J^T is singular); "
        f"m <= {gleicher_witkin.MAX_M} only.",
        "rms: sqrt(mean over points of squared pixel distance), float64, same function for all solvers.",
        "Convergence: solver's own verdict (n/a: calibrateCamera reports none) / 'opt' when its rms is "
        "within 1e-6 relative of the best of the solvers with the same DOF; iterations (it) or "
        "function evaluations (fev); xN = repeats timed.",
    ]


def check_lines(checks):
    return [f"{'PASS' if ok else 'FAIL'}  {label}: {detail}" for label, ok, detail in checks]


def markdown(main_table, refine_table, conv_table, checks, elapsed):
    return "\n".join(
        [
            "# core.solve benchmark",
            "",
            environment(),
            "",
            "## Time (ms) and rms (px)",
            "",
            main_table,
            "",
            "### Refinement and one-off solve next to OpenCV (median ms, same run)",
            "",
            refine_table,
            "",
            "## Convergence",
            "",
            conv_table,
            "",
            "## Targets",
            "",
            *[f"- {line}" for line in check_lines(checks)],
            "",
            "## Notes",
            "",
            *[f"- {n}" for n in notes()],
            "",
            f"Total benchmark runtime: {elapsed:.1f} s.",
            "",
        ]
    )


def plot(results, solvers, path):
    fig, ax = plt.subplots(figsize=(8, 5.5))
    markers = "osD^vx"
    for s, marker in zip(solvers, markers, strict=True):
        ms = [m for m in SIZES if s.name in results[m]]
        style = "--" if s.dof == 6 else "-"
        ax.loglog(
            ms, [results[m][s.name]["time"] * 1e3 for m in ms], style, marker=marker, label=f"{s.name}: {s.label}"
        )
    ax.set_xlabel("points m")
    ax.set_ylabel("time per solve (ms, best of repeats)")
    ax.set_title("Camera solve time from a 10°, 10% focal, 5% distance start (σ = 1 px)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

