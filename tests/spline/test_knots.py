"""scenec.spline.knots: construction, validation, breakpoints, Greville abscissae."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from scenec.spline.knots import (
    averaged_knots,
    breakpoints,
    clamped_knots,
    clamped_uniform_knots,
    greville,
    validate_knots,
)

from .conftest import random_knots

DEGREES = [1, 2, 3, 4, 5]


@pytest.mark.parametrize("degree", DEGREES)
@pytest.mark.parametrize("n_ctrl_extra", [0, 1, 7])
def test_clamped_uniform_knots(degree, n_ctrl_extra):
    n_ctrl = degree + 1 + n_ctrl_extra
    t = clamped_uniform_knots(n_ctrl, degree)
    assert t.shape == (n_ctrl + degree + 1,)
    assert np.all(t[: degree + 1] == 0.0) and np.all(t[-degree - 1 :] == 1.0)
    steps = np.diff(t[degree : n_ctrl + 1])
    np.testing.assert_allclose(steps, 1.0 / (n_ctrl - degree))
    assert validate_knots(t, degree, n_ctrl) is not None


def test_clamped_knots_general():
    t = clamped_knots([0.25, 0.25, 0.6], 3, domain=(0.0, 2.0))
    np.testing.assert_array_equal(t, [0, 0, 0, 0, 0.25, 0.25, 0.6, 2, 2, 2, 2])


@pytest.mark.parametrize(
    ("knots", "degree", "n_ctrl", "message"),
    [
        ([0, 0, 0, 1, 0.5, 1, 1, 1], 2, 5, "non-decreasing"),
        ([0, 0, 0.2, 0.5, 1, 1, 1], 2, 4, "clamped"),
        ([0, 0, 0, 0.5, 1, 1, 1], 2, 5, "need 8 knots"),
        ([0, 0, 1, 1], 2, 1, "at least 3 control points"),
        ([0, 0, 0, 0, 1, 1, 1], 2, 4, "exactly 3"),
        ([0, 0, 0.5, 0.5, 0.5, 1, 1], 1, 5, "multiplicity 3 > degree"),
        ([0, 0, 0, 0, 0, 0], 2, 3, "empty"),
        ([0, 0, np.nan, 1, 1], 1, 3, "finite"),
        ([0, 0, 0, 1, 1, 1], 0, 3, "degree must be in"),
        ([0, 0, 0, 1, 1, 1], 2.5, 3, "integer"),
    ],
)
def test_validate_knots_rejects(knots, degree, n_ctrl, message):
    with pytest.raises(ValueError, match=message):
        validate_knots(knots, degree, n_ctrl)


@pytest.mark.parametrize("degree", DEGREES)
def test_validate_accepts_interior_multiplicity_up_to_order(degree):
    inner = np.full(degree + 1, 0.5)  # order = degree + 1: a discontinuity, still valid
    t = clamped_knots(inner, degree)
    validate_knots(t, degree, t.size - degree - 1)


def test_too_few_control_points_for_degree():
    with pytest.raises(ValueError, match="at least 4"):
        clamped_uniform_knots(3, 3)


def test_breakpoints():
    t = np.array([0, 0, 0, 0.2, 0.2, 0.7, 1, 1, 1.0])
    np.testing.assert_array_equal(breakpoints(t, 2), [0, 0.2, 0.7, 1])


@pytest.mark.parametrize("degree", DEGREES)
def test_greville_has_linear_precision(rng, degree):
    t = random_knots(rng, degree + 6, degree)
    g = greville(t, degree)
    np.testing.assert_allclose(g, [t[i + 1 : i + degree + 1].mean() for i in range(g.size)],
                               rtol=0, atol=1e-15)
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(BSpline(t, g, degree)(u), u, rtol=0, atol=1e-14)


@pytest.mark.parametrize("degree", DEGREES)
@pytest.mark.parametrize("n_ctrl_extra", [0, 3, 10])
def test_averaged_knots_put_a_parameter_in_every_span(rng, degree, n_ctrl_extra):
    m = 30
    params = np.concatenate([[0.0], np.sort(rng.random(m - 2)), [1.0]])
    n_ctrl = degree + 1 + n_ctrl_extra
    t = averaged_knots(params, n_ctrl, degree)
    validate_knots(t, degree, n_ctrl)
    # Schoenberg-Whitney: N_i(params) has a non-zero somewhere for each i, with a full-rank
    # collocation matrix; P&T 9.69 guarantees every span holds a parameter.
    for lo, hi in zip(t[degree:n_ctrl], t[degree + 1 : n_ctrl + 1], strict=True):
        assert np.any((params >= lo) & (params <= hi))


def test_averaged_knots_interpolation_is_knot_averaging():
    params = np.array([0, 0.1, 0.3, 0.6, 0.8, 1.0])
    t = averaged_knots(params, 6, 3)
    np.testing.assert_allclose(t[4:6], [(0.1 + 0.3 + 0.6) / 3, (0.3 + 0.6 + 0.8) / 3])
