"""planner.transforms.as_transform: the float-array fast path decides as the documented checks do."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import InputError
from planner.transforms import RIGID_TOLERANCE, as_transform, make_transform, rpy_to_matrix
from planner.validation import POSITION_LIMIT_M


def reference_accepts(T: np.ndarray, tolerance: float = RIGID_TOLERANCE) -> bool:
    """as_transform's docstring, written out: finite entries, the translation within the position limit,
    ``R^T R`` within ``tolerance`` of I, ``det R`` within it of 1, the last row within it of [0, 0, 0, 1]."""
    R = T[:3, :3]
    return bool(np.all(np.isfinite(T)) and np.max(np.abs(T[:3, 3])) <= POSITION_LIMIT_M
                and np.max(np.abs(R.T @ R - np.eye(3))) <= tolerance and abs(np.linalg.det(R) - 1.0) <= tolerance
                and np.max(np.abs(T[3] - [0.0, 0.0, 0.0, 1.0])) <= tolerance)


@settings(derandomize=True, database=None, max_examples=300, deadline=None)
@given(rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
       xyz=st.tuples(*[st.floats(-1.2 * POSITION_LIMIT_M, 1.2 * POSITION_LIMIT_M)] * 3),
       entry=st.tuples(st.integers(0, 3), st.integers(0, 3)),
       scale=st.sampled_from([0.0, 1e-7, 4e-7, 9e-7, 1.1e-6, 3e-6, 1e-3, 1.0]),
       sign=st.sampled_from([1.0, -1.0]), special=st.sampled_from([None, math.nan, math.inf]),
       reflect=st.booleans())
def test_the_fast_path_decides_as_the_documented_checks(rpy, xyz, entry, scale, sign, special, reflect):
    """Rigid transforms perturbed in one entry near the tolerance, reflections, non-finite entries and far
    translations: a float64 array is accepted exactly when the checks written out accept it, returned as a
    copy equal to it, and its nested-list form (the generic path) gets the same verdict."""
    T = make_transform(rpy_to_matrix(*rpy), np.array(xyz))
    if reflect:
        T[:3, 0] *= -1.0
    T[entry] += sign * scale
    if special is not None:
        T[entry] = special
    accepted = reference_accepts(T)
    for value in (T, T.tolist()):
        if accepted:
            out = as_transform(value, "T")
            assert np.array_equal(out, T) and out is not value
        else:
            with pytest.raises(InputError, match=r"^T"):
                as_transform(value, "T")
