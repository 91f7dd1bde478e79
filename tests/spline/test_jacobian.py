"""scenec.spline.jacobian: det J's Bernstein bounds per knot cell against scipy's NdBSpline."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.spline.basis import find_span
from scenec.spline.jacobian import (
    FOLDED,
    NEGATIVE,
    POSITIVE,
    UNCERTAIN,
    _split_all,
    bernstein_product_matrix,
    certify_det_jacobian,
)
from scenec.spline.knots import greville
from scenec.spline.trivariate import Trivariate

from .conftest import random_knots

DEGREES = [(1, 1, 1), (3, 2, 1), (2, 3, 3), (3, 3, 1), (1, 3, 2)]


def scipy_det(tri: Trivariate, uvw: np.ndarray) -> np.ndarray:
    """det J from NdBSpline's own partial derivatives: an independent reference."""
    nd = NdBSpline(tri.knots, tri.lattice, tri.degrees)
    J = np.stack([nd(uvw, nu=tuple(int(a == axis) for a in range(3))) for axis in range(3)], axis=-1)
    return np.linalg.det(J)


def jittered_grid(rng, degrees, noise=0.06):
    """A near-identity lattice with non-uniform knots, jittered: some cells fold, most not."""
    shape = tuple(p + 1 + int(rng.integers(1, 4)) for p in degrees)
    knots = tuple(random_knots(rng, n, p) for n, p in zip(shape, degrees, strict=True))
    g = [greville(t, p) for t, p in zip(knots, degrees, strict=True)]
    lattice = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1)
    return Trivariate(lattice + noise * rng.normal(size=lattice.shape), knots, degrees)


def cell_of(tri: Trivariate, bounds, uvw: np.ndarray) -> np.ndarray:
    """Row of bounds holding each parameter point (via find_span and the spans' positions)."""
    position = []
    for axis in range(3):
        spans = tri.extraction(axis)[2]
        span = find_span(tri.knots[axis], tri.degrees[axis], uvw[:, axis])
        position.append(np.searchsorted(spans, span))
    n_spans = bounds.index.max(axis=0) + 1
    flat = np.ravel_multi_index(tuple(position), tuple(n_spans))
    assert np.array_equal(np.ravel_multi_index(tuple(bounds.index.T), tuple(n_spans)),
                          np.arange(len(bounds.index)))
    return flat


def test_bernstein_product_matrix_against_pointwise_products():
    x = np.linspace(0, 1, 7)
    from math import comb

    def bern(i, n):
        return comb(n, i) * x ** i * (1 - x) ** (n - i)

    E = bernstein_product_matrix(2, 3)
    for i, j in itertools.product(range(3), range(4)):
        rebuilt = sum(E[k, i, j] * bern(k, 5) for k in range(6))
        assert np.allclose(rebuilt, bern(i, 2) * bern(j, 3), atol=1e-14)


@pytest.mark.parametrize("degrees", DEGREES)
def test_sampled_det_lies_within_its_cells_bounds(rng, degrees):
    tri = jittered_grid(rng, degrees)
    bounds = certify_det_jacobian(tri)
    uvw = rng.random((20000, 3))
    det = scipy_det(tri, uvw)
    cell = cell_of(tri, bounds, uvw)
    slack = 1e-10 * np.abs(det).max()
    assert np.all(det >= bounds.low[cell] - slack)
    assert np.all(det <= bounds.high[cell] + slack)
    # the bounds are not vacuous: each cell's range is within a few times the sampled range
    assert np.all(bounds.high - bounds.low <= 50 * (det.max() - det.min()))


@pytest.mark.parametrize("degrees", DEGREES)
def test_corner_coefficients_are_det_at_corners(rng, degrees):
    tri = jittered_grid(rng, degrees, noise=0.2)
    bounds = certify_det_jacobian(tri)
    low, high = bounds.box[:, 0], bounds.box[:, 1]
    scale = np.abs(bounds.coef).max()
    for corner in itertools.product((0, 1), repeat=3):
        at = np.where(corner, high, low)
        # det J jumps across knots of low continuity: approach upper corners from inside the cell
        inside = at - np.where(corner, 1e-9, 0.0) * (high - low)
        coef = bounds.coef[:, -corner[0], -corner[1], -corner[2]]
        tol = 1e-12 if not any(corner) else 1e-6
        assert np.allclose(scipy_det(tri, inside), coef, rtol=0, atol=tol * scale)


