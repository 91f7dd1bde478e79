"""scenec.spline.compose: exact Bezier pieces of F along straight segments, certified bound."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.spline.compose import bezier_eval, chord_deviation, compose_line
from scenec.spline.knots import breakpoints, clamped_uniform_knots
from scenec.spline.trivariate import Trivariate

from .conftest import assert_close, random_knots

DEGREES = [(3, 3, 3), (1, 2, 1), (2, 4, 5)]


def random_trivariate(rng, degrees):
    shape = tuple(p + 1 + int(rng.integers(2, 6)) for p in degrees)
    knots = tuple(random_knots(rng, n, p) for n, p in zip(shape, degrees, strict=True))
    return Trivariate(rng.normal(size=shape + (3,)), knots, degrees)


def random_segments(rng, n):
    a, b = rng.random((2, n, 3))
    b[: n // 4] = a[: n // 4] + 0.02 * rng.normal(size=(n // 4, 3))  # short edges
    b[n // 4 : n // 4 + 3, 1:] = a[n // 4 : n // 4 + 3, 1:]  # along u only
    b[-1] = a[-1]  # a point
    return a, np.clip(b, 0, 1)


@pytest.mark.parametrize("degrees", DEGREES)
def test_pieces_evaluate_to_the_composition(rng, degrees):
    tri = random_trivariate(rng, degrees)
    a, b = random_segments(rng, 300)
    pieces = compose_line(tri, a, b)
    assert pieces.degree == sum(degrees)
    assert pieces.ctrl.shape[1:] == (sum(degrees) + 1, 3)
    seg = rng.integers(0, 300, 5000)
    t = np.concatenate([rng.random(4995), [0, 1, 0, 1, 0.5]])
    expected = NdBSpline(tri.knots, tri.lattice, degrees)(a[seg] + t[:, None] * (b - a)[seg])
    assert_close(pieces.evaluate(seg, t), expected)


@pytest.mark.parametrize("degrees", DEGREES)
def test_pieces_break_exactly_at_knot_crossings(rng, degrees):
    tri = random_trivariate(rng, degrees)
    a, b = random_segments(rng, 50)
    pieces = compose_line(tri, a, b)
    for s in range(50):
        crossings = [0.0, 1.0]
        for axis in range(3):
            if b[s, axis] != a[s, axis]:
                k = breakpoints(tri.knots[axis], degrees[axis])[1:-1]
                tc = (k - a[s, axis]) / (b[s, axis] - a[s, axis])
                crossings.extend(tc[(tc > 1e-13) & (tc < 1 - 1e-13)])
        expected = np.unique(np.round(crossings, 12))
        np.testing.assert_allclose(pieces.breaks(s), expected, atol=1e-12)


def test_pieces_are_c2_joined_for_cubics(rng):
    tri = random_trivariate(rng, (3, 3, 3))
    a, b = np.array([[0.01, 0.2, 0.3]]), np.array([[0.99, 0.7, 0.9]])
    pieces = compose_line(tri, a, b)
    assert pieces.t.shape[0] > 3
    np.testing.assert_allclose(pieces.ctrl[1:, 0], pieces.ctrl[:-1, -1], atol=1e-13)


@pytest.mark.parametrize("degrees", DEGREES)
def test_control_polygon_contains_the_curve(rng, degrees):
    tri = random_trivariate(rng, degrees)
    a, b = random_segments(rng, 200)
    pieces = compose_line(tri, a, b)
    tau = np.linspace(0, 1, 41)
    m = pieces.segment.size
    samples = bezier_eval(np.repeat(pieces.ctrl, tau.size, axis=0), np.tile(tau, m))
    samples = samples.reshape(m, tau.size, 3)
    lo, hi = pieces.ctrl.min(axis=1), pieces.ctrl.max(axis=1)
    assert np.all(samples >= lo[:, None] - 1e-12) and np.all(samples <= hi[:, None] + 1e-12)


@pytest.mark.parametrize("degrees", DEGREES)
def test_chord_deviation_bounds_the_sampled_deviation(rng, degrees):
    tri = random_trivariate(rng, degrees)
    a, b = random_segments(rng, 200)
    pieces = compose_line(tri, a, b)
    p1, p2 = tri.evaluate(a), tri.evaluate(b)
    bound, t_split = chord_deviation(pieces, p1, p2)
    t = np.linspace(0, 1, 2001)
    curve = tri.evaluate((a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 3))
    curve = curve.reshape(200, t.size, 3)
    axis = p2 - p1
    length = np.linalg.norm(axis, axis=1)
    unit = np.divide(axis, length[:, None], out=np.zeros_like(axis), where=length[:, None] > 0)
    rel = curve - p1[:, None]
    perp = rel - np.einsum("stk,sk->st", rel, unit)[..., None] * unit[:, None]
    sampled = np.linalg.norm(perp, axis=2).max(axis=1)
    assert np.all(bound >= sampled - 1e-12)
    assert np.all((t_split >= 0) & (t_split <= 1))
    # The bound is tight to first order: for short edges it is close to the true deviation.
    short = slice(0, 50)
    assert np.all(bound[short] <= 4 * sampled[short] + 1e-9)


def test_chord_deviation_of_an_affine_map_is_zero(rng):
    tri = Trivariate.identity((6, 5, 4), (3, 2, 3), box=[[0, 0, 0], [2, 3, 1]])
    a, b = rng.random((2, 100, 3))
    pieces = compose_line(tri, a, b)
    bound, _ = chord_deviation(pieces, tri.evaluate(a), tri.evaluate(b))
    np.testing.assert_allclose(bound, 0.0, atol=1e-13)


def test_split_parameter_is_the_nodal_value_of_the_farthest_control_point():
    knots = (clamped_uniform_knots(4, 3), clamped_uniform_knots(2, 1), clamped_uniform_knots(2, 1))
    lattice = Trivariate.identity((4, 2, 2), (3, 1, 1)).lattice.copy()
    lattice[1:3, :, :, 2] += 1.0  # bend up the middle: a symmetric bump along u
    tri = Trivariate(lattice, knots, (3, 1, 1))
    a, b = np.array([[0.0, 0.5, 0.0]]), np.array([[1.0, 0.5, 0.0]])
    pieces = compose_line(tri, a, b)
    bound, t_split = chord_deviation(pieces, tri.evaluate(a), tri.evaluate(b))
    assert pieces.t.shape[0] == 1 and pieces.degree == 5
    np.testing.assert_allclose(t_split, [0.4])  # control points 2 and 3 tie: the first wins
    assert bound[0] >= tri.evaluate([[0.5, 0.5, 0.0]])[0, 2]


def test_compose_rejects_points_outside_the_cube():
    tri = Trivariate.identity((4, 4, 4), (3, 3, 3))
    with pytest.raises(ValueError, match="cube"):
        compose_line(tri, [[0, 0, 0]], [[1.2, 0, 0]])
