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


@pytest.mark.parametrize("margin", [1e-4, 0.05])
def test_surface_cells_mark_every_cell_within_margin_of_a_face(margin):
    """surface_cells is conservative: every point within `margin` of a terrain face (the
    distance by trimesh's closest points) lies in a marked cell; and it marks few cells for
    axis-aligned faces (a floor marks one layer)."""
    rng = np.random.default_rng(3)
    tilted = trimesh.creation.icosphere(subdivisions=1, radius=0.7)
    tilted.apply_translation([0.2, 0.5, -0.1])
    floor = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    caster = raycast.Raycaster([Mesh(m.vertices, m.faces, np.zeros_like(m.vertices))
                                for m in (tilted, floor)])
    origin, cell, shape = np.array([-1.0, -0.3, -1.0]), 0.04, (50, 40, 50)
    marked = caster.surface_cells(origin, cell, shape, margin, 10**8)
    both = trimesh.util.concatenate([tilted, floor])
    # points near the surfaces (pulled onto them, then pushed off by less than the margin)
    points = rng.uniform(origin, origin + cell * np.array(shape), size=(20000, 3))
    on, _, _ = trimesh.proximity.closest_point(both, points)
    push = rng.normal(size=points.shape)
    push *= rng.uniform(0, 0.999 * margin, size=(len(points), 1)) / np.linalg.norm(push, axis=1,
                                                                                    keepdims=True)
    near = on + push
    inside = np.all((near >= origin) & (near < origin + cell * np.array(shape)), axis=1)
    index = np.floor((near[inside] - origin) / cell).astype(int)
    assert marked[tuple(index.T)].all()
    assert marked.mean() < 0.25  # the slabs of the faces' planes, not their boxes
    assert caster.surface_cells(origin, cell, shape, margin, 100) is None  # too much work
    flat = raycast.Raycaster([Mesh(floor.vertices, floor.faces, np.zeros((4, 3)))])
    layers = flat.surface_cells(origin, cell, shape, margin, 10**8).any(axis=(0, 2))
    assert np.flatnonzero(layers).tolist() == ([6, 7, 8] if margin > 0.5 * cell else [7])
    # y = 0 lies 0.3 = 7.5 cells above the origin: in layer 7, and margin 0.05 reaches 6 and 8