def test_split_children_match_the_parent_polynomial(rng):
    """de Casteljau octants: child coefficients at the child's corners = parent at those points."""
    coef = rng.normal(size=(3, 4, 5, 2))
    children = _split_all(coef).reshape(3, 2, 2, 2, 4, 5, 2)
    from math import comb

    def evaluate(c, x, y, z):
        def b(n, t):
            return np.array([comb(n - 1, i) * t ** i * (1 - t) ** (n - 1 - i) for i in range(n)])
        return np.einsum("i,j,k,nijk->n", b(c.shape[1], x), b(c.shape[2], y), b(c.shape[3], z), c)

    for su, sv, sw in itertools.product((0, 1), repeat=3):
        child = children[:, su, sv, sw]
        for x, y, z in [(0.3, 0.6, 0.1), (1.0, 0.0, 0.5), (0.0, 1.0, 1.0)]:
            parent_at = ((su + x) / 2, (sv + y) / 2, (sw + z) / 2)
            assert np.allclose(evaluate(child, x, y, z), evaluate(coef, *parent_at), atol=1e-12)


def test_fold_made_on_purpose_is_reported_in_its_cells():
    """Trilinear lattice, one control point pushed past its +u neighbour: the four cells on the
    +u side of it turn inside out at that corner; cells not touching it stay certified."""
    tri = Trivariate.identity((5, 5, 5), (1, 1, 1))
    lattice = tri.lattice.copy()
    lattice[2, 2, 2, 0] += 1.5 * 0.25  # past lattice[3, 2, 2]
    tri = Trivariate(lattice, tri.knots, tri.degrees)
    bounds = certify_det_jacobian(tri)
    assert bounds.orientation == 1
    folded = {tuple(i) for i in bounds.index[bounds.status == FOLDED]}
    assert folded == {(2, j, k) for j in (1, 2) for k in (1, 2)}
    touching = np.all((bounds.index >= 1) & (bounds.index <= 2), axis=1)
    assert np.all(bounds.status[~touching] == POSITIVE)


def test_fold_in_a_cubic_lattice_matches_dense_sampling(rng):
    tri = Trivariate.identity((10, 6, 2), (3, 3, 1))
    lattice = tri.lattice.copy()
    lattice[5, 3, 1] += (0.5, 0.0, -1.2)  # the top pushed down through the bottom
    tri = Trivariate(lattice, tri.knots, tri.degrees)
    bounds = certify_det_jacobian(tri)
    uvw = rng.random((40000, 3))
    det = scipy_det(tri, uvw)
    cell = cell_of(tri, bounds, uvw)
    negative_cells = np.unique(cell[det < 0])
    assert negative_cells.size
    assert np.all(np.isin(bounds.status[negative_cells], (FOLDED, UNCERTAIN)))
    # a fold can only be where lattice[5, 3] acts: u-knot spans 2..5 of the cubic (support)
    folded = bounds.status == FOLDED
    assert folded.any()
    assert np.all((bounds.index[folded, 0] >= 2) & (bounds.index[folded, 0] <= 5))
    away = (bounds.index[:, 0] < 2) | (bounds.index[:, 0] > 5)
    assert away.any() and np.all(bounds.status[away] == POSITIVE)


def test_mirrored_volume_is_negative_not_folded():
    tri = Trivariate.identity((6, 5, 2), (3, 2, 1))
    mirrored = Trivariate(tri.lattice * np.array([-1.0, 1.0, 1.0]), tri.knots, tri.degrees)
    bounds = certify_det_jacobian(mirrored)
    assert bounds.orientation == -1
    assert np.all(bounds.status == NEGATIVE)
    assert np.allclose(bounds.low, -1.0) and np.allclose(bounds.high, -1.0)  # det of a mirror


def test_u_range_selects_cells(rng):
    tri = jittered_grid(rng, (3, 2, 1))
    every = certify_det_jacobian(tri)
    some = certify_det_jacobian(tri, u_range=(0.2, 0.5), orientation=every.orientation)
    meets = (every.box[:, 1, 0] > 0.2) & (every.box[:, 0, 0] < 0.5)
    assert np.array_equal(some.box, every.box[meets])
    assert np.array_equal(some.status, every.status[meets])
