"""The restart policy: which starts a solve refines from, and which result it keeps.

A small rms is no proof of the right optimum (a facade of 4 pins seen from a start facing away
ends at 0.1 px with the focal length far off), so a one-off solve always also refines from the
start computed from the pins alone and keeps the better of the two. A warm start (a drag's
steps, an animation's later frames) refines from the given camera only: it must never jump.
"""

from __future__ import annotations

from . import envelope
from .camera import Camera
from .problem import Problem
from .refine import refine
from .solution import Solution
from .start import initial_camera, line_start

_EXACT = 1e-9  # rms per pixel of the image's extent below which a fit is exact to the arithmetic


def solve_problem(problem: Problem, camera: Camera, *, initialize=False, restart=True, restart_rms=4.0,
                  max_iterations=100, tolerance=1e-12) -> Solution:  # fmt: skip
    """Refine from the given camera (or, with initialize, from the pins alone only). restart (a
    one-off solve): also refine from the pins alone whenever they allow a start (enough pins for
    core.initialize and more equations than free parameters) and keep the better optimum.
    restart_rms is no longer used: every one-off solve tries both starts."""
    sol = None
    if not initialize:
        sol = judged(problem, refine(problem, camera, max_iterations, tolerance))
    # With line pins a one-off solve always tries the start from the pins alone: three directions
    # of two segments each are exactly determined, and a local solve from a poor start can run
    # off to a focal length of 0 or infinity.
    if initialize or (restart and (problem.redundancy > 0 or problem.lined)):
        notes = ()
        if problem.lined:
            start, notes = line_start(problem, camera)
        else:
            start = initial_camera(problem, camera)
        if start is None and sol is None:
            if problem.lined:
                raise ValueError("cannot start from nothing: these point, edge and direction pins fix no camera")
            if camera.orthographic:
                raise ValueError("an orthographic camera cannot start from nothing with these pins: it needs 3")
            raise ValueError("cannot start from nothing: that needs 6 pins, or 4 on one plane")
        if start is not None:
            other = judged(problem, refine(problem, start, max_iterations, tolerance, start_name="initialize"))
            if sol is None:
                sol = other
            else:
                iterations = sol.iterations + other.iterations  # the work of both starts
                sol = (other if better(other, sol, problem) else sol).replace(iterations=iterations)
        if notes:
            sol = sol.replace(notes=notes)
    return sol


def judged(problem: Problem, sol: Solution) -> Solution:
    """sol, or when it leaves the sane envelope (core.envelope) sol marked degenerate: not converged."""
    bad = envelope.check(problem, sol.camera, sol.residuals, sol.rms)
    if bad is None:
        return sol
    return sol.replace(degenerate=bad, converged=False, message=f"{sol.message}; {bad.message}")


def better(a: Solution, b: Solution, problem: Problem) -> bool:
    """Is solution a better than b: a sane result beats a degenerate one, converged beats not
    converged, then the lower rms. When both fit exactly (rms at round-off level) neither is
    better: b, the given start's, stays, so an exactly determined solve moves the camera as
    little as it can."""
    if (a.degenerate is None) != (b.degenerate is None):
        return a.degenerate is None
    if a.converged != b.converged:
        return a.converged
    exact = _EXACT * (1.0 + problem.extent)
    if a.rms <= exact and b.rms <= exact:
        return False
    # Line pins: directions fit half-turned cameras equally well, so optima within the iteration's
    # tolerance of each other are one fit, and the given start's stays.
    return a.rms < b.rms * (1.0 - (1e-6 if problem.lined else 1e-9))
