"""The shared input checks: what they accept and the messages they give."""

import numpy as np
import pytest

from flowpost.core import checks as v


def test_as_points_converts_and_copies_to_contiguous_float64():
    x = np.arange(12, dtype=np.int32).reshape(3, 4)[:, :3]
    out = v.as_points(x, "centres")
    assert out.dtype == np.float64 and out.flags.c_contiguous
    np.testing.assert_array_equal(out, x)


@pytest.mark.parametrize(
    "value, message",
    [
        (np.zeros((10, 2)), r"centres has shape \(10, 2\); expected \(N, 3\)"),
        (np.zeros(3), r"centres has shape \(3,\); expected \(N, 3\)"),
        ([[0, 0, np.nan]], "centres has 1 NaN or infinite values"),
        ([["a", "b", "c"]], "centres has dtype <U1; expected numbers"),
        ([[0, 0], [0, 0, 0]], "centres could not be converted|ragged"),
    ],
)
def test_as_points_messages(value, message):
    with pytest.raises(ValueError, match=message):
        v.as_points(value, "centres")


def test_min_rows():
    with pytest.raises(ValueError, match="points has 2 rows; expected at least 4"):
        v.as_points(np.zeros((2, 3)), "points", min_rows=4)


def test_integer_arrays_reject_fractions():
    assert v.as_array([1.0, 2.0], "ids", shape=(None,), dtype=np.int64).dtype == np.int64
    with pytest.raises(ValueError, match="ids has non-integer values"):
        v.as_array([1.5], "ids", shape=(None,), dtype=np.int64)


def test_quaternions_must_be_unit():
    with pytest.raises(ValueError, match=r"orientation\[1\] has norm 2"):
        v.as_quaternions([[1, 0, 0, 0], [2, 0, 0, 0]])


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "x", None])
def test_as_positive_rejects(bad):
    with pytest.raises(ValueError, match="alpha is"):
        v.as_positive(bad, "alpha")


def test_scalars_and_ints():
    assert v.as_nonnegative(0, "r") == 0.0
    assert v.as_fraction(1.0, "frac") == 1.0
    with pytest.raises(ValueError, match=r"frac is 0.0; expected a number in \(0, 1\]"):
        v.as_fraction(0.0, "frac")
    assert v.as_int(4.0, "n") == 4
    with pytest.raises(ValueError, match="n is 2.5; expected an integer"):
        v.as_int(2.5, "n")
    with pytest.raises(ValueError, match="n is True; expected an integer"):
        v.as_int(True, "n")
    with pytest.raises(ValueError, match="n_neighbors is 9; expected an integer <= 5"):
        v.as_int(9, "n_neighbors", maximum=5)


def test_check_same_length():
    assert v.check_same_length(a=np.zeros(3), b=np.zeros((3, 2))) == 3
    with pytest.raises(ValueError, match="a has 3, b has 2"):
        v.check_same_length(a=np.zeros(3), b=np.zeros(2))


def test_scalars_stay_scalars():
    out = v.as_array(2.5, "offset", shape=())
    assert out.shape == () and out.dtype == np.float64 and float(out) == 2.5
