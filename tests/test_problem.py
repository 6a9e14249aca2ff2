"""core.problem: the pins, the locks, the stiffness and the free columns every solving step takes."""

import numpy as np
import pytest

from core.problem import COLUMNS, PARAMETERS, make_problem


def test_free_columns_and_redundancy_follow_the_locks():
    P, T = np.zeros((5, 3)), np.zeros((5, 2))
    assert make_problem(P, T).free == (0, 1, 2, 3, 4, 5, 6)
    assert make_problem(P, T, lock=("focal",)).free == (1, 2, 3, 4, 5, 6)
    assert make_problem(P, T, lock="rotation", solve_principal_point=True).free == (0, 1, 2, 3, 7, 8)
    assert make_problem(P, T, lock=PARAMETERS).free == ()
    assert sorted(c for k in PARAMETERS for c in COLUMNS.get(k, ())) == list(range(9))
    names = ("k1", "k2", "k3")
    assert make_problem(P, T, solve_distortion=("k2", "k1"), distortion_names=names).free[-2:] == (9, 10)
    assert make_problem(P, T, solve_distortion="k1", distortion_names=names, lock="distortion").free[-1] == 6
    with pytest.raises(ValueError, match="model"):
        make_problem(P, T, solve_distortion=("p1",), distortion_names=names)
    with pytest.raises(ValueError, match="lens distortion"):
        make_problem(P, T, solve_distortion=("k1",))
    assert make_problem(P, T).redundancy == 10 - 7
    assert make_problem(P, T, weights=[1, 0, 0, 2, 1]).redundancy == 6 - 7


def test_weights_and_subsets():
    P, T = np.arange(12.0).reshape(4, 3), np.arange(8.0).reshape(4, 2)
    problem = make_problem(P, T, weights=[1, 0, 2, 1], lock=("focal",), stiffness={"rotation": 3.0})
    assert problem.m == 3 and problem.active.tolist() == [True, False, True, True]
    assert problem.stiffness == {"focal": 1.0, "position": 1.0, "rotation": 3.0, "principal_point": 1.0,
                                 "distortion": 1.0}  # fmt: skip
    half = problem.subset([2, 3])
    assert np.array_equal(half.points, P[2:]) and half.weights.tolist() == [2, 1] and half.free == problem.free
    none = problem.with_weights(np.zeros(4))
    assert none.m == 0 and none.locked == problem.locked


def test_bad_arguments_say_what_is_wrong():
    with pytest.raises(ValueError, match="zero"):
        make_problem(np.zeros((2, 3)), np.zeros((2, 2)), weights=[0, 0])
    with pytest.raises(ValueError, match="lock"):
        make_problem(np.zeros((2, 3)), np.zeros((2, 2)), lock="zoom")
