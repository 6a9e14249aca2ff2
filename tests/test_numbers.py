"""Numbers as the panel shows them: plain decimals, never scientific notation (issue 24)."""

import math

import pytest
from addon import module


@pytest.fixture(scope="module")
def numbers():
    return module("numbers")


@pytest.mark.parametrize(
    "value, shown",
    [(4100.0, "4100"), (4123.4, "4100"), (0.0123, "0.012"), (44.31, "44"), (9.96, "10"), (3.72e-05, "< 0.001"),
     (0.0, "0"), (-0.5, "-0.50"), (float("inf"), "—"), (float("nan"), "—"), (-3e-6, "> -0.001")],
)  # fmt: skip
def test_plain_has_two_significant_digits_and_no_exponent(numbers, value, shown):
    assert numbers.plain(value) == shown
    assert "e" not in numbers.plain(value)


@pytest.mark.parametrize(
    "value, shown",
    [(3.72e-05, "< 0.01 px"), (0.42, "0.42 px"), (14.1, "14.1 px"), (386.4, "386.4 px"), (12345.0, "12345 px"),
     (-1.0, "—"), (float("inf"), "—")],
)  # fmt: skip
def test_pixels_as_the_pin_list_shows_them(numbers, value, shown):
    assert numbers.pixels(value) == shown


def test_a_camera_far_astray_is_not_a_string_of_digits(numbers):
    assert numbers.pixels(23384920052.0) == "over a million px"
    assert numbers.pixels(123456.0) == "123456 px"


def test_finite_reads_numbers_and_sequences_of_them(numbers):
    values = {"location": (1.0, 2.0, 3.0), "rotation_quaternion": (1.0, 0.0, 0.0, 0.0), "lens": 35.0}
    assert numbers.finite(values, values)
    assert numbers.finite({**values, "lens": math.nan}, ("location",))  # only the paths asked for
    assert not numbers.finite({**values, "lens": math.inf}, values)
    assert not numbers.finite({**values, "location": (1.0, math.nan, 3.0)}, values)
