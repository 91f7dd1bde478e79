"""The refinement's cheap screen (bounds.edge_screen, second_derivative_bounds) against
independent references: scipy's NdBSpline second derivatives, the compose module's exact Bezier
bound, and the refinement itself run without the screen (same mesh, same report)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

import scenec.place.refine as refine_pkg
from scenec.place.refine import RefineOptions, refine_mesh
from scenec.place.refine.bounds import edge_screen, edge_screen_at, second_derivative_bounds
from scenec.spline.compose import chord_deviation, compose_line
from scenec.spline.knots import breakpoints
from scenec.spline.trivariate import Trivariate

from .test_refine import bending_volume, folded_volume, placed

DEGREES = [(3, 3, 1), (1, 2, 1), (2, 4, 5), (3, 2, 2)]


def random_volume(degrees, seed):
    rng = np.random.default_rng(seed)
    shape = tuple(p + 1 + int(rng.integers(2, 6)) for p in degrees)
    knots = tuple(np.sort(np.concatenate([np.zeros(p + 1), rng.random(n - p - 1), np.ones(p + 1)]))
                  for n, p in zip(shape, degrees, strict=True))
    return Trivariate(rng.normal(size=shape + (3,)), knots, degrees)


@pytest.mark.parametrize("degrees", DEGREES)
def test_second_derivative_bounds_hold_scipys_derivatives_in_every_cell(degrees):
    volume = random_volume(degrees, 7)
    spline = NdBSpline(volume.knots, volume.lattice, volume.degrees)
    M = second_derivative_bounds(volume)
    bps = [breakpoints(volume.knots[ax], volume.degrees[ax]) for ax in range(3)]
    rng = np.random.default_rng(1)
    x = rng.random((4000, 3))
    cell = [np.clip(np.searchsorted(bps[ax], x[:, ax], side="right") - 1, 0, len(bps[ax]) - 2)
            for ax in range(3)]
    tight = 0.0
    for i in range(3):
        for j in range(3):
            nu = [0, 0, 0]
            nu[i] += 1
            nu[j] += 1
            sampled = np.linalg.norm(spline(x, nu=tuple(nu)), axis=1)
            bound = M[cell[0], cell[1], cell[2], i, j]
            assert np.all(sampled <= bound * (1 + 1e-9) + 1e-9), (i, j)
            tight = max(tight, float(np.max(sampled / np.maximum(bound, 1e-300))))
    assert tight > 0.3  # a bound, and not a uselessly loose one


@pytest.mark.parametrize("degrees", DEGREES)
def test_the_screen_is_never_below_the_exact_bound_and_passes_short_edges(degrees):
    volume = random_volume(degrees, sum(degrees))
    rng = np.random.default_rng(3)
    a = rng.random((3000, 3))
    b = np.clip(a + rng.choice([0.003, 0.03, 0.3], size=(3000, 1)) * rng.normal(size=(3000, 3)), 0, 1)
    b[:5] = a[:5]  # points
    upper = edge_screen(volume, a, b)
    exact, _ = chord_deviation(compose_line(volume, a, b), volume.evaluate(a), volume.evaluate(b))
    # an edge crossing an interior knot plane is left to the exact bound (inf)
    crosses = np.zeros(len(a), dtype=bool)
    for ax in range(3):
        inner = breakpoints(volume.knots[ax], volume.degrees[ax])[1:-1]
        lo, hi = np.minimum(a[:, ax], b[:, ax]), np.maximum(a[:, ax], b[:, ax])
        crosses |= ((inner[None] > lo[:, None] + 1e-12) & (inner[None] < hi[:, None] - 1e-12)).any(1)
    np.testing.assert_array_equal(np.isinf(upper), crosses)
    assert np.all(upper[~crosses] >= exact[~crosses])
    assert (~crosses).mean() > 0.4


@pytest.mark.parametrize("degrees", [(3, 3, 1), (2, 3, 2)])
def test_the_screen_at_indices_is_the_screen_of_the_gathered_ends(degrees):
    """edge_screen_at (the ends read in the kernel, as the refinement calls it) against
    edge_screen of the gathered (n, 3) ends, bit for bit, over a subset of the edges in any
    order, repeats included."""
    volume = random_volume(degrees, sum(degrees))
    rng = np.random.default_rng(4)
    c_uvw = np.clip(0.5 + np.cumsum(rng.normal(scale=0.01, size=(2000, 3)), axis=0), 0, 1)
    c_uvw[:7] = c_uvw[7:14]  # repeated points: zero-length edges
    lo = rng.integers(0, 1990, size=9000)
    hi = lo + rng.integers(0, 10, size=9000)  # near along the walk: most in one cell
    edges = rng.integers(0, 9000, size=5000)
    curvature = second_derivative_bounds(volume)
    ours = edge_screen_at(volume, c_uvw, lo, hi, edges, curvature)
    theirs = edge_screen(volume, c_uvw[lo[edges]], c_uvw[hi[edges]], curvature)
    np.testing.assert_array_equal(ours.view(np.int64), theirs.view(np.int64))
    assert np.isfinite(ours).mean() > 0.1 and np.isinf(ours).any()
    assert edge_screen_at(volume, c_uvw, lo, hi, edges[:0]).shape == (0,)


@pytest.mark.parametrize("volume_fn", [bending_volume, folded_volume])
@pytest.mark.parametrize("model_name", ["car", "snake", "box"])
def test_refinement_with_the_screen_equals_refinement_without(volume_fn, model_name, monkeypatch):
    volume = volume_fn()
    model, uvw = placed(model_name)
    options = RefineOptions(tolerance=0.01)
    screened = []
    real = refine_pkg.edge_screen_at  # what the rounds call (the ends read by index)

    def counting(*args, **kwargs):
        upper = real(*args, **kwargs)
        screened.append(int(np.count_nonzero(upper <= options.tolerance)))
        return upper

    monkeypatch.setattr(refine_pkg, "edge_screen_at", counting)
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, options)
    assert sum(screened) > 0  # the screen passed edges the exact bound then never saw
    calls = []

    def no_screen(volume, c_uvw, lo, hi, edges, curvature=None):
        calls.append(len(edges))
        return np.full(len(edges), np.inf)

    monkeypatch.setattr(refine_pkg, "edge_screen_at", no_screen)
    mesh2, out_uvw2, report2 = refine_mesh(volume, model, uvw, options)
    assert calls  # the exact path really ran
    np.testing.assert_array_equal(mesh.faces, mesh2.faces)
    np.testing.assert_array_equal(mesh.vertices, mesh2.vertices)
    np.testing.assert_array_equal(out_uvw, out_uvw2)
    for key in ("certified_max_bound", "edges_over_tolerance", "edges_split", "rounds"):
        assert report[key] == report2[key], key
