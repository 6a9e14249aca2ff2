"""Solving through a real lens: core.solve with a camera's distortion held or solved
(core.residuals' Jacobian, core.newton's refinement), on synthetic scenes and on Zhang's and
Bouguet's published images."""

import math

import numpy as np
import pytest

from core import Camera, Distortion, solve
from core.diagnostics import DISTORTION_UNCONSTRAINED
from core.initialize import initialize
from core.quaternion import from_matrix
from core.residuals import BASE, project_points
from tests import realdata
from tests.synthetic import look_at

W, H = 1280, 720

LENSES = {
    "POLYNOMIAL": (-0.12, 0.03, 0.0),
    "DIVISION": (-0.1, 0.02),
    "NUKE": (-0.08, 0.01),
    "BROWN": (-0.12, 0.03, 0.0, 0.0, 0.002, -0.001),
}


def _scene(rng, model, m=40):
    """A camera with the given lens looking at points that fill its frame, and their distorted pixels."""
    lens = Distortion(model, LENSES[model], image_size=(W, H))
    truth = Camera(1000.0, (650.0, 350.0), look_at((0.3, -0.4, -9.0), (0.0, 0.0, 0.0)), (0.3, -0.4, -9.0), 1.0,
                   distortion=lens)  # fmt: skip
    # points spread over the whole frame, at depths 7 to 11
    uv = rng.uniform((40, 40), (W - 40, H - 40), (m, 2))
    depth = rng.uniform(7.0, 11.0, m)
    rays = np.column_stack([(uv - truth.principal_point) / truth.focal, np.ones(m)])
    X = rays * depth[:, None]
    P = X @ truth.rotation_matrix + np.asarray(truth.position)
    return truth, P, truth.project(P)


def _off(camera, frac=0.2):
    """A start 20% off: focal, distance to the origin, a few degrees, and no distortion."""
    R = camera.rotation_matrix
    turn = np.array([[1, 0, 0], [0, math.cos(0.05), -math.sin(0.05)], [0, math.sin(0.05), math.cos(0.05)]])
    lens = camera.distortion
    return camera.replace(
        focal=camera.focal * (1 + frac),
        position=tuple(np.asarray(camera.position) * (1 - frac)),
        rotation=from_matrix(turn @ R),
        distortion=Distortion(lens.model, (0.0,) * len(lens.names), lens.image_size),
    )


@pytest.mark.parametrize("model", sorted(LENSES))
def test_the_jacobian_of_points_through_each_lens_matches_finite_differences(model):
    rng = np.random.default_rng(3)
    truth, P, _ = _scene(rng, model, 12)
    truth = truth.replace(aspect=1.07)
    pr = project_points(P, truth.rotation_matrix, truth.position, truth.focal, truth.principal_point, truth.aspect,
                        truth.distortion, jacobian=True)  # fmt: skip
    assert np.allclose(pr.pixels, truth.project(P), atol=1e-9)

    def pixels(x):
        f, C, omega, pp, k = x[0], x[1:4], x[4:7], x[7:9], x[BASE:]
        angle = np.linalg.norm(omega)
        Kx = np.array([[0, -omega[2], omega[1]], [omega[2], 0, -omega[0]], [-omega[1], omega[0], 0]])
        turn = np.eye(3) + (math.sin(angle) / angle * Kx + (1 - math.cos(angle)) / angle**2 * Kx @ Kx if angle else 0)
        lens = Distortion(model, tuple(k), (W, H))
        return project_points(P, turn @ truth.rotation_matrix, C, f, pp, truth.aspect, lens).pixels

    x0 = np.concatenate(
        [[truth.focal], truth.position, [0, 0, 0], truth.principal_point, truth.distortion.coefficients]
    )  # noqa: E501
    steps = np.array([1e-3, 1e-6, 1e-6, 1e-6, 1e-7, 1e-7, 1e-7, 1e-4, 1e-4] + [1e-7] * len(LENSES[model]))
    for col, h in enumerate(steps):
        e = np.zeros_like(x0)
        e[col] = h
        numeric = (pixels(x0 + e) - pixels(x0 - e)) / (2 * h)
        scale = max(1.0, np.abs(numeric).max())
        assert np.abs(pr.J[:, :, col] - numeric).max() <= 1e-5 * scale, (model, col)


