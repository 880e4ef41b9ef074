"""terrain.checks: the one test of "is this a count / a number" that every config and file check uses."""

import numpy as np
import pytest

from terrain.checks import as_python_number, is_finite_number, is_int


@pytest.mark.parametrize("value, expected", [
    (3, True), (0, True), (-2, True), (np.int64(3), True), (np.uint8(1), True),
    # True is the int 1 to Python; a YAML `yes` must not become a count
    (True, False), (False, False), (np.bool_(True), False),
    (3.0, False), ("3", False), (None, False),
])
def test_is_int(value, expected):
    assert is_int(value) is expected


@pytest.mark.parametrize("value, expected", [
    (3, True), (2.5, True), (np.float32(0.5), True), (np.int64(4), True), (-1.0, True),
    (True, False), (np.bool_(False), False),
    (float("nan"), False), (float("inf"), False), (-np.inf, False),
    ("2.5", False), (None, False),
])
def test_is_finite_number(value, expected):
    assert is_finite_number(value) is expected


def test_an_int_beyond_a_float_is_a_finite_number_not_an_overflow():
    assert is_finite_number(10**400)


@pytest.mark.parametrize("value, expected", [(np.int64(3), 3), (np.float32(0.5), 0.5), (2, 2), (None, None),
                                             ("a", "a"), (True, True)])
def test_as_python_number(value, expected):
    out = as_python_number(value)
    assert out == expected and type(out) is type(expected)
