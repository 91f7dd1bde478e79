"""ops.weld / close_groups (hash grid, union-find) against scipy's cKDTree pairs and connected
components: the same groups, numbered the same way."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scenec.geometry import ops
from scenec.geometry.mesh import Mesh


def _groups(pairs, n):
    """(group of each of n points, first point of each group) from scipy's connected components
    of the pairs, groups numbered by their first point."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inverse], first[order]


def reference(vertices, tol):
    pairs = cKDTree(vertices).query_pairs(tol, output_type="ndarray")
    return _groups(pairs, len(vertices))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.0, 1e-9, 3e-4, 0.05])
def test_groups_equal_the_kdtree_graphs(seed, tol):
    rng = np.random.default_rng(seed)
    base = rng.random((2000, 3)) * 10 - 5
    if seed % 2:  # on a grid: many points share coordinates and sit on cell faces
        base = np.round(base * 4) / 4
    copies = base[rng.integers(0, len(base), 1500)] + rng.normal(size=(1500, 3)) * 1e-4
    vertices = rng.permutation(np.concatenate([base, copies, copies[:200]]))
    index, first = ops.weld(vertices, tol)
    ref_index, ref_first = reference(vertices, tol)
    np.testing.assert_array_equal(index, ref_index)
    np.testing.assert_array_equal(first, ref_first)


def test_a_chain_joins_transitively_and_nothing_is_empty():
    chain = np.zeros((5, 3))
    chain[:, 0] = np.arange(5) * 0.9e-3  # each within 1e-3 of the next, the ends 3.6e-3 apart
    index, first = ops.weld(chain, 1e-3)
    assert index.tolist() == [0] * 5 and first.tolist() == [0]
    index, first = ops.weld(np.zeros((0, 3)), 1e-3)
    assert index.size == 0 and first.size == 0


@pytest.mark.parametrize("seed", range(3))
def test_compiled_corner_angles_are_numpys_bit_for_bit(seed):
    """crease_normals' compiled corner angles against ops.corner_angles (numpy), so the normals
    keep their bytes; and against the closed form of a right isosceles triangle."""
    rng = np.random.default_rng(seed)
    vertices = rng.normal(size=(4000, 3)) * 10.0 ** rng.integers(-3, 4, size=(4000, 1))
    faces = rng.integers(0, 4000, size=(30000, 3))
    np.testing.assert_array_equal(ops._blocked_corner_angles(vertices, faces),
                                  ops.corner_angles(vertices, faces).reshape(-1))
    tri = ops._blocked_corner_angles(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    np.testing.assert_allclose(tri, [np.pi / 2, np.pi / 4, np.pi / 4], rtol=1e-15)


def _soup(rng, t: int) -> Mesh:
    """A random triangle soup with what crease_normals must get right: shared and repeated
    positions (rounded coordinates weld), a fan hub of hundreds of faces, repeated indices
    (zero area), faces listed twice and faces wound against their neighbours."""
    n = int(rng.integers(4, 300))
    vertices = rng.normal(size=(n, 3))
    if t % 3 == 0:
        vertices = np.round(vertices, 1)
    faces = rng.integers(0, n, size=(int(rng.integers(1, 900)), 3))
    if t % 4 == 0:
        faces[:, 0] = 0  # one hub: its edges take the sorting path of a fan
    if t % 5 == 0:
        faces = np.concatenate([faces, faces[:40], faces[:30, ::-1]])
    return Mesh(vertices, faces, np.zeros_like(vertices))


@pytest.mark.parametrize("seed", range(4))
def test_compiled_crease_normals_are_the_numpy_formulations_bit_for_bit(seed):
    """ops.crease_normals (compiled passes, edges grouped by a counting sort) against
    _crease_normals_numpy (argsort of edge keys, np.unique's counts, einsum, bincount): the same
    vertices, faces and normal bits on random soups at crease angles from 10 to 180 degrees,
    and on an open grid tube (smooth around, boundary edges at its ends)."""
    rng = np.random.default_rng(seed)
    meshes = [_soup(rng, t) for t in range(12)]
    theta = np.linspace(0.0, 2 * np.pi, 33)[:-1]
    ring = np.stack([np.cos(theta), np.sin(theta)], -1)
    x = np.linspace(0.0, 3.0, 20)
    tube = np.concatenate([np.column_stack([np.full(32, xi), ring]) for xi in x])
    i, k = np.meshgrid(np.arange(19), np.arange(32), indexing="ij")
    a, b = i * 32 + k, i * 32 + (k + 1) % 32
    faces = np.concatenate([np.stack([a, a + 32, b], -1).reshape(-1, 3),
                            np.stack([b, a + 32, b + 32], -1).reshape(-1, 3)])
    meshes.append(Mesh(tube, faces, np.zeros_like(tube)))
    for mesh in meshes:
        for angle in (10.0, 30.0, 89.0, 180.0):
            ours, ref = ops.crease_normals(mesh, angle), ops._crease_normals_numpy(mesh, angle)
            np.testing.assert_array_equal(ours.vertices, ref.vertices)
            np.testing.assert_array_equal(ours.faces, ref.faces)
            np.testing.assert_array_equal(ours.normals.view(np.int64), ref.normals.view(np.int64))


@pytest.mark.parametrize("spread", [10, 10**5, 10**15])
def test_cell_order_is_lexsorts(spread):
    """close_groups' packed-key sort against np.lexsort, ties (equal cells) included; keys too
    wide to pack take lexsort itself."""
    rng = np.random.default_rng(spread)
    keys = rng.integers(-spread, spread, size=(20000, 3))
    keys[1::7] = keys[: len(keys[1::7])]  # repeated cells
    np.testing.assert_array_equal(ops._cell_order(keys),
                                  np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0])))


