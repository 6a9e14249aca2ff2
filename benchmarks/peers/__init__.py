"""The peers core.solve is timed against, one module each, and what they all return.

Each peer's `make(points, targets, start)` does all the data preparation (not timed) and returns
(run, finish): run() is the timed call; finish(run's output) turns it into an Outcome.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Termination for the iterative peers, comparable to core's (stop when the cost changes by less
# than 1e-12 of itself, at most 100 iterations).
MAX_ITERATIONS = 100


@dataclass
class Outcome:
    """A solver's final camera in one form for all, so rms is evaluated alike."""

    focal: float
    R: np.ndarray  # world to camera
    C: np.ndarray  # camera centre in the world
    converged: bool | None  # the solver's own verdict; None when it gives none
    iterations: int | None = None
