"""Raycaster.offset_bounds in blocks (bounded memory) gives what one call over all points gives,
and the bounds a sphere's closed form gives."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import scenec.raycast as raycast
from scenec.geometry.mesh import Mesh


@pytest.fixture(scope="module")
def ball():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    return raycast.Raycaster([Mesh(sphere.vertices, sphere.faces, sphere.vertex_normals)])


def test_blocks_match_one_pass_and_the_sphere(ball, monkeypatch):
    rng = np.random.default_rng(2)
    points = rng.uniform(-1.5, 1.5, size=(5000, 3))
    points[:, 1] = np.abs(points[:, 1])  # above the equator: the way down meets the sphere
    up = np.tile([0.0, 1.0, 0.0], (len(points), 1))
    whole = ball.offset_bounds(points, up)
    monkeypatch.setattr(raycast, "_PROBE_BLOCK", 777)
    np.testing.assert_array_equal(ball.offset_bounds(points, up), whole)
    monkeypatch.setattr(raycast, "_THREAD_MIN", 100)  # and split across three threads
    monkeypatch.setattr(raycast, "_probe_threads", lambda: 3)
    np.testing.assert_array_equal(ball.offset_bounds(points, up), whole)
    # closed form: over the sphere's top, the surface is at y = sqrt(1 - x^2 - z^2)
    r2 = points[:, 0] ** 2 + points[:, 2] ** 2
    over = r2 < 0.8
    top = np.sqrt(1.0 - r2[over])
    np.testing.assert_allclose(whole[over], top - points[over, 1], atol=2e-3)  # the facets
    assert np.all(whole[r2 > 1.05] == -np.inf)  # nothing below


def test_offset_bounds_are_the_two_first_hit_probes_bit_for_bit(ball):
    """The fused kernel against its definition through first_hits (up, then down)."""
    rng = np.random.default_rng(5)
    points = rng.uniform(-1.4, 1.4, size=(4000, 3))
    directions = rng.normal(size=points.shape)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    eps = 1e-7 * max(1.0, ball.size)
    start = points + eps * directions
    up, down = ball.first_hits(start, directions), ball.first_hits(start, -directions)
    expected = np.where(up.hit & ~up.front, eps + up.t,
                        np.where(down.hit & down.front, eps - down.t, -np.inf))
    got = ball.offset_bounds(points, directions)
    np.testing.assert_array_equal(got, expected)
    inside = np.linalg.norm(points, axis=1) < 0.95
    assert np.all(got[inside] > 0) and np.all(got[np.linalg.norm(points, axis=1) > 1.05] <= 0)


def test_a_reach_keeps_every_bound_above_it_and_nothing_else(ball):
    rng = np.random.default_rng(6)
    points = rng.uniform(-2.5, 2.5, size=(6000, 3))
    down = np.tile([0.0, -1.0, 0.0], (len(points), 1))  # up is -y: the sphere lies "below" +y
    full = ball.offset_bounds(points, down)
    reach = rng.uniform(0.0, 2.0, size=len(points))
    short = ball.offset_bounds(points, down, reach)
    keep = full >= -reach
    np.testing.assert_array_equal(short[keep], full[keep])  # inside ones and gaps within reach
    assert np.all((short[~keep] == full[~keep]) | (short[~keep] == -np.inf))
    assert np.any(short[~keep] == -np.inf) and np.any(full > 0)


def test_first_hits_numpy_twins_match_the_kernels_bit_for_bit(ball):
    """Before numba has started, first_hits runs numpy twins of _prepare and _finish: the same
    arrays as the kernels', on rays that hit the sphere from outside and inside and that miss,
    with a t_min per ray; and the hits lie on the sphere (its facets within 2e-3)."""
    rng = np.random.default_rng(7)
    n = 20000
    origins = np.concatenate([rng.normal(size=(n // 2, 3)) * 3.0,  # outside and some inside
                              rng.uniform(-0.3, 0.3, size=(n // 2, 3))])
    directions = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 3, size=(n, 1))
    t_min = rng.uniform(0.0, 0.2, size=n)
    centre = np.array([0.1, -0.2, 0.3])
    ours = raycast._prepare_numpy(origins, directions, t_min, centre)
    theirs = raycast._prepare(origins, directions, t_min, centre)
    for a, b in zip(ours, theirs, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    start32, dir32, unit = theirs
    face_id = ball._scene.run((origins + t_min[:, None] * unit - ball.centre).astype(np.float32),
                              dir32)
    assert 0 < (face_id < 0).sum() < n  # some miss
    args = (origins, unit, face_id, ball._corner, ball._normal, ball._owner, ball._face_start)
    for a, b in zip(raycast._finish_numpy(*args), raycast._finish(*args), strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    hits = ball.first_hits(origins, directions, t_min)
    np.testing.assert_allclose(np.linalg.norm(hits.points[hits.hit], axis=1), 1.0, atol=2e-3)
