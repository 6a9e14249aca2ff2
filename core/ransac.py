"""RANSAC over an estimator (calibration notes, "Robust Linear Method with RANSAC"): hypotheses from
random minimal samples, each scored by MSAC (Torr & Zisserman 2000: the sum over the pins of the
squared error capped at the threshold's square, lower is better), as many samples as give
`confidence` of drawing one all-inlier sample at the best consensus's inlier ratios (the standard
adaptive count), and the best hypothesis refined on its inliers and scored again (LO-RANSAC,
Chum, Matas & Kittler 2003).

The driver knows no pins and no cameras: an estimator (core.robust's points, core.robust_lines'
points with lines) draws a batch of hypotheses, scores the whole batch at once, says whether a
consensus means anything (`sound`: it must determine what all the pins determine) and refines one
on its inliers. A batched estimator draws many samples per round (its minimal solvers and its
scoring are numpy over the batch); one whose hypotheses are fitted one at a time draws one, and
the driver then refines every hypothesis that beats the best as it comes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Consensus:
    """The best hypothesis found: its camera, its inliers (the estimator's masks), its MSAC cost,
    and which of the first cameras given it is (None: from a sample)."""

    camera: object
    inliers: object
    cost: float
    first: int | None = None


class Estimator(Protocol):
    """What the driver asks of an estimator."""

    batch: int  # samples drawn per round
    local_first: bool  # is the first cameras' best consensus refined on its inliers too (LO), before sampling

    def draw(self, rng, n: int) -> object:
        """Hypotheses from n random samples (any number, none when every sample was degenerate; None
        when no sample can give one: the driver stops)."""

    def score(self, hypotheses) -> np.ndarray:
        """The MSAC cost of each hypothesis, (H,)."""

    def pick(self, hypotheses, i: int) -> tuple:
        """(camera, inliers) of hypothesis i of the last batch scored."""

    def consensus(self, camera) -> tuple:
        """(inliers, cost) of one camera."""

    def sound(self, inliers, camera) -> bool:
        """Does this consensus determine what all the pins determine, with an equation to spare."""

    def local(self, inliers, camera):
        """The camera refined on its inliers (LO-RANSAC's step), or None."""

    def chance(self, inliers) -> float:
        """The probability that one sample is all inliers, at this consensus's inlier ratios."""


def samples_for(chance: float, confidence: float) -> int:
    """Samples for `confidence` of drawing one all-inlier sample (the standard adaptive count; log1p:
    the chance of one all-inlier sample can be ~1e-18)."""
    return math.ceil(math.log(1.0 - confidence) / math.log1p(-chance)) if 0.0 < chance < 1.0 else 1


def ransac(estimator: Estimator, first=(), *, confidence=0.99, max_samples=300, seed=0) -> Consensus | None:
    """The best sound consensus of the cameras `first` (scored as they are, the best refined on its
    inliers when the estimator asks) and of hypotheses from up to max_samples random samples
    (numpy's default_rng(seed)), or None when none is sound. A first consensus that keeps every
    pin ends the search."""
    best, start = None, None  # start: the first cameras' best consensus, sound or not, for the count
    for k, camera in enumerate(first):
        if camera is None:
            continue
        inliers, cost = estimator.consensus(camera)
        if start is None or cost < start[1]:
            start = inliers, cost
        if (best is None or cost < best.cost) and estimator.sound(inliers, camera):
            best = Consensus(camera, inliers, cost, k)
    if best is not None:
        if estimator.local_first and estimator.chance(best.inliers) < 1.0:
            best = _local(estimator, best)
        if estimator.chance(best.inliers) >= 1.0:
            return best  # a first camera keeps every pin: no sample can do better
    rng = np.random.default_rng(seed)
    needed = samples_for(estimator.chance(start[0]), confidence) if start is not None else max_samples
    drawn = 0
    while drawn < min(needed, max_samples):
        n = min(estimator.batch, max_samples - drawn)  # a whole batch: its cost is mostly per call
        drawn += n
        hypotheses = estimator.draw(rng, n)
        if hypotheses is None:
            break
        costs = estimator.score(hypotheses)
        for i in np.argsort(costs, kind="stable"):
            if best is not None and not costs[i] < best.cost:
                break
            camera, inliers = estimator.pick(hypotheses, int(i))
            if not estimator.sound(inliers, camera):
                continue
            best = _local(estimator, Consensus(camera, inliers, float(costs[i])))
            needed = samples_for(estimator.chance(best.inliers), confidence)
            break  # the batch's best sound hypothesis, refined: the others score worse
    return best


def _local(estimator: Estimator, found: Consensus) -> Consensus:
    """LO-RANSAC: the consensus's camera refined on its inliers and scored again, kept when it is
    better and still sound."""
    better = estimator.local(found.inliers, found.camera)
    if better is not None:
        inliers, cost = estimator.consensus(better)
        if cost < found.cost and estimator.sound(inliers, better):
            return Consensus(better, inliers, cost, found.first)
    return found
