"""Quaternion helpers against scipy.spatial.transform.Rotation (scalar-first convention)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from flowpost.core import quaternion as quat

finite = st.floats(-10, 10, allow_nan=False)
quats = arrays(np.float64, (5, 4), elements=finite).filter(
    lambda q: np.all(np.linalg.norm(q, axis=1) > 1e-3))


def _scipy(q):
    return Rotation.from_quat(q, scalar_first=True)


@settings(max_examples=50, deadline=None)
@given(quats, arrays(np.float64, (5, 3), elements=finite))
def test_rotate_matches_scipy(q, v):
    q = quat.normalise(q)
    np.testing.assert_allclose(quat.rotate(q, v), _scipy(q).apply(v), atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(quats)
def test_matrix_round_trip_and_scipy(q):
    q = quat.normalise(q)
    m = quat.to_matrix(q)
    np.testing.assert_allclose(m, _scipy(q).as_matrix(), atol=1e-12)
    # q and -q are one rotation; the sign is arbitrary when w is ~0
    back = quat.from_matrix(m)
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-9)
    assert np.all(back[:, 0] >= 0)


@settings(max_examples=50, deadline=None)
@given(quats, quats)
def test_multiply_composes_like_scipy(a, b):
    a, b = quat.normalise(a), quat.normalise(b)
    expected = (_scipy(a) * _scipy(b)).as_quat(scalar_first=True)
    np.testing.assert_allclose(quat.normalise(quat.multiply(a, b)), quat.normalise(expected),
                               atol=1e-9)


def test_normalise_sign_and_norm():
    q = quat.normalise([[-2.0, 0, 0, 0], [0, 0, -3.0, 0]])
    np.testing.assert_allclose(q, [[1, 0, 0, 0], [0, 0, 1, 0]])
    with pytest.raises(ValueError, match="zero quaternion"):
        quat.normalise([0, 0, 0, 0])


def test_from_axis_angle_matches_rotvec():
    axis = np.array([[1.0, 2.0, -0.5]])
    angle = np.array([0.7])
    rotvec = axis / np.linalg.norm(axis) * angle[:, None]
    expected = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    np.testing.assert_allclose(quat.from_axis_angle(axis, angle), expected, atol=1e-12)


def test_conjugate_inverts():
    q = quat.normalise(np.random.default_rng(0).standard_normal((4, 4)))
    np.testing.assert_allclose(quat.multiply(q, quat.conjugate(q)), np.tile([1.0, 0, 0, 0], (4, 1)),
                               atol=1e-12)


def test_from_matrix_rejects_bad_shape():
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 3, 3\)"):
        quat.from_matrix(np.eye(4))
