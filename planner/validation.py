"""Validation of scalar user inputs, with errors that name the field and the valid range."""

from __future__ import annotations

import math

import numpy as np

from .exceptions import InputError


def as_positive(value: object, field: str, *, unit: str = "") -> float:
    """Return ``value`` as a finite float > 0, or raise :class:`InputError` naming ``field``."""
    x = as_finite(value, field)
    if x <= 0.0:
        raise InputError(field, f"must be > 0{' ' + unit if unit else ''}, got {x!r}")
    return x


def as_finite(value: object, field: str) -> float:
    """Return ``value`` as a finite float, or raise :class:`InputError` naming ``field``."""
    if isinstance(value, bool):
        raise InputError(field, f"expected a number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as e:
        raise InputError(field, f"expected a number, got {value!r}") from e
    if not math.isfinite(x):
        raise InputError(field, f"must be finite, got {x!r}")
    return x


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
