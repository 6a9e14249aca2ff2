"""The restart policy: which starts a solve refines from, and which result it keeps."""

from __future__ import annotations

from .camera import Camera
from .problem import Problem
from .refine import refine
from .solution import Solution
from .start import initial_camera


def solve_problem(problem: Problem, camera: Camera, *, initialize=False, restart=True, restart_rms=4.0,
                  max_iterations=100, tolerance=1e-12) -> Solution:  # fmt: skip
    """Refine from the given camera (or, with initialize, from the pins alone); when the given
    start fails and restart is on, also from the pins alone, and keep the better optimum."""
    sol = None
    if not initialize:
        sol = refine(problem, camera, max_iterations, tolerance)
    if initialize or (restart and failed(sol, restart_rms) and problem.redundancy > 0):
        start = initial_camera(problem, camera)
        if start is None and sol is None:
            if camera.orthographic:
                raise ValueError("an orthographic camera cannot start from nothing: place it roughly first")
            raise ValueError("cannot start from nothing: initialize needs 6 pins, or 4 on one plane")
        if start is not None:
            other = refine(problem, start, max_iterations, tolerance, start_name="initialize")
            if sol is None or better(other, sol):
                sol = other
    return sol


def failed(sol: Solution, restart_rms: float) -> bool:
    return (not sol.converged) or sol.rms > restart_rms


def better(a: Solution, b: Solution) -> bool:
    """Is solution a better than b: converged beats not converged, then the lower rms."""
    if a.converged != b.converged:
        return a.converged
    return a.rms < b.rms * (1.0 - 1e-9)
