"""The bracketed root finder against scipy's brentq."""

import math

import pytest
from scipy.optimize import brentq

from components.numerics import bracketed_root

CASES = [
    (lambda x: x**3 - 2 * x - 5, 2.0, 3.0),
    (lambda x: math.exp(x) - 1e6, 0.0, 30.0),
    (lambda x: math.asinh(100 * x) + 0.1 * x - 3.0, 0.0, 100.0),
    (lambda x: math.atan(1e4 * (x - 0.3)), -1.0, 1.0),  # steep
]


@pytest.mark.parametrize("f, low, high", CASES)
def test_that_the_root_finder_agrees_with_brentq(f, low, high):
    assert bracketed_root(f, low, high, xtol=1e-12) == pytest.approx(brentq(f, low, high, xtol=1e-12), abs=1e-9)


def test_that_a_root_where_the_function_is_flat_is_still_found():
    """(x - 1)^9 defeats brentq's default 100 iterations; the bisection fallback does not stall."""
    assert bracketed_root(lambda x: (x - 1.0) ** 9, 0.0, 1.7, xtol=1e-12) == pytest.approx(1.0, abs=1e-6)


def test_that_an_interval_without_a_sign_change_is_refused():
    with pytest.raises(ValueError, match="do not bracket"):
        bracketed_root(lambda x: x * x + 1.0, -1.0, 1.0)
