"""Tests of planner.validation: strict numbers, bounds, integers, text, short descriptions."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from planner.exceptions import InputError
from planner.validation import (
    LENGTH_RANGE_M,
    MU_RANGE,
    as_finite,
    as_friction,
    as_integer,
    as_length,
    as_nonnegative,
    as_number,
    as_positive,
    as_real_array,
    as_vector,
    clip,
    describe,
    parse_number,
    short_repr,
)


@pytest.mark.parametrize("value", [0.5, 2, np.float32(0.5), np.int64(3), np.float64(-1.0), Fraction(1, 4),
                                   np.array(0.25)])
def test_real_numbers_are_accepted_as_floats(value):
    x = as_number(value, "x")
    assert type(x) is float and x == float(value)


@pytest.mark.parametrize("value", ["0.5", b"0.5", True, np.True_, 1 + 0j, np.complex128(1.0), None, [0.5],
                                   np.array([0.5]), np.array(True)])
def test_anything_else_is_not_a_number(value):
    with pytest.raises(InputError, match=r"^x: expected a number, got ") as info:
        as_finite(value, "x")
    assert info.value.field == "x" and info.value.message.startswith("expected a number")


def test_an_integer_too_large_for_a_float():
    with pytest.raises(InputError, match=r"^x: too large for a float, got int 1000"):
        as_finite(10**400, "x")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers(value):
    with pytest.raises(InputError, match=r"^x: must be finite, got"):
        as_finite(value, "x")


def test_infinity_when_allowed_but_never_nan():
    assert as_number(-math.inf, "x", allow_inf=True) == -math.inf
    with pytest.raises(InputError, match=r"^x: must be a number or \+-inf, got nan"):
        as_number(math.nan, "x", allow_inf=True)


def test_bounds():
    assert as_positive(1e-300, "a") == 1e-300 and as_nonnegative(0, "b") == 0.0
    assert as_number(1.0, "c", within=(0.0, 1.0)) == 1.0
    with pytest.raises(InputError, match=r"^a: must be > 0 m, got 0.0"):
        as_positive(0.0, "a", unit="m")
    with pytest.raises(InputError, match=r"^b: must be >= 0 m, got -0.1"):
        as_nonnegative(-0.1, "b", unit="m")
    with pytest.raises(InputError, match=r"^c: must be in \[0, 1\] rad, got 1.5"):
        as_number(1.5, "c", within=(0.0, 1.0), unit="rad")


def test_integers():
    assert as_integer(np.int32(4), "n", minimum=1, maximum=4) == 4
    for value in (2.0, True, "2", None):
        with pytest.raises(InputError, match=r"^n: expected an integer, got "):
            as_integer(value, "n")
    with pytest.raises(InputError, match=r"^n: must be >= 1, got 0"):
        as_integer(0, "n", minimum=1)
    with pytest.raises(InputError, match=r"^n: must be <= 4, got 5"):
        as_integer(5, "n", maximum=4)


def test_numbers_written_as_text():
    assert parse_number(" -1e-3 ", "--mu") == -1e-3
    assert parse_number("0.5", "--mu", positive=True) == 0.5
    with pytest.raises(InputError, match=r"^--mu: expected a number, got str 'abc'"):
        parse_number("abc", "--mu")
    with pytest.raises(InputError, match=r"^--mu: expected a number as text, got float 0.5"):
        parse_number(0.5, "--mu")  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^--mu: must be finite, got nan"):
        parse_number("nan", "--mu")
    with pytest.raises(InputError, match=r"^--mu: must be > 0, got -1.0"):
        parse_number("-1", "--mu", positive=True)


def test_descriptions_are_short_and_on_one_line_whatever_the_value():
    assert describe("abc") == "str 'abc'" and describe(True) == "bool True" and short_repr("a") == "'a'"
    nested: list = []
    for _ in range(10_000):  # repr() of this would hit the recursion limit
        nested = [nested]
    huge_int = 10**10_000    # repr() of this raises ValueError (Python's digit limit)

    class Hostile:
        def __repr__(self):
            raise RuntimeError("no")

    for value in (list(range(200_000)), nested, huge_int, "x" * 10**6, "a\nb", Hostile(), np.zeros(10**5)):
        text = describe(value)
        assert len(text) <= 80 and "\n" not in text, text
    assert describe(huge_int) == "int <unprintable>"
    assert describe(Hostile()).startswith("Hostile <Hostile instance")  # reprlib's own fallback


def test_as_vector_takes_real_sequences_and_arrays():
    np.testing.assert_array_equal(as_vector([1, 2, 3], 3, "q"), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(as_vector(np.array([[1], [2], [3]]), 3, "q"), [1.0, 2.0, 3.0])  # a column
    np.testing.assert_array_equal(as_vector((np.float32(1), np.int8(2), Fraction(3)), 3, "q"), [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match=r"^q: expected 3 values, got 2"):
        as_vector([[1, 2], [3]], 3, "q")
    with pytest.raises(InputError, match=r"^q: expected 3 values, got 2"):
        as_vector([1, 2], 3, "q")
    with pytest.raises(InputError, match=r"^q: values must be finite"):
        as_vector([1, 2, math.nan], 3, "q")


@pytest.mark.parametrize(("value", "message"), [
    ("abc", "expected 3 numbers, got str 'abc'"),
    (b"abc", "expected 3 numbers, got bytes b'abc'"),
    ({1.0, 2.0, 3.0}, "expected 3 numbers, got set"),
    ({"a": 1.0}, "expected 3 numbers, got dict"),
    (5, "expected 3 numbers, got int 5"),
    (["1", 2, 3], "expected 3 numbers; [0] is str '1'"),
    ([0.0, True, 1.0], "expected 3 numbers; [1] is bool True"),
    ([0.0, 0.0, 1j], "expected 3 numbers; [2] is complex 1j"),
    (np.array([0.0, 0.0, 1e-3j]), "expected 3 numbers, got an array of complex128"),
    (np.array([True, False, True]), "expected 3 numbers, got an array of bool"),
    ([10**400, 0, 0], "an entry is too large for a float"),
])
def test_as_vector_is_strict(value, message):
    with pytest.raises(InputError, match="^q: " + message.replace("[", r"\[").replace("]", r"\]")):
        as_vector(value, 3, "q")


def test_a_long_vector_is_described_briefly():
    with pytest.raises(InputError) as info:
        as_vector(np.zeros(200_000), 7, "q")
    assert str(info.value) == "q: expected 7 values, got 200000"
    with pytest.raises(InputError) as info:
        as_vector(["x"] * 200_000, 200_000, "q")
    assert len(str(info.value)) < 100


def test_matrices_are_strict_about_shape_and_entries():
    np.testing.assert_array_equal(as_real_array(np.eye(4).tolist(), "T", (4, 4)), np.eye(4))
    with pytest.raises(InputError, match=r"^T: expected shape \(4, 4\), got \(3, 3\)"):
        as_real_array(np.eye(3), "T", (4, 4))
    with pytest.raises(InputError, match=r"^T: expected a 4x4 numeric matrix; \[3\]\[3\] is complex"):
        as_real_array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1j]], "T", (4, 4))


def test_ranges_of_friction_and_lengths():
    assert as_friction(0.5) == 0.5 and as_length(0.06, "a") == 0.06
    with pytest.raises(InputError, match=r"^mu: must be > 0, got -1.0"):
        as_friction(-1.0)
    with pytest.raises(InputError, match=r"^mu: must be in \[1e-12, 1e\+13\], got 1e\+80"):
        as_friction(1e80)
    with pytest.raises(InputError, match=r"^a: must be in \[0.0001, 1000\] m, got 1e\+300"):
        as_length(1e300, "a")
    assert MU_RANGE[0] < 1e-3 and MU_RANGE[1] > 1e12 and LENGTH_RANGE_M == (1e-4, 1e3)


def test_clip_keeps_both_ends_of_a_long_path():
    path = "/a" * 300 + "/end.toml"
    text = clip(path, 50)
    assert len(text) <= 50 and text.startswith("/a/a") and text.endswith("end.toml") and "..." in text
    assert clip("one\ntwo") == "one\\ntwo" and clip("a\0b.toml") == "a\\x00b.toml"  # escaped, on one line
