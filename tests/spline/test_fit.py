"""scenec.spline.fit: exact reproduction of polynomials, interpolation, parametrisations."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.interpolate import BSpline, NdBSpline

from scenec.spline.fit import (
    chord_length_params,
    fit_curve,
    fit_surface_grid,
    surface_grid_params,
)


def random_params(rng, m):
    return np.concatenate([[0.0], np.sort(rng.random(m - 2)), [1.0]])


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("extra", [0, 2, 9])
@pytest.mark.parametrize("interpolate", [True, False])
def test_curve_fit_reproduces_polynomials_of_its_degree(rng, degree, extra, interpolate):
    m = 25
    n_ctrl = m if interpolate else degree + 1 + extra
    params = random_params(rng, m)
    coef = rng.normal(size=(degree + 1, 3))  # a degree-p polynomial in R^3
    ctrl, knots = fit_curve(P.polyval(params, coef).T, n_ctrl, degree, params=params)
    assert ctrl.shape == (n_ctrl, 3)
    u = np.linspace(0, 1, 301)
    np.testing.assert_allclose(BSpline(knots, ctrl, degree)(u), P.polyval(u, coef).T,
                               rtol=0, atol=1e-10)


@pytest.mark.parametrize("degree", [1, 3, 5])
def test_interpolating_curve_passes_through_data(rng, degree):
    points = rng.normal(size=(12, 2))
    ctrl, knots = fit_curve(points, 12, degree)
    params = chord_length_params(points)
    np.testing.assert_allclose(BSpline(knots, ctrl, degree)(params), points, atol=1e-11)


def test_least_squares_interpolates_end_points_and_beats_fewer_control_points(rng):
    u = np.linspace(0, 1, 60)
    points = np.stack([u, np.sin(6 * u)], axis=1)
    errors = []
    for n_ctrl in (6, 12):
        ctrl, knots = fit_curve(points, n_ctrl, 3, params=u)
        fitted = BSpline(knots, ctrl, 3)(u)
        np.testing.assert_allclose(fitted[[0, -1]], points[[0, -1]], atol=1e-14)
        errors.append(np.abs(fitted - points).max())
    assert errors[1] < errors[0] < 0.1


def test_chord_length_params_closed_form():
    points = np.array([[0, 0], [3, 4], [3, 5], [3, 5], [6, 9.0]])  # steps 5, 1, 0, 5
    np.testing.assert_allclose(chord_length_params(points), [0, 5 / 11, 6 / 11, 6 / 11, 1])
    np.testing.assert_allclose(chord_length_params(np.zeros((4, 3))), [0, 1 / 3, 2 / 3, 1])


@pytest.mark.parametrize("mv", [5, 6])
def test_surface_grid_params_middle_row_and_averaged_arc_length(rng, mv):
    mu = 7
    s = np.cumsum(np.concatenate([[0], rng.uniform(0.5, 2, mu - 1)]))  # centre-line length
    v = np.linspace(-1, 1, mv) ** 3  # non-uniform across the strip
    width = np.linspace(1, 2, mu)  # the strip widens along u
    grid = np.stack(np.broadcast_arrays(s[:, None], width[:, None] * v[None, :],
                                        np.zeros((mu, mv))), axis=-1)
    pu, pv = surface_grid_params(grid)
    np.testing.assert_allclose(pu, s / s[-1])
    np.testing.assert_allclose(pv, (v - v[0]) / (v[-1] - v[0]))


@pytest.mark.parametrize(("pu", "pv"), [(1, 1), (3, 3), (2, 4), (5, 1)])
@pytest.mark.parametrize("interpolate", [True, False])
def test_surface_fit_reproduces_polynomials(rng, pu, pv, interpolate):
    mu, mv = 14, 11
    params_u, params_v = random_params(rng, mu), random_params(rng, mv)
    coef = rng.normal(size=(pu + 1, pv + 1, 3))
    U, V = np.meshgrid(params_u, params_v, indexing="ij")
    grid = np.moveaxis(P.polyval2d(U, V, coef), 0, -1)
    n_u, n_v = (mu, mv) if interpolate else (pu + 3, pv + 2)
    ctrl, ku, kv = fit_surface_grid(grid, n_u, n_v, pu, pv, params_u, params_v)
    assert ctrl.shape == (n_u, n_v, 3)
    uv = rng.random((400, 2))
    expected = np.moveaxis(P.polyval2d(uv[:, 0], uv[:, 1], coef), 0, -1)
    np.testing.assert_allclose(NdBSpline((ku, kv), ctrl, (pu, pv))(uv), expected, atol=1e-10)


def test_surface_fit_default_params_interpolates_grid(rng):
    grid = rng.normal(size=(8, 6, 3)) + np.arange(8)[:, None, None]
    ctrl, ku, kv = fit_surface_grid(grid, 8, 6, 3, 3)
    pu, pv = surface_grid_params(grid)
    U, V = np.meshgrid(pu, pv, indexing="ij")
    got = NdBSpline((ku, kv), ctrl, (3, 3))(np.stack([U.ravel(), V.ravel()], 1))
    np.testing.assert_allclose(got, grid.reshape(-1, 3), atol=1e-10)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"n_ctrl_u": 20}, "n_ctrl"), ({"params_u": np.linspace(1, 0, 8)}, "non-decreasing"),
     ({"params_v": np.linspace(0, 1, 5)}, "shape")],
)
def test_surface_fit_rejects(rng, kwargs, message):
    args = {"n_ctrl_u": 5, "n_ctrl_v": 4, "degree_u": 3, "degree_v": 2} | kwargs
    with pytest.raises(ValueError, match=message):
        fit_surface_grid(rng.normal(size=(8, 6, 3)), **args)
