"""core.significance: the F distribution's quantile (no numpy function has it) and the nested F test."""

import math

import pytest

from core.significance import beta_regularized, f_cdf, f_quantile, nested_f_test

# The F distribution's upper points from the printed tables (e.g. Abramowitz & Stegun Table 26.9,
# NIST/SEMATECH e-Handbook 1.3.6.7.3): (p, d1, d2, x)
TABLE = [
    (0.95, 1, 1, 161.45),
    (0.99, 1, 1, 4052.18),
    (0.95, 1, 10, 4.965),
    (0.99, 1, 10, 10.044),
    (0.99, 3, 10, 6.552),
    (0.95, 5, 10, 3.326),
    (0.99, 10, 10, 4.849),
    (0.99, 5, 20, 4.103),
    (0.99, 20, 20, 2.938),
    (0.99, 4, 30, 4.018),
    (0.99, 30, 30, 2.386),
    (0.99, 20, 60, 2.198),
    (0.99, 60, 120, 1.656),
]


@pytest.mark.parametrize("p, d1, d2, x", TABLE)
def test_quantile_agrees_with_the_printed_tables(p, d1, d2, x):
    assert f_quantile(p, d1, d2) == pytest.approx(x, rel=1.5e-3)
    assert f_cdf(f_quantile(p, d1, d2), d1, d2) == pytest.approx(p, abs=1e-12)


def test_quantile_agrees_with_the_closed_forms():
    for p in (0.5, 0.9, 0.99, 0.999):
        for nu in (1, 2, 7, 40, 500):
            # d1 = 2: P(F <= x) = 1 - (1 + 2 x / nu)^(-nu / 2)
            assert f_quantile(p, 2, nu) == pytest.approx(0.5 * nu * ((1 - p) ** (-2 / nu) - 1), rel=1e-11)
        for d1 in (1, 3, 8, 60):
            # d2 = 2: P(F <= x) = y^(d1 / 2), y = d1 x / (d1 x + 2)
            y = p ** (2 / d1)
            assert f_quantile(p, d1, 2) == pytest.approx(2 * y / (d1 * (1 - y)), rel=1e-11)
    assert f_quantile(0.99, 2, 2) == pytest.approx(99.0, rel=1e-12)


def test_many_degrees_of_freedom_tend_to_chi_square_over_d1():
    # chi-square's 99% points (A&S Table 26.8): 23.209 for 10, 41.638 for 23 degrees of freedom
    assert f_quantile(0.99, 10, 1e7) == pytest.approx(23.209 / 10, rel=1e-3)
    assert f_quantile(0.99, 23, 1e7) == pytest.approx(41.638 / 23, rel=1e-3)
    # A case of the run's size (199 extra unknowns, 6000 degrees of freedom): 1.253193090055572 from
    # scipy.stats.f.ppf, an independent implementation (not a dependency of the tests)
    assert f_quantile(0.99, 199, 6000) == pytest.approx(1.253193090055572, rel=1e-9)


def test_the_incomplete_beta_function():
    assert beta_regularized(1.0, 1.0, 0.3) == pytest.approx(0.3, rel=1e-14)
    assert beta_regularized(1.0, 4.0, 0.2) == pytest.approx(1 - 0.8**4, rel=1e-13)
    assert beta_regularized(2.5, 2.5, 0.5) == pytest.approx(0.5, abs=1e-14)
    a, b, y = 3.7, 12.2, 0.31
    assert beta_regularized(a, b, y) == pytest.approx(1 - beta_regularized(b, a, 1 - y), abs=1e-14)
    assert beta_regularized(2.0, 3.0, 0.0) == 0.0 and beta_regularized(2.0, 3.0, 1.0) == 1.0
    with pytest.raises(ValueError):
        beta_regularized(0.0, 1.0, 0.5)


def test_nested_f_test():
    # a larger model that saves 40 per added unknown over a noise of 1 per degree of freedom
    t = nested_f_test(600.0 + 40.0 * 23, 623, 600.0, 600)
    assert t.d1 == 23 and t.d2 == 600 and t.f == pytest.approx(40.0) and t.better
    # one that saves what the noise alone would
    t = nested_f_test(600.0 + 23.0, 623, 600.0, 600)
    assert t.f == pytest.approx(1.0) and not t.better and t.point == pytest.approx(f_quantile(0.99, 23, 600))
    assert nested_f_test(5.0, 10, 5.0, 10) is None and nested_f_test(5.0, 10, 0.0, 0) is None
    exact = nested_f_test(3.0, 10, 0.0, 5)
    assert exact.better and math.isinf(exact.f)
    assert not nested_f_test(0.0, 10, 0.0, 5).better