@pytest.mark.parametrize("model", sorted(LENSES))
def test_each_lens_model_is_solved_exactly_from_a_start_20_percent_off(model):
    rng = np.random.default_rng(11)
    truth, P, T = _scene(rng, model)
    names = ("k1", "k2") if model != "BROWN" else ("k1", "k2", "p1", "p2")
    start = _off(truth)
    sol = solve(P, T, start, solve_distortion=names, restart=False)
    assert sol.converged and sol.rms < 1e-6, (model, sol.message, sol.rms)
    assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-7)
    assert np.allclose(sol.camera.position, truth.position, atol=1e-6)
    for name in names:
        i = truth.distortion.names.index(name)
        assert sol.camera.distortion.coefficients[i] == pytest.approx(truth.distortion.coefficients[i], abs=1e-7)
    assert set(sol.sigma.distortion) == set(names)
    # the one-off solve (both starts) reaches the same camera
    one_off = solve(P, T, start, solve_distortion=names)
    assert one_off.converged and one_off.rms < 1e-6
    assert one_off.camera.focal == pytest.approx(truth.focal, rel=1e-7)


def test_a_held_lens_is_fitted_through_and_kept():
    rng = np.random.default_rng(5)
    truth, P, T = _scene(rng, "POLYNOMIAL")
    start = truth.replace(focal=1150.0, position=(0.5, -0.2, -8.0))
    sol = solve(P, T, start, restart=False)
    assert sol.converged and sol.rms < 1e-6
    assert sol.camera.distortion == truth.distortion
    assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-8)
    # the same pins fitted by a pinhole miss: the lens matters here
    pinhole = solve(P, T, start.replace(distortion=None))
    assert pinhole.rms > 1.0
    # lock "distortion" holds every coefficient even when named
    held = solve(P, T, _off(truth), solve_distortion=("k1",), lock="distortion", restart=False)
    assert held.camera.distortion.coefficients == (0.0, 0.0, 0.0)
    assert held.rms > 1.0


def test_solving_distortion_needs_a_lens_and_names_of_its_model():
    rng = np.random.default_rng(2)
    truth, P, T = _scene(rng, "DIVISION", 10)
    with pytest.raises(ValueError, match="lens distortion"):
        solve(P, T, truth.replace(distortion=None), solve_distortion=("k1",))
    with pytest.raises(ValueError, match="model"):
        solve(P, T, truth, solve_distortion=("k3",))


def test_a_start_from_nothing_undoes_the_lens_first_and_never_raises_on_a_bad_guess():
    rng = np.random.default_rng(8)
    lens = Distortion("POLYNOMIAL", (-0.35, 0.12, 0.0), image_size=(W, H))
    truth, P, _ = _scene(rng, "POLYNOMIAL", 30)
    truth = truth.replace(distortion=lens)
    T = truth.project(P)
    # with the lens known, the linear start is nearly the camera itself
    start = initialize(P, T, truth.principal_point, distortion=lens, focal_guess=truth.focal)
    assert start.distortion == lens
    assert abs(start.focal / truth.focal - 1) < 1e-6
    blind = initialize(P, T, truth.principal_point)
    assert abs(blind.focal / truth.focal - 1) > 10 * abs(start.focal / truth.focal - 1)
    # a guess 40% off, where the strong lens's inverse may not exist: no exception, and the solve finishes
    for guess in (0.6, 1.4):
        start = initialize(P, T, truth.principal_point, distortion=lens, focal_guess=guess * truth.focal)
        assert start.distortion == lens
        sol = solve(P, T, truth.replace(focal=guess * truth.focal), initialize=True)
        assert sol.converged and sol.rms < 1e-6
        assert sol.camera.focal == pytest.approx(truth.focal, rel=1e-7)


