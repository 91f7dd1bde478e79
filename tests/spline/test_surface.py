"""scenec.spline.surface against scipy's NdBSpline and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.spline.knots import clamped_uniform_knots
from scenec.spline.surface import surface_eval, surface_normals

from .conftest import assert_close, random_knots

DEGREE_PAIRS = [(1, 1), (2, 3), (3, 1), (3, 3), (5, 4)]


def random_surface(rng, pu, pv, dim=3):
    nu, nv = pu + 1 + int(rng.integers(1, 6)), pv + 1 + int(rng.integers(1, 6))
    tu, tv = random_knots(rng, nu, pu), random_knots(rng, nv, pv)
    return rng.normal(size=(nu, nv, dim)), tu, tv


@pytest.mark.parametrize(("pu", "pv"), DEGREE_PAIRS)
@pytest.mark.parametrize(("du", "dv"), [(0, 0), (1, 0), (0, 1), (1, 1)])
@pytest.mark.parametrize("dim", [1, 3, 4])
def test_surface_against_ndbspline(rng, pu, pv, du, dv, dim):
    ctrl, tu, tv = random_surface(rng, pu, pv, dim)
    uv = np.concatenate([rng.random((300, 2)), [[0, 0], [1, 1], [1, 0], [0, 1]]])
    expected = NdBSpline((tu, tv), ctrl, (pu, pv))(uv, nu=(du, dv))
    scale = np.max(np.abs(expected), initial=1.0)
    got = surface_eval(ctrl, tu, tv, pu, pv, uv[:, 0], uv[:, 1], du=du, dv=dv)
    assert_close(got / scale, expected / scale)


def test_surface_corners_are_control_points(rng):
    ctrl, tu, tv = random_surface(rng, 3, 2)
    got = surface_eval(ctrl, tu, tv, 3, 2, [0, 1, 0, 1], [0, 0, 1, 1])
    np.testing.assert_allclose(got, ctrl[[0, -1, 0, -1], [0, 0, -1, -1]], rtol=0, atol=1e-15)


@pytest.mark.parametrize(("pu", "pv"), DEGREE_PAIRS)
def test_normals_against_finite_differences(rng, pu, pv):
    ctrl, tu, tv = random_surface(rng, pu, pv)
    u, v = rng.uniform(0.05, 0.95, (2, 100))
    h = 1e-6

    def S(u, v):
        return surface_eval(ctrl, tu, tv, pu, pv, u, v)

    n_fd = np.cross((S(u + h, v) - S(u - h, v)) / (2 * h), (S(u, v + h) - S(u, v - h)) / (2 * h))
    n_fd /= np.linalg.norm(n_fd, axis=1, keepdims=True)
    got = surface_normals(ctrl, tu, tv, pu, pv, u, v)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-14)
    ok = np.abs(np.einsum("md,md->m", got, n_fd)) > 1 - 1e-5  # kinks of degree 1 excepted
    assert ok.mean() > 0.9 and np.all(np.einsum("md,md->m", got, n_fd)[ok] > 0)


def test_normals_of_a_tilted_plane():
    tu, tv = clamped_uniform_knots(4, 3), clamped_uniform_knots(3, 2)
    g = np.stack(np.meshgrid(np.linspace(0, 1, 4), np.linspace(0, 1, 3), indexing="ij"), -1)
    ctrl = np.concatenate([g, 0.5 * g[..., :1] + 0.25 * g[..., 1:]], axis=-1)
    n = surface_normals(ctrl, tu, tv, 3, 2, np.full(5, 0.3), np.linspace(0, 1, 5))
    expected = np.array([-0.5, -0.25, 1.0]) / np.linalg.norm([-0.5, -0.25, 1.0])
    np.testing.assert_allclose(n, np.broadcast_to(expected, n.shape), atol=1e-14)


def test_degenerate_normal_is_zero():
    tu = tv = clamped_uniform_knots(2, 1)
    ctrl = np.zeros((2, 2, 3))
    ctrl[1, :, 0] = 1.0  # S_v = 0 everywhere: a curve, not a surface
    n = surface_normals(ctrl, tu, tv, 1, 1, [0.5], [0.5])
    np.testing.assert_array_equal(n, 0.0)
