"""Clearance (place/clearance.py): S is lifted out of the terrain by the smallest move, so a dip
is cleared where it is and the surface elsewhere stays where the contact fit put it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.geometry.mesh import Mesh
from scenec.place.clearance import lift_out_of_terrain
from scenec.raycast import Raycaster
from scenec.spline.knots import clamped_uniform_knots


def _floor_mesh() -> Mesh:
    """The plane y = 0 over [-1, 11] x [-1, 3] (two triangles), solid below."""
    v = np.array([[-1, 0, -1], [11, 0, -1], [11, 0, 3], [-1, 0, 3]], float)
    return Mesh(v, np.array([[0, 2, 1], [0, 3, 2]]), np.tile([0.0, 1.0, 0.0], (4, 1)))


def _surface(ctrl, knots_u, knots_v, p):
    """S(u, v) with scipy, independent of scenec's basis code."""
    return NdBSpline((knots_u, knots_v), ctrl, p)


def test_a_dip_is_cleared_where_it_is_and_nothing_else_moves():
    """A flat 24 x 4 cubic net on the floor with one control point pushed 0.1 into it: after the
    lift no sample of S is inside by more than the tolerance, and S is unchanged (exactly) past
    the reach of the control points the dip touches; the dip is not overfilled either."""
    nu, nv, p = 24, 4, 3
    knots_u, knots_v = clamped_uniform_knots(nu, p), clamped_uniform_knots(nv, p)
    gu, gv = np.linspace(0, 10, nu), np.linspace(0, 2, nv)
    ctrl = np.stack(np.meshgrid(gu, np.zeros(1), gv, indexing="ij"), axis=-1)[:, 0]  # (nu, nv, 3)
    ctrl[12, 1:3, 1] = -0.1
    outward = np.tile([0.0, 1.0, 0.0], (nu, nv, 1))
    tolerance = 0.002
    lifted, raised, penetration = lift_out_of_terrain(ctrl, knots_u, knots_v, p, p, outward,
                                                      Raycaster([_floor_mesh()]), tolerance)
    u = np.linspace(0, 1, 801)
    uv = np.stack(np.meshgrid(u, np.linspace(0, 1, 41), indexing="ij"), axis=-1).reshape(-1, 2)
    y = _surface(lifted, knots_u, knots_v, p)(uv)[:, 1]
    assert y.min() >= -tolerance and penetration <= tolerance
    assert y.max() <= 2 * tolerance  # cleared, not filled up into a bump
    # only the control points whose supports meet the dip (that of N_12: i = 12 - p .. 12 + p) move
    moved = np.abs(lifted - ctrl).max(axis=(1, 2)) > 0
    assert not moved[:12 - p].any() and not moved[12 + p + 1:].any()
    assert 0 < raised <= (2 * p + 1) * nv


def test_lifting_over_a_ridge_stays_local():
    """A flat net lying on a floor with a ridge 0.05 high and 0.3 wide across it (a stair nose in
    miniature): S rises over the ridge, and two knot spans (0.54) past its edges it lies within a
    tenth of the tolerance of the floor. (A least-squares fit of the dips lifted 0.005 there.)"""
    import trimesh

    ridge = trimesh.creation.box(extents=[0.3, 0.05, 4.0])
    ridge.apply_translation([5.0, 0.025, 1.0])
    terrain = Raycaster([_floor_mesh(), Mesh(ridge.vertices, ridge.faces, ridge.vertex_normals)])
    nu, nv, p = 40, 4, 3
    knots_u, knots_v = clamped_uniform_knots(nu, p), clamped_uniform_knots(nv, p)
    ctrl = np.stack(np.meshgrid(np.linspace(0, 10, nu), np.zeros(1), np.linspace(0, 2, nv),
                                indexing="ij"), axis=-1)[:, 0]
    tolerance = 0.002
    lifted, _, penetration = lift_out_of_terrain(ctrl, knots_u, knots_v, p, p,
                                                 np.tile([0.0, 1.0, 0.0], (nu, nv, 1)), terrain, tolerance)
    u = np.linspace(0, 1, 2001)
    line = _surface(lifted, knots_u, knots_v, p)(np.stack([u, np.full_like(u, 0.5)], axis=1))
    assert penetration <= tolerance
    over = np.abs(line[:, 0] - 5.0) <= 0.15
    assert line[over, 1].min() >= 0.05 - tolerance  # on top of the ridge
    far = np.abs(line[:, 0] - 5.0) > 0.15 + 2 * 10 / (nu - p)
    assert np.abs(line[far, 1]).max() <= 0.1 * tolerance


