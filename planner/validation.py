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

import numpy as np

from .exceptions import InputError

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


def as_vector(value: object, length: int, field: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``length`` entries, or raise :class:`InputError`."""
    try:
        x = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise InputError(field, f"expected {length} numbers, got {value!r}") from e
    if x.size != length:
        raise InputError(field, f"expected {length} values, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise InputError(field, f"values must be finite, got {x.tolist()}")
    return x