def test_pins_near_the_centre_cannot_see_the_lens_and_say_so():
    rng = np.random.default_rng(4)
    truth, P, T = _scene(rng, "POLYNOMIAL", 40)
    sol = solve(P, T, _off(truth), solve_distortion=("k1", "k2"))
    assert DISTORTION_UNCONSTRAINED not in [w.code for w in sol.warnings]
    pp = np.asarray(truth.principal_point)
    uv = rng.uniform(pp - 120, pp + 120, (12, 2))  # a fifth of the frame's width around the centre
    Pc = np.column_stack([(uv - pp) / truth.focal, np.ones(12)]) * 9.0 @ truth.rotation_matrix + truth.position
    Pc = Pc + rng.normal(0, 0.5, Pc.shape) * (0, 0, 1)  # some depth
    sol = solve(Pc, truth.project(Pc), truth, solve_distortion=("k1", "k2"), restart=False)
    assert DISTORTION_UNCONSTRAINED in [w.code for w in sol.warnings]


# Zhang's five images (../shared/external/zhang1998-msr-calib), each solved alone from nothing.


def _optimum_by_gauss_newton(P, T, camera, names, aspect=1.0):
    """An independent optimum of the same residuals: Gauss-Newton on a finite-difference Jacobian
    over (f, rotation vector, C, coefficients), for the test only."""
    lens = camera.distortion
    idx = [lens.names.index(k) for k in names]
    R0 = camera.rotation_matrix

    def unpack(x):
        f, rv, C, k = x[0], x[1:4], x[4:7], x[7:]
        a = np.linalg.norm(rv)
        Kx = np.array([[0, -rv[2], rv[1]], [rv[2], 0, -rv[0]], [-rv[1], rv[0], 0]])
        turn = np.eye(3) + (math.sin(a) / a * Kx + (1 - math.cos(a)) / a**2 * Kx @ Kx if a else 0)
        coeff = list(lens.coefficients)
        for i, v in zip(idx, k, strict=True):
            coeff[i] = v
        return f, turn @ R0, C, Distortion(lens.model, tuple(coeff), lens.image_size)

    def residual(x):
        f, R, C, d = unpack(x)
        return (project_points(P, R, C, f, camera.principal_point, aspect, d).pixels - T).ravel()

    x = np.concatenate([[camera.focal], [0, 0, 0], camera.position, [lens.coefficients[i] for i in idx]])
    for _ in range(30):
        r = residual(x)
        J = np.empty((len(r), len(x)))
        for j in range(len(x)):
            h = 1e-6 * max(1.0, abs(x[j]))
            e = np.zeros_like(x)
            e[j] = h
            J[:, j] = (residual(x + e) - residual(x - e)) / (2 * h)
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        x = x + dx
        if np.abs(dx).max() < 1e-12 * max(1.0, np.abs(x).max()):
            break
    f, R, C, d = unpack(x)
    return f, C, d, float(np.sqrt(np.mean(residual(x) ** 2)))


def _same_lens(a, b, camera, tol=1e-5):
    """Do two lenses bend the image the same, to `tol` px at the frame's corners and edges? (A
    flat optimum fixes a small coefficient only to ~1e-8 of itself: the cost then changes by 1e-15.)"""
    w, h = a.image_size
    edge = np.array([[0, 0], [w, 0], [0, h], [w, h], [w / 2, 0], [0, h / 2]], dtype=float)
    return (
        np.abs(
            camera.replace(distortion=a).distortion.distort(edge, camera.focal, camera.principal_point, camera.aspect)
            - b.distort(edge, camera.focal, camera.principal_point, camera.aspect)
        ).max()
        <= tol
    )