def test_sampling_matrix_is_the_surface_and_shared_by_knot_values():
    """clearance._sampling: B @ net is S on the sample grid (scipy's NdBSpline), the gram is
    B^T B, its CSC copy holds B's entries, and equal knots (copies) get the same cached
    matrices."""
    from scenec.place import clearance

    ku, kv = clamped_uniform_knots(9, 3), clamped_uniform_knots(4, 2)
    net = np.random.default_rng(8).normal(size=(9, 4, 3))
    samples = clearance._sampling(ku.tobytes(), kv.tobytes(), 3, 2, 30, 11)
    B = samples.B
    u, v = np.meshgrid(np.linspace(0, 1, 30), np.linspace(0, 1, 11), indexing="ij")
    expected = NdBSpline((ku, kv), net, (3, 2))(np.stack([u.ravel(), v.ravel()], axis=1))
    np.testing.assert_allclose(B @ net.reshape(-1, 3), expected, atol=1e-12)
    assert np.array_equal(samples.at(net), B @ net.reshape(-1, 3))  # scipy's sums, bit for bit
    assert np.array_equal(samples.at(net[:, ::-1]), B @ net[:, ::-1].reshape(-1, 3))  # a view
    np.testing.assert_allclose(samples.gram.toarray(), (B.T @ B).toarray(), rtol=0, atol=0)
    assert np.array_equal(samples.by_column.toarray(), B.toarray())
    assert samples.by_column.nnz == B.nnz
    again = clearance._sampling(ku.copy().tobytes(), kv.copy().tobytes(), 3, 2, 30, 11)
    assert again is samples and again.gram is samples.gram


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kron_csr_is_scipys_kron(seed):
    """clearance.kron_csr against scipy's kron(format="csr"): the same index and data arrays
    (dtypes too) and canonical format, with empty rows and a zero product kept as scipy keeps
    it (1e-200 squared underflows)."""
    from scipy.sparse import csr_matrix, kron

    from scenec.place.clearance import kron_csr

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(13, 7)) * (rng.uniform(size=(13, 7)) < 0.4)
    Bd = rng.normal(size=(5, 9)) * (rng.uniform(size=(5, 9)) < 0.5)
    A[2, 3], Bd[1, 4] = 1e-200, 1e-200
    A, Bd = csr_matrix(A), csr_matrix(Bd)
    ours, theirs = kron_csr(A, Bd), kron(A, Bd, format="csr")
    assert ours.shape == theirs.shape and ours.has_canonical_format and theirs.has_canonical_format
    for name in ("indptr", "indices", "data"):
        a, b = getattr(ours, name), getattr(theirs, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert 0.0 in theirs.data  # the underflowed product is there in both


def _block_under_one_edge(height: float = 0.05) -> Raycaster:
    """The floor with a box `height` high under the far edge (z 1.6 .. 2.4) of a strip x 4.7 ..
    5.3: a stair nose that one side of a tube crosses."""
    import trimesh

    block = trimesh.creation.box(extents=[0.6, height, 0.8])
    block.apply_translation([5.0, height / 2, 2.0])
    return Raycaster([_floor_mesh(), Mesh(block.vertices, block.faces, block.vertex_normals)])


def _row_bend(ctrl: np.ndarray) -> float:
    """The largest distance of a control point from the line through its row's ends."""
    chord = ctrl[:, -1] - ctrl[:, 0]
    chord /= np.linalg.norm(chord, axis=1, keepdims=True)
    offset = ctrl - ctrl[:, :1]
    off = offset - np.einsum("ijd,id->ij", offset, chord)[:, :, None] * chord[:, None]
    return float(np.linalg.norm(off, axis=2).max())


def test_a_straight_row_lifts_and_tilts_as_a_whole():
    """A flat 40 x 4 net on the floor, a box 0.05 high under its far edge only. Each control
    point on its own (the springs' rows are not marked straight), the far edge alone rises and
    the rows across bend over the box's side; marked straight, every row stays a line (a lift
    and a tilt), the surface clears the box (scipy's NdBSpline on the lifted net), and the near
    edge stays on the floor, within the tolerance."""
    nu, nv, p = 40, 4, 3
    knots_u, knots_v = clamped_uniform_knots(nu, p), clamped_uniform_knots(nv, p)
    ctrl = np.stack(np.meshgrid(np.linspace(0, 10, nu), np.zeros(1), np.linspace(0, 2, nv),
                                indexing="ij"), axis=-1)[:, 0]
    outward, tolerance = np.tile([0.0, 1.0, 0.0], (nu, nv, 1)), 0.002
    terrain = _block_under_one_edge()
    free, _, _ = lift_out_of_terrain(ctrl, knots_u, knots_v, p, p, outward, terrain, tolerance)
    assert _row_bend(free) > 0.01  # the far edge bent up alone
    lines, _, penetration = lift_out_of_terrain(ctrl, knots_u, knots_v, p, p, outward, terrain,
                                                tolerance, straight=np.ones(nu, dtype=bool))
    assert _row_bend(lines) < 1e-9 and penetration <= tolerance
    uv = np.stack(np.meshgrid(np.linspace(0, 1, 401), np.linspace(0, 1, 21), indexing="ij"),
                  axis=-1).reshape(-1, 2)
    points = _surface(lines, knots_u, knots_v, p)(uv)
    on_block = (np.abs(points[:, 0] - 5.0) < 0.28) & (points[:, 2] > 1.62)
    assert points[on_block, 1].min() >= 0.05 - tolerance  # over the box
    assert points[:, 1].min() >= -tolerance  # nothing under the floor: the near edge stays on it


def test_clearance_chases_no_sample_deeper_than_its_reach():
    """A strip a hair (0.05) under the floor whose outward directions lie nearly in it (0.3
    degrees up): the probes read it 9.5 units deep along them. Without a reach two rounds of the
    clearance move its control points 19 units sideways; with a reach of 0.5 (the stage's is the
    model's height plus the strip's width) no sample is that deep, and nothing moves."""
    nu, nv = 8, 4
    gx, gz = np.meshgrid(np.linspace(1, 3, nu), np.linspace(0.8, 1.2, nv), indexing="ij")
    ctrl = np.stack([gx, np.full_like(gx, -0.05), gz], axis=2)
    up = np.radians(0.3)
    outward = np.broadcast_to([np.cos(up), np.sin(up), 0.0], ctrl.shape).copy()
    knots = clamped_uniform_knots(nu, 3), clamped_uniform_knots(nv, 3)
    moved = {}
    for reach in (np.inf, 0.5):
        lifted, _, _ = lift_out_of_terrain(ctrl, *knots, 3, 3, outward, Raycaster([_floor_mesh()]),
                                           0.004, max_rounds=2, reach=reach)
        moved[reach] = np.linalg.norm(lifted - ctrl, axis=2).max()
    assert moved[np.inf] > 5.0 and moved[0.5] == 0.0


def test_clearance_lifts_a_dip_within_its_reach_and_leaves_a_deeper_one():
    """A strip 0.3 inside a box under its top, outward straight up: with a reach of 0.35 it is
    lifted clear, moving no control point farther than the reach; with 0.25 the dip is deeper
    than any the clearance chases, and nothing moves (the emitted skin's checks report it)."""
    import trimesh

    block = trimesh.creation.box(extents=[2.0, 0.5, 2.0])
    block.apply_translation([2.0, 0.25, 1.0])
    box = Raycaster([Mesh(block.vertices, block.faces, block.vertex_normals)])
    nu, nv = 8, 4
    gx, gz = np.meshgrid(np.linspace(1.4, 2.6, nu), np.linspace(0.8, 1.2, nv), indexing="ij")
    ctrl = np.stack([gx, np.full_like(gx, 0.2), gz], axis=2)
    outward = np.broadcast_to([0.0, 1.0, 0.0], ctrl.shape).copy()
    knots = clamped_uniform_knots(nu, 3), clamped_uniform_knots(nv, 3)
    lifted, _, penetration = lift_out_of_terrain(ctrl, *knots, 3, 3, outward, box, 0.004, reach=0.35)
    assert penetration <= 0.004 and np.linalg.norm(lifted - ctrl, axis=2).max() <= 0.35 + 1e-9
    lifted, _, _ = lift_out_of_terrain(ctrl, *knots, 3, 3, outward, box, 0.004, reach=0.25)
    np.testing.assert_array_equal(lifted, ctrl)
