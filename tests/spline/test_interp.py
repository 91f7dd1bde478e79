"""scenec.spline.interp against scipy's make_interp_spline and BSpline: the same floats, bit for
bit (the sketch's curve must not move by an ulp, or every placement's .inc would change)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline, make_interp_spline

from scenec.spline.interp import InterpCurve, deboor, find_interval, interpolate, not_a_knot


def _chord_sites(points: np.ndarray) -> np.ndarray:
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return chord / chord[-1]


def _cases(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        n = int(rng.integers(2, 16))
        points = rng.uniform(0.0, 640.0, (n, 2))
        if i % 3 == 0:
            points = np.round(points)  # whole pixels, as most scenes give them
        yield points


@pytest.mark.parametrize("seed", range(4))
def test_knots_coefficients_and_values_equal_scipys_bit_for_bit(seed):
    rng = np.random.default_rng(100 + seed)
    for points in _cases(seed, 150):
        x = _chord_sites(points)
        k = min(3, len(points) - 1)
        ref = make_interp_spline(x, points, k=k)
        curve = InterpCurve.through(x, points, k)
        np.testing.assert_array_equal(curve.knots, ref.t)
        np.testing.assert_array_equal(curve.coefs, ref.c)
        # the domain, its knots and both ends, and a little outside (extrapolated)
        u = np.concatenate([np.linspace(0.0, 1.0, 129), x, rng.uniform(-0.2, 1.2, 40)])
        for nu in range(k + 2):
            np.testing.assert_array_equal(curve(u, nu), ref(u, nu), err_msg=f"k={k} nu={nu}")


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_higher_and_even_degrees_and_one_dimensional_values(k):
    rng = np.random.default_rng(k)
    x = np.sort(rng.uniform(0.0, 3.0, 12))
    y = rng.normal(size=12)
    ref = make_interp_spline(x, y, k=k)
    t, c = interpolate(x, y, k)
    np.testing.assert_array_equal(t, ref.t)
    np.testing.assert_array_equal(c, ref.c)
    u = np.linspace(-0.5, 3.5, 301)
    for nu in range(k + 1):
        np.testing.assert_array_equal(InterpCurve(t, c, k)(u, nu), ref(u, nu))


def test_it_interpolates_and_reproduces_a_cubic_exactly():
    # not-a-knot cubic interpolation reproduces any cubic: a closed form, not scipy
    x = np.array([0.0, 0.1, 0.35, 0.5, 0.8, 1.0])
    cubic = np.stack([1 - 2 * x + 3 * x**3, 0.5 + x**2], axis=1)
    curve = InterpCurve.through(x, cubic, 3)
    np.testing.assert_allclose(curve(x), cubic, atol=1e-13)
    u = np.linspace(0.0, 1.0, 50)
    np.testing.assert_allclose(curve(u, 1), np.stack([-2 + 9 * u**2, 2 * u], axis=1), atol=1e-11)
    np.testing.assert_allclose(curve(u, 2), np.stack([18 * u, 2 + 0 * u], axis=1), atol=1e-9)


def test_knot_rule_and_span_search_by_hand():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(not_a_knot(x, 3), [0, 0, 0, 0, 2, 4, 4, 4, 4])
    np.testing.assert_array_equal(not_a_knot(x, 2), [0, 0, 0, 1.5, 2.5, 4, 4, 4])
    t = not_a_knot(x, 3)
    # the last non-empty span at the right end; the end spans outside the domain
    np.testing.assert_array_equal(find_interval(t, 3, np.array([-1.0, 0.0, 1.9, 2.0, 4.0, 9.0])),
                                  [3, 3, 3, 4, 4, 4])


def test_basis_values_sum_to_one_and_match_scipys_basis():
    t = np.array([0.0, 0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1, 1])  # a double knot: an empty span
    u = np.linspace(0.0, 1.0, 77)
    ell = find_interval(t, 3, u)
    values = deboor(t, 3, u, ell)
    np.testing.assert_allclose(values.sum(axis=1), 1.0, atol=1e-15)
    dense = BSpline(t, np.eye(t.size - 4), 3)(u)
    picked = dense[np.arange(u.size)[:, None], ell[:, None] - 3 + np.arange(4)]
    np.testing.assert_allclose(values, picked, atol=1e-15)


def test_a_degree_above_the_points_derivative_is_zero_as_scipys():
    # two points: the sketch's polyline (k = 1), whose second derivative the sketch asks for
    x, y = np.array([0.0, 1.0]), np.array([[10.0, 20.0], [30.0, 5.0]])
    curve, ref = InterpCurve.through(x, y, 1), make_interp_spline(x, y, k=1)
    u = np.linspace(0.0, 1.0, 9)
    for nu in range(3):
        np.testing.assert_array_equal(curve(u, nu), ref(u, nu))
    np.testing.assert_array_equal(curve(u, 2), 0.0)


@pytest.mark.parametrize("seed", range(4))
def test_pchip_equals_scipys_pchip_interpolator_bit_for_bit(seed):
    from scipy.interpolate import PchipInterpolator

    from scenec.spline.interp import pchip

    rng = np.random.default_rng(seed)
    for case in range(200):
        n, d = int(rng.integers(2, 12)), int(rng.integers(1, 4))
        x = np.sort(rng.choice(np.arange(60), n, replace=False)).astype(float)  # key frames
        y = rng.normal(size=(n, d)) * rng.choice([0.01, 1.0, 100.0])
        if case % 3 == 0:
            y[rng.random((n, d)) < 0.3] = 0.0  # flat keys: zero slopes
        if case % 5 == 0:
            y = np.cumsum(np.abs(y), axis=0)  # monotone keys
        at = np.concatenate([np.arange(x[0], x[-1] + 1), rng.uniform(x[0] - 3, x[-1] + 3, 20)])
        ref = np.asarray(PchipInterpolator(x, y, axis=0)(at)).reshape(len(at), -1)
        np.testing.assert_array_equal(pchip(x, y, at), ref)


def test_pchip_keeps_monotone_keys_monotone_and_passes_through_them():
    from scenec.spline.interp import pchip

    x = np.array([0.0, 3.0, 4.0, 10.0])
    y = np.array([[0.0], [0.1], [0.9], [1.0]])  # a steep middle: a cubic spline overshoots
    at = np.linspace(0.0, 10.0, 201)
    values = pchip(x, y, at)[:, 0]
    assert (np.diff(values) >= 0).all() and values.min() >= 0.0 and values.max() <= 1.0
    np.testing.assert_allclose(pchip(x, y, x), y, atol=1e-15)