@pytest.mark.parametrize("pp", [(320.0, 240.0), (303.959, 206.585)], ids=["image-centre", "published-centre"])
def test_zhangs_images_each_solved_from_nothing_through_a_polynomial_lens_reach_the_optimum(pp):
    P, views, _, _ = realdata.zhang_raw()
    lens = Distortion("POLYNOMIAL", (0.0, 0.0, 0.0), image_size=(640, 480))
    found = []
    for T in views:
        start = Camera(800.0, pp, distortion=lens)  # no pose known: from nothing
        sol = solve(P, T, start, initialize=True, solve_distortion=("k1", "k2"))
        assert sol.converged, sol.message
        f, C, d, rms = _optimum_by_gauss_newton(P, T, sol.camera, ("k1", "k2"))
        assert sol.camera.focal == pytest.approx(f, rel=1e-6)
        assert np.allclose(sol.camera.position, C, rtol=1e-6, atol=1e-6 * np.linalg.norm(C))
        assert _same_lens(sol.camera.distortion, d, sol.camera)
        assert sol.rms / math.sqrt(2) <= rms * (1 + 1e-12)  # rms per pin = sqrt(2) x per coordinate
        found.append((sol.camera.focal, *sol.camera.distortion.coefficients[:2]))
    found = np.array(found)
    assert np.all(found[:, 1] < -0.1)  # a barrel lens, seen in every view
    if pp == (303.959, 206.585):
        # With Zhang's principal point, each view alone comes near his joint result (focal 832.5,
        # k1 -0.228601): measured 825-843 and -0.223 to -0.233. k2 scatters more (0.135-0.203).
        assert np.all(np.abs(found[:, 0] / 832.5 - 1) < 0.015)
        assert np.all(np.abs(found[:, 1] / -0.228601 - 1) < 0.03)


# OpenCV's calib1 (../shared/external/opencv-calib1-bouguet): seven views of a 7 x 5 target, BROWN k1 alone.


def test_calib1_views_each_solved_from_nothing_through_brown_k1_reach_the_optimum():
    P, views, ref, _, _ = realdata.calib1_raw()
    fx, fy, cx, cy = ref["fx"], ref["fy"], ref["cx"], ref["cy"]
    lens = Distortion("BROWN", (0.0,) * 6, image_size=(640, 480))
    found = []
    for Pv, T in zip(P, views, strict=True):
        start = Camera(800.0, (cx, cy), aspect=fy / fx, distortion=lens)
        sol = solve(Pv, T, start, initialize=True, solve_distortion=("k1",))
        assert sol.converged, sol.message
        f, C, d, rms = _optimum_by_gauss_newton(Pv, T, sol.camera.replace(aspect=fy / fx), ("k1",), fy / fx)
        assert sol.camera.focal == pytest.approx(f, rel=1e-6)
        assert _same_lens(sol.camera.distortion, d, sol.camera)
        assert sol.rms / math.sqrt(2) <= rms * (1 + 1e-12)
        found.append((sol.camera.focal, sol.camera.distortion.coefficients[0]))
    found = np.array(found)
    # Bouguet's joint result: fc = (809.95, 806.56), k1 = -0.128 (with k2 = -0.394): one view of 35
    # corners alone lands within a few percent of fx, and k1 takes up what k2 cannot say.
    assert np.all(np.abs(found[:, 0] / fx - 1) < 0.05)
    assert np.all(found[:, 1] < 0.0)


def test_robust_solves_through_the_lens_find_the_pins_that_are_off():
    rng = np.random.default_rng(21)
    truth, P, T = _scene(rng, "BROWN", 40)
    T = T + rng.normal(0.0, 0.3, T.shape)
    bad = [3, 17, 29]
    T[bad] += (40.0, -35.0)
    sol = solve(P, T, _off(truth, 0.1), solve_distortion=("k1", "k2", "p1", "p2"), robust=True, threshold=3.0)
    assert sol.converged
    assert sorted(np.flatnonzero(~sol.inliers).tolist()) == bad
    assert sol.camera.focal == pytest.approx(truth.focal, rel=0.01)
    k1 = sol.camera.distortion.coefficients[0]
    assert k1 == pytest.approx(LENSES["BROWN"][0], abs=0.01)


@pytest.mark.parametrize("model", LENSES)
@pytest.mark.parametrize("aspect, lock, weighted, solved", [
    (1.0, (), False, ()), (1.2, (), True, ()), (1.0, ("focal",), True, ()), (1.1, ("rotation",), False, ()),
    (1.0, (), False, ("k1",)), (1.2, (), True, ("k1", "k2")), (1.0, ("focal",), False, ("k2",))])  # fmt: skip
