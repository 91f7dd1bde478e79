"""scenec.spline.basis against scipy's BSpline and the defining properties of the basis."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from scenec.spline.basis import basis_ders, basis_funs, basis_matrix, find_span
from scenec.spline.knots import clamped_uniform_knots

from .conftest import assert_close, random_knots

DEGREES = [1, 2, 3, 4, 5]


def scipy_basis(t, degree, u, nu=0):
    """(m, n_ctrl) values of every basis function from scipy, one unit coefficient each."""
    n_ctrl = t.size - degree - 1
    return BSpline(t, np.eye(n_ctrl), degree)(u, nu=nu)


@pytest.mark.parametrize("degree", DEGREES)
def test_find_span_definition(rng, degree):
    t = random_knots(rng, degree + 8, degree)
    n_ctrl = t.size - degree - 1
    u = np.concatenate([rng.random(200), t[degree : n_ctrl + 1]])
    span = find_span(t, degree, u)
    inside = u < 1.0
    assert np.all(t[span[inside]] <= u[inside]) and np.all(u[inside] < t[span[inside] + 1])
    # u = 1 takes the last non-empty span, not one past the end.
    assert np.all(span[~inside] == n_ctrl - 1) and t[n_ctrl - 1] < t[n_ctrl]


def test_find_span_rejects_outside_domain():
    t = clamped_uniform_knots(5, 2)
    with pytest.raises(ValueError, match="outside the knot domain"):
        find_span(t, 2, [0.5, 1.01])
    np.testing.assert_array_equal(find_span(t, 2, [-1e-14, 1 + 1e-14]), [2, 4])


@pytest.mark.parametrize("degree", DEGREES)
def test_basis_funs_against_scipy(rng, degree):
    t = random_knots(rng, degree + 9, degree)
    u = np.concatenate([rng.random(300), [0.0, 1.0], t])
    span = find_span(t, degree, u)
    N = basis_funs(t, degree, u, span)
    full = scipy_basis(t, degree, u)
    cols = span[:, None] - degree + np.arange(degree + 1)
    assert_close(N, np.take_along_axis(full, cols, axis=1))


@pytest.mark.parametrize("degree", DEGREES)
def test_partition_of_unity_at_ends_and_knots(rng, degree):
    t = random_knots(rng, degree + 7, degree)
    u = np.concatenate([[0.0], t, [1.0]])
    N = basis_funs(t, degree, u, find_span(t, degree, u))
    np.testing.assert_allclose(N.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    assert np.all(N >= -1e-15)


@pytest.mark.parametrize("degree", DEGREES)
@pytest.mark.parametrize("n_ders", [1, 2, 6])
def test_basis_ders_against_scipy(rng, degree, n_ders):
    t = random_knots(rng, degree + 8, degree)
    u = np.concatenate([rng.random(200), [0.0, 1.0]])
    span = find_span(t, degree, u)
    ders = basis_ders(t, degree, u, span, n_ders)
    cols = span[:, None] - degree + np.arange(degree + 1)
    for k in range(n_ders + 1):
        expected = (np.take_along_axis(scipy_basis(t, degree, u, nu=k), cols, axis=1)
                    if k <= degree else np.zeros_like(ders[:, k]))
        scale = np.max(np.abs(expected), initial=1.0)
        assert_close(ders[:, k] / scale, expected / scale, rel=1e-11)


@pytest.mark.parametrize("degree", DEGREES)
def test_first_derivative_against_central_differences(rng, degree):
    t = clamped_uniform_knots(degree + 6, degree)
    u = rng.uniform(0.01, 0.99, 200)
    u = u[np.min(np.abs(u[:, None] - t[None, :]), axis=1) > 1e-3]  # away from kinks
    h = 1e-6
    d1 = basis_matrix(t, degree, u, der=1)
    fd = (basis_matrix(t, degree, u + h) - basis_matrix(t, degree, u - h)) / (2 * h)
    np.testing.assert_allclose(d1, fd, rtol=0, atol=1e-6 * np.abs(d1).max())


def test_basis_matrix_is_scipy_design_matrix(rng):
    t = random_knots(rng, 12, 3)
    u = rng.random(50)
    assert_close(basis_matrix(t, 3, u), BSpline.design_matrix(u, t, 3).toarray())


def test_basis_ders_rejects_negative_order():
    t = clamped_uniform_knots(4, 3)
    with pytest.raises(ValueError, match="n_ders"):
        basis_ders(t, 3, [0.5], [3], -1)