def _kdtree_weld_with_normals(vertices, tol, normals, min_cos):
    """ops.weld's normals path as it was: cKDTree's pairs, scipy's connected components."""
    pairs = cKDTree(vertices).query_pairs(tol, output_type="ndarray")
    a, b = normals[pairs[:, 0]], normals[pairs[:, 1]]
    free = ~(a.any(axis=1) & b.any(axis=1))
    pairs = pairs[free | (np.einsum("ij,ij->i", a, b) >= min_cos)]
    return _groups(pairs, len(vertices))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.0, 1e-9, 3e-4, 0.05, 0.8])
def test_close_pairs_are_the_kdtrees(seed, tol):
    rng = np.random.default_rng(10 + seed)
    base = rng.random((1500, 3)) * 10 - 5
    if seed % 2:
        base = np.round(base * 4) / 4  # shared coordinates, points on cell faces
    copies = base[rng.integers(0, len(base), 800)] + rng.normal(size=(800, 3)) * 1e-4
    vertices = rng.permutation(np.concatenate([base, copies, copies[:100]]))
    got = ops.close_pairs(vertices, tol)
    want = cKDTree(vertices).query_pairs(tol, output_type="ndarray")
    assert (got[:, 0] < got[:, 1]).all()
    assert set(map(tuple, got.tolist())) == set(map(tuple, want.tolist()))
    assert len(got) == len(want)  # no pair twice


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("min_cos", [-1.0, 0.0, np.cos(np.radians(30.0))])
def test_weld_with_normals_equals_the_kdtree_graphs(seed, min_cos):
    """The normals path (teapot seams and creases) without scipy: the same groups, numbered
    the same way, as cKDTree pairs filtered by the normals and scipy's components."""
    rng = np.random.default_rng(seed)
    base = rng.random((1200, 3)) * 4
    normals = ops.normalize(rng.normal(size=(1200, 3)))
    pick = rng.integers(0, len(base), 1600)
    vertices = np.concatenate([base, base[pick] + rng.normal(size=(1600, 3)) * 1e-9])
    bent = ops.normalize(normals[pick] + rng.normal(size=(1600, 3)) * rng.choice([0.05, 2.0], 1600)[:, None])
    normals = np.concatenate([normals, bent])
    normals[rng.random(len(normals)) < 0.05] = 0.0  # no normal: joins any neighbour
    order = rng.permutation(len(vertices))
    vertices, normals = vertices[order], normals[order]
    index, first = ops.weld(vertices, 1e-7, normals, min_cos)
    ref_index, ref_first = _kdtree_weld_with_normals(vertices, 1e-7, normals, min_cos)
    np.testing.assert_array_equal(index, ref_index)
    np.testing.assert_array_equal(first, ref_first)


def test_components_of_a_path_and_isolated_points():
    pairs = np.array([[3, 4], [1, 2], [2, 3], [6, 7]])
    label = ops.components(9, pairs)
    assert label[1] == label[2] == label[3] == label[4]
    assert label[6] == label[7] and len({label[0], label[1], label[5], label[6], label[8]}) == 5


def test_column_bounds_are_numpys_reductions_down_the_rows():
    """ops.column_bounds (one reduction per column) against a.min(axis=0) / a.max(axis=0):
    the same numbers for floats of every sign and scale and for int64 keys, NaN kept."""
    from scenec.geometry.ops import column_bounds

    rng = np.random.default_rng(5)
    floats = rng.normal(size=(100_003, 3)) * 10.0 ** rng.integers(-8, 8, size=(100_003, 1))
    ints = rng.integers(-(2**40), 2**40, size=(70_001, 3))
    for a in (floats, ints, floats[:1]):
        low, high = column_bounds(a)
        np.testing.assert_array_equal(low, a.min(axis=0))
        np.testing.assert_array_equal(high, a.max(axis=0))
    floats[77, 1] = np.nan
    low, high = column_bounds(floats)
    assert np.isnan(low[1]) and np.isnan(high[1]) and np.isfinite(low[[0, 2]]).all()
