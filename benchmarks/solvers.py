"""The lineup of bench_solve: core's own solves and the peers', each a factory
make(points, targets, start) -> (run, finish) as described in benchmarks.peers.

    core7          core.solve(points, targets, start): the default call of a one-off solve
                   (restart=True: it may also try a start from core.initialize)
    core6          the same with lock=("focal",)
    cv7            cv2.calibrateCamera, one view, everything but the focal fixed
    pnp6           cv2.solvePnP(SOLVEPNP_ITERATIVE, useExtrinsicGuess=True) from the start pose
    scipy7         scipy.optimize.least_squares(method="lm"), numerical jacobian
    gw8            Gleicher & Witkin's 2m x 2m formulation (m <= 1000 only)
    core7 refine   core.solve(points, targets, start, restart=False): the refinement alone
    core6 refine   the same with lock=("focal",)

The refinements are timed at the smallest and largest size only, in the same run as the rest.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import core
from benchmarks.peers import Outcome, gleicher_witkin, opencv, scipy_lsq


@dataclass(frozen=True)
class Solver:
    name: str
    label: str
    make: Callable
    dof: int  # 7 = focal + position + rotation, 6 = focal held at the start's
    max_m: int | None = None  # the largest m it runs at
    sizes: tuple[int, ...] | None = None  # only these m, when given

    def runs_at(self, m: int) -> bool:
        return (self.max_m is None or m <= self.max_m) and (self.sizes is None or m in self.sizes)


def core_solve(**options):
    """A factory timing core.solve(points, targets, start, **options)."""

    def make(points, targets, start):
        def run():
            return core.solve(points, targets, start, **options)

        return run, _finish_core

    return make


def _finish_core(sol):
    cam = sol.camera
    return Outcome(cam.focal, cam.rotation_matrix, np.array(cam.position), sol.converged, sol.iterations)


def lineup(sizes: tuple[int, ...]) -> tuple[list[Solver], list[Solver]]:
    """(the main solvers, in the order of the tables and the plot; the refinements, timed at the
    first and last of sizes only)."""
    main = [
        Solver("core7", "core 7-DOF", core_solve(), 7),
        Solver("core6", "core 6-DOF", core_solve(lock=("focal",)), 6),
        Solver("cv7", "OpenCV calibrateCamera 7-DOF", opencv.make_calibrate7, 7),
        Solver("pnp6", "OpenCV solvePnP 6-DOF", opencv.make_pnp6, 6),
        Solver("scipy7", "scipy least_squares lm 7-DOF", scipy_lsq.make_lm7, 7),
        Solver("gw8", "Gleicher-Witkin 2m x 2m (f, t, q)", gleicher_witkin.make8, 7, max_m=gleicher_witkin.MAX_M),
    ]
    ends = (sizes[0], sizes[-1])
    refine = [
        Solver("core7r", "core 7-DOF refine (restart=False)", core_solve(restart=False), 7, sizes=ends),
        Solver(
            "core6r", "core 6-DOF refine (restart=False)", core_solve(lock=("focal",), restart=False), 6, sizes=ends
        ),  # fmt: skip
    ]
    return main, refine
