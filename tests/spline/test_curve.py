"""scenec.spline.curve against scipy's BSpline."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from scenec.spline.curve import curve_eval

from .conftest import assert_close, random_knots


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("dim", [1, 2, 3, 5])
@pytest.mark.parametrize("der", [0, 1, 2])
def test_curve_against_scipy(rng, degree, dim, der):
    n_ctrl = degree + 1 + int(rng.integers(0, 9))
    t = random_knots(rng, n_ctrl, degree, lo=-1.0, hi=3.0)
    ctrl = rng.normal(size=(n_ctrl, dim))
    u = np.concatenate([rng.uniform(-1, 3, 300), [-1.0, 3.0], t])
    expected = BSpline(t, ctrl, degree)(u, nu=der)
    scale = np.max(np.abs(expected), initial=1.0)
    assert_close(curve_eval(ctrl, t, degree, u, der=der) / scale, expected / scale)


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_curve_interpolates_end_control_points(rng, degree):
    t = random_knots(rng, degree + 5, degree)
    ctrl = rng.normal(size=(degree + 5, 3))
    np.testing.assert_allclose(curve_eval(ctrl, t, degree, [0.0, 1.0]), ctrl[[0, -1]],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("degree", [2, 3, 5])
def test_curve_derivative_against_central_differences(rng, degree):
    t = random_knots(rng, degree + 5, degree, repeat=False)
    ctrl = rng.normal(size=(degree + 5, 2))
    u = rng.uniform(0.01, 0.99, 100)
    h = 1e-6
    fd = (curve_eval(ctrl, t, degree, u + h) - curve_eval(ctrl, t, degree, u - h)) / (2 * h)
    d1 = curve_eval(ctrl, t, degree, u, der=1)
    np.testing.assert_allclose(d1, fd, rtol=0, atol=1e-5 * np.abs(d1).max())


def test_curve_rejects_bad_input():
    t = np.array([0, 0, 1, 1.0])
    with pytest.raises(ValueError, match="dimensions"):
        curve_eval(np.zeros(2), t, 1, [0.5])
    with pytest.raises(ValueError, match="knots"):
        curve_eval(np.zeros((3, 2)), t, 1, [0.5])
    with pytest.raises(ValueError, match="outside"):
        curve_eval(np.zeros((2, 2)), t, 1, [1.5])