def test_a_lens_takes_the_pinhole_path_to_the_general_paths_optimum(rng, model, aspect, lock, weighted, solved):
    # Through a lens, held or its coefficients solved, a point's rows are the pinhole's through
    # d(u_d, v_d)/d(u, v) (core.refine), and the coefficients' columns the lens's own: the same iterates
    # as core.newton's general path, to round-off.
    from core import newton
    from core.problem import make_problem
    from core.refine import refine, takes_problem

    truth, P, T = _scene(rng, model)
    truth = truth.replace(aspect=aspect)
    T = truth.project(P) + rng.normal(scale=0.4, size=T.shape)
    w = rng.uniform(0.3, 2.0, len(P)) if weighted else None
    start = truth.replace(focal=truth.focal * 1.04, position=np.asarray(truth.position) + (0.2, -0.1, 0.3))
    names = truth.distortion.names
    if solved:
        start = start.replace(distortion=Distortion(model, np.array(LENSES[model]) * 0.8, image_size=(W, H)))
    problem = make_problem(P, T, w, lock, solve_distortion=solved, distortion_names=names)
    assert takes_problem(problem, start)
    fast = refine(problem, start)
    general = newton.refine_general(make_problem(P, T, w, lock, solve_distortion=solved, distortion_names=names),
                                    start)  # fmt: skip
    assert fast.converged and general.converged and fast.iterations == general.iterations
    assert fast.camera.focal == pytest.approx(general.camera.focal, rel=1e-10)
    assert np.allclose(fast.camera.position, general.camera.position, rtol=0, atol=1e-9)
    assert np.allclose(fast.camera.rotation, general.camera.rotation, rtol=0, atol=1e-10)
    assert np.allclose(fast.residuals, general.residuals, rtol=0, atol=1e-7)
    assert fast.rms == pytest.approx(general.rms, rel=1e-9)
    assert np.allclose(fast.camera.distortion.coefficients, general.camera.distortion.coefficients, rtol=0,
                       atol=1e-10)  # fmt: skip
    if not solved:
        assert fast.camera.distortion == truth.distortion  # held


@pytest.mark.parametrize("seed", [10, 14, 42])
def test_a_barely_seen_lens_ends_at_the_general_paths_cost(seed):
    # Five to eleven pins near the frame's centre with k1..k3 solved: the coefficients are barely seen, A is
    # near singular, and where the iterates go is round-off's choice along them; the cost reached must still be
    # the general path's (the fast path takes its first damped steps as that one does, by a solve).
    from core import newton
    from core.problem import make_problem
    from core.refine import refine

    rng = np.random.default_rng(seed)
    truth, _, _ = _scene(np.random.default_rng(0), "POLYNOMIAL")
    m = int(rng.integers(5, 12))
    uv = (W / 2, H / 2) + rng.uniform(-1, 1, (m, 2)) * (W / 2 - 40, H / 2 - 40) * (0.15, 1.0)[seed % 2]
    rays = np.column_stack([(uv - truth.principal_point) / truth.focal, np.ones(m)])
    P = (rays * rng.uniform(7, 11, m)[:, None]) @ truth.rotation_matrix + np.asarray(truth.position)
    T = truth.project(P) + rng.normal(scale=2.0, size=(m, 2))
    solved = ("k1", "k2", "k3")[: int(rng.integers(1, 4))]
    lock = ((), ("focal",), ("rotation",))[seed % 3]
    lens = Distortion("POLYNOMIAL", np.array(LENSES["POLYNOMIAL"]) * 0.5, (W, H))
    start = truth.replace(focal=truth.focal * rng.uniform(0.7, 1.4),
                          position=np.asarray(truth.position) + rng.normal(scale=1.0, size=3), distortion=lens)
    names = truth.distortion.names
    fast = refine(make_problem(P, T, lock=lock, solve_distortion=solved, distortion_names=names), start)
    general = newton.refine_general(make_problem(P, T, lock=lock, solve_distortion=solved, distortion_names=names),
                                    start)  # fmt: skip
    assert fast.rms == pytest.approx(general.rms, rel=1e-6)
