"""scenec.spline.insert: refinement and Bezier extraction leave the function unchanged."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from scipy.interpolate import BSpline, NdBSpline

from scenec.spline.insert import bezier_extract, extraction_operators, insert_knot, refine_knots
from scenec.spline.knots import breakpoints

from .conftest import assert_close, random_knots

DEGREES = [1, 2, 3, 4, 5]


def bernstein(degree, x):
    """(m, degree + 1) Bernstein polynomials at x, from the closed form."""
    k = np.arange(degree + 1)
    return np.array([comb(degree, i) for i in k]) * x[:, None] ** k * (1 - x[:, None]) ** (degree - k)


@pytest.mark.parametrize("degree", DEGREES)
def test_refinement_leaves_curve_unchanged(rng, degree):
    t = random_knots(rng, degree + 6, degree)
    ctrl = rng.normal(size=(degree + 6, 3))
    new = np.concatenate([rng.random(5), [t[degree + 1]] * 1, [0.5] * degree])
    Q, t2 = refine_knots(ctrl, t, degree, new)
    assert Q.shape == (ctrl.shape[0] + new.size, 3)
    np.testing.assert_array_equal(t2, np.sort(np.concatenate([t, new])))
    u = np.concatenate([rng.random(500), t2])
    assert_close(BSpline(t2, Q, degree)(u), BSpline(t, ctrl, degree)(u))


def test_insert_knot_single_and_repeated(rng):
    t = random_knots(rng, 7, 3)
    ctrl = rng.normal(size=(7, 2))
    Q, t2 = insert_knot(ctrl, t, 3, 0.4, times=3)
    assert np.count_nonzero(t2 == 0.4) == 3
    u = rng.random(200)
    assert_close(BSpline(t2, Q, 3)(u), BSpline(t, ctrl, 3)(u))
    # multiplicity p at u: the curve passes through the middle new control point
    assert_close(Q[np.searchsorted(t2, 0.4) - 1], BSpline(t, ctrl, 3)(0.4))


@pytest.mark.parametrize("bad", [[0.0], [1.0], [1.5]])
def test_refine_rejects_knots_outside_the_open_domain(rng, bad):
    t = random_knots(rng, 6, 2)
    with pytest.raises(ValueError, match="strictly inside"):
        refine_knots(np.zeros((6, 3)), t, 2, bad)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_refinement_along_each_lattice_axis(rng, axis):
    degrees = (3, 2, 1)
    shape = (6, 5, 4)
    knots = [random_knots(rng, n, p) for n, p in zip(shape, degrees, strict=True)]
    lattice = rng.normal(size=shape + (3,))
    new = rng.random(4)
    L2, t2 = refine_knots(lattice, knots[axis], degrees[axis], new, axis=axis)
    assert L2.shape[axis] == shape[axis] + 4
    knots2 = list(knots)
    knots2[axis] = t2
    uvw = rng.random((400, 3))
    assert_close(NdBSpline(tuple(knots2), L2, degrees)(uvw),
                 NdBSpline(tuple(knots), lattice, degrees)(uvw))


@pytest.mark.parametrize("axis", [0, 1])
def test_refinement_of_a_surface(rng, axis):
    tu, tv = random_knots(rng, 5, 3), random_knots(rng, 4, 2)
    ctrl = rng.normal(size=(5, 4, 2))
    knots = [tu, tv]
    C2, knots[axis] = refine_knots(ctrl, knots[axis], (3, 2)[axis], [0.2, 0.6], axis=axis)
    uv = rng.random((300, 2))
    assert_close(NdBSpline(tuple(knots), C2, (3, 2))(uv), NdBSpline((tu, tv), ctrl, (3, 2))(uv))


@pytest.mark.parametrize("degree", DEGREES)
def test_bezier_extraction_reproduces_every_span(rng, degree):
    t = random_knots(rng, degree + 7, degree)
    ctrl = rng.normal(size=(degree + 7, 3))
    bez, breaks = bezier_extract(ctrl, t, degree)
    np.testing.assert_array_equal(breaks, breakpoints(t, degree))
    assert bez.shape == (breaks.size - 1, degree + 1, 3)
    for s in range(breaks.size - 1):
        # x from the rounded u, so a short span does not magnify the rounding of u itself
        u = rng.uniform(breaks[s], breaks[s + 1], 50)
        x = (u - breaks[s]) / (breaks[s + 1] - breaks[s])
        assert_close(np.einsum("mk,kd->md", bernstein(degree, x), bez[s]),
                     BSpline(t, ctrl, degree)(u))


def test_bezier_extraction_along_a_lattice_axis(rng):
    degrees, shape = (2, 3, 1), (4, 6, 3)
    knots = [random_knots(rng, n, p) for n, p in zip(shape, degrees, strict=True)]
    lattice = rng.normal(size=shape + (3,))
    bez, breaks = bezier_extract(lattice, knots[1], 3, axis=1)
    assert bez.shape == (breaks.size - 1, 4, 4, 3, 3)
    s = 1
    bez_knots = np.r_[[breaks[s]] * 4, [breaks[s + 1]] * 4]
    uvw = rng.random((200, 3))
    uvw[:, 1] = breaks[s] + uvw[:, 1] * (breaks[s + 1] - breaks[s])
    assert_close(NdBSpline((knots[0], bez_knots, knots[2]), bez[s], degrees)(uvw),
                 NdBSpline(tuple(knots), lattice, degrees)(uvw))


@pytest.mark.parametrize("degree", DEGREES)
def test_extraction_operators_give_the_basis(rng, degree):
    t = random_knots(rng, degree + 6, degree)
    C, first, spans = extraction_operators(t, degree)
    eye = np.eye(t.size - degree - 1)
    for s in range(spans.size):
        u = rng.uniform(t[spans[s]], t[spans[s] + 1], 40)
        x = (u - t[spans[s]]) / (t[spans[s] + 1] - t[spans[s]])
        local = BSpline(t, eye, degree)(u)[:, first[s] : first[s] + degree + 1]
        assert_close(bernstein(degree, x) @ C[s], local)
