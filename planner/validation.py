"""Validation of scalar user inputs, with errors that name the field and the valid range.

Numbers are strict: a value is a number when it is a real number (``int``, ``float``,
``fractions.Fraction``, a numpy integer or floating scalar, or a 0-d numpy array of
those). Strings, bytes, booleans (``True`` is not 1), complex numbers and containers are
refused, so ``"0.5"`` or ``np.True_`` never become a length by accident. Text from a
command line goes through :func:`parse_number` first.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Sequence
from typing import Final

import numpy as np

from .exceptions import InputError

MU_RANGE: Final = (1e-12, 1e13)
"""Friction coefficients accepted [1]: wide enough for every mu* that
:func:`planner.required_friction` reports (up to 1e12) and a step beyond it, narrow enough
that the cone's apex ``a / mu`` and the paper's quartics stay far inside the float range
(``mu = 1e80`` overflowed them)."""

LENGTH_RANGE_M: Final = (1e-4, 1e3)
"""Palm radii, box edges and other lengths accepted [m]: 0.1 mm to 1 km."""

POSITION_LIMIT_M: Final = 1e3
"""Largest coordinate of a position accepted [m] (a pose 1 km from the world origin is a unit mistake)."""

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 2, 40, 40, 40
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_DESCRIBE_CHARS = 60


def short_repr(value: object) -> str:
    """``repr(value)`` cut to one line of at most 60 characters, for an error message.

    Bounded in time and length whatever the value (a 200,000-element list, a deeply
    nested one, an integer of 10,000 digits): ``"'abc'"``, ``"[1, 2, 3, 4, 5, 6, ...]"``.
    """
    try:
        text = _REPR.repr(value)
    except Exception:  # e.g. an int past Python's digit limit (reprlib handles a failing __repr__)
        text = "<unprintable>"
    text = text.replace("\n", " ")
    return text if len(text) <= _DESCRIBE_CHARS else text[:_DESCRIBE_CHARS - 3] + "..."


def clip(text: str, limit: int = 200) -> str:
    """``text`` on one line, control characters escaped, cut in the middle to at most ``limit``
    characters (for file paths in messages)."""
    text = str(text)
    if not text.isprintable():
        text = text.encode("unicode_escape").decode("ascii")
    if len(text) <= limit:
        return text
    half = (limit - 3) // 2
    return f"{text[:half]}...{text[-half:]}"


def describe(value: object) -> str:
    """The type and :func:`short_repr` of ``value``: ``"str 'abc'"``, ``"bool True"``."""
    return f"{type(value).__name__} {short_repr(value)}"


def as_number(value: object, field: str, *, allow_inf: bool = False, positive: bool = False,
              nonnegative: bool = False, within: tuple[float, float] | None = None, unit: str = "") -> float:
    """Return ``value`` as a float, checked to be a real number and within the given bounds.

    Args:
        value: The value to check (see the module docstring for what counts as a number).
        field: Name of the argument or file key, used in the error.
        allow_inf: Accept ``inf`` and ``-inf`` (NaN is always refused).
        positive: Require ``> 0``.
        nonnegative: Require ``>= 0``.
        within: Require ``lower <= value <= upper``.
        unit: Unit named in the bound's message (``"m"``).

    Raises:
        InputError: Not a real number, too large for a float, NaN, infinite (unless
            ``allow_inf``), or out of the bounds; the message names ``field``.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(field, f"expected a number, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError as e:
        raise InputError(field, f"too large for a float, got {describe(value)}") from e
    if math.isnan(x) and allow_inf:
        raise InputError(field, "must be a number or +-inf, got nan")
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise InputError(field, f"must be finite, got {x!r}")
    unit = f" {unit}" if unit else ""
    if positive and not x > 0.0:
        raise InputError(field, f"must be > 0{unit}, got {x!r}")
    if nonnegative and not x >= 0.0:
        raise InputError(field, f"must be >= 0{unit}, got {x!r}")
    if within is not None and not within[0] <= x <= within[1]:
        raise InputError(field, f"must be in [{within[0]:g}, {within[1]:g}]{unit}, got {x!r}")
    return x


def as_finite(value: object, field: str) -> float:
    """Return ``value`` as a finite float, or raise :class:`InputError` naming ``field``."""
    return as_number(value, field)


def as_positive(value: object, field: str, *, unit: str = "") -> float:
    """Return ``value`` as a finite float > 0, or raise :class:`InputError` naming ``field``."""
    return as_number(value, field, positive=True, unit=unit)


def as_friction(value: object, field: str = "mu") -> float:
    """Return ``value`` as a friction coefficient: a float > 0 within :data:`MU_RANGE`."""
    return as_number(value, field, positive=True, within=MU_RANGE)


def as_length(value: object, field: str) -> float:
    """Return ``value`` as a length [m]: a float > 0 within :data:`LENGTH_RANGE_M`."""
    return as_number(value, field, positive=True, within=LENGTH_RANGE_M, unit="m")


def as_nonnegative(value: object, field: str, *, unit: str = "") -> float:
    """Return ``value`` as a finite float >= 0, or raise :class:`InputError` naming ``field``."""
    return as_number(value, field, nonnegative=True, unit=unit)


def as_integer(value: object, field: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as an ``int`` (a bool or an integral float such as ``2.0`` is refused).

    Raises:
        InputError: Not an integer, or outside ``[minimum, maximum]``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(field, f"expected an integer, got {describe(value)}")
    n = int(value)
    if minimum is not None and n < minimum:
        raise InputError(field, f"must be >= {minimum}, got {n}")
    if maximum is not None and n > maximum:
        raise InputError(field, f"must be <= {maximum}, got {n}")
    return n


def parse_number(text: str, field: str, **bounds: object) -> float:
    """A number written as text (a command-line option), checked like :func:`as_number`.

    Args:
        text: The text, e.g. ``"0.5"``, ``"-1e-3"``.
        field: Name of the option, used in the error.
        **bounds: The keywords of :func:`as_number` (``positive=True``, ``unit="m"``, ...).

    Raises:
        InputError: Not a string holding a number, or a number :func:`as_number` refuses.
    """
    if not isinstance(text, str):
        raise InputError(field, f"expected a number as text, got {describe(text)}")
    try:
        value = float(text)
    except ValueError as e:
        raise InputError(field, f"expected a number, got {describe(text)}") from e
    return as_number(value, field, **bounds)  # type: ignore[arg-type]


def as_real_array(value: object, field: str, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a new float array of ``shape``, every entry a finite real number.

    Strict like :func:`as_number`: a sequence (list, tuple, nested) or an array (numpy, or
    anything with ``__array__``) of real numbers. Strings, bytes, booleans, complex numbers
    (the imaginary part of a pose is never dropped) and other objects are refused as
    entries, and a scalar, a string, a mapping or a set (it has no order) as the value. For
    a vector (``shape == (n,)``) any array of ``n`` entries is flattened (a column is fine).

    Raises:
        InputError: Not an array of real numbers, the wrong shape, or a NaN or infinite
            entry; the message names ``field`` (and the entry's index) with a short
            description of the value.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == shape:  # (the planner's own arrays)
        x = value.copy()
        if not np.isfinite(x).all():
            raise InputError(field, f"values must be finite, got {short_repr(x.tolist())}")
        return x
    vector = len(shape) == 1
    expected = f"{shape[0]} numbers" if vector else "a " + "x".join(map(str, shape)) + " numeric matrix"
    if not isinstance(value, list | tuple) and hasattr(value, "__array__"):  # numpy, casadi DM, ...
        array = np.asarray(value)
        if array.dtype.kind not in "iuf":
            raise InputError(field, f"expected {expected}, got an array of {array.dtype}: {short_repr(array)}")
    elif isinstance(value, Sequence) and not isinstance(value, str | bytes):
        try:
            array = np.array(value, dtype=object)
        except (TypeError, ValueError) as e:  # ragged nesting
            raise InputError(field, f"expected {expected}, got {describe(value)}") from e
        if array.size == math.prod(shape):
            for index, entry in np.ndenumerate(array):
                if isinstance(entry, bool | np.bool_) or not isinstance(entry, numbers.Real):
                    where = f"[{index[0]}]" if vector else "".join(f"[{i}]" for i in index)
                    raise InputError(field, f"expected {expected}; {where} is {describe(entry)}")
    else:  # a scalar, a string, a mapping, a set (no order), an iterator, ...
        raise InputError(field, f"expected {expected}, got {describe(value)}")
    if vector and array.size == shape[0]:
        array = array.reshape(shape)
    if array.shape != shape:
        raise InputError(field, f"expected {shape[0]} values, got {array.size}" if vector
                         else f"expected shape {shape}, got {array.shape}")
    try:
        x = np.array(array, dtype=float)
    except OverflowError as e:
        raise InputError(field, f"an entry is too large for a float, got {describe(value)}") from e
    if not np.all(np.isfinite(x)):
        raise InputError(field, f"values must be finite, got {short_repr(x.tolist())}")
    return x


def as_vector(value: object, length: int, field: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``length`` entries (see :func:`as_real_array`).

    Raises:
        InputError: Not ``length`` finite real numbers.
    """
    return as_real_array(value, field, (length,))
