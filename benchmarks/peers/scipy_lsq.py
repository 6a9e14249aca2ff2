"""scipy.optimize.least_squares(method="lm"), 7 DOF, as a Python user would write it."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from benchmarks.peers import Outcome


def make_lm7(points, targets, start):
    """x = (f, C, rotation vector of R), absolute, the default numerical jacobian and tolerances."""
    pp = np.asarray(start.principal_point)

    def residual(x):
        R = Rotation.from_rotvec(x[4:7]).as_matrix()
        X = (points - x[1:4]) @ R.T
        return (x[0] * X[:, :2] / X[:, 2:3] + pp - targets).ravel()

    x0 = np.concatenate([[start.focal], start.position, Rotation.from_matrix(start.rotation_matrix).as_rotvec()])

    def run():
        return least_squares(residual, x0, method="lm")

    def finish(res):
        x = res.x
        R = Rotation.from_rotvec(x[4:7]).as_matrix()
        return Outcome(float(x[0]), R, x[1:4].copy(), bool(res.success), res.nfev)

    return run, finish
