"""Normals by crease angle (issue 12): against closed forms, hand-computed cases and trimesh's own
smooth shading, for meshes from files, procedural shapes and `smooth flat`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenec.geometry import ops, shapes
from scenec.geometry.load import load_mesh
from scenec.geometry.mesh import Mesh

PARTS = Path(__file__).parents[2] / "scenes" / "parts"


def _mesh(t: trimesh.Trimesh) -> Mesh:
    return Mesh(t.vertices, t.faces, np.zeros_like(t.vertices))


def _corner_face_normals(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(normal at each face corner (m, 3, 3), that face's own normal (m, 3))."""
    return mesh.normals[mesh.faces], ops.face_normals(mesh.vertices, mesh.faces)


def test_shared_corner_cube_comes_out_flat():
    box = trimesh.creation.box()  # 8 shared corners, 12 triangles
    out = ops.crease_normals(_mesh(box), 30.0)
    corner, face = _corner_face_normals(out)
    assert len(out.vertices) == 24  # 6 sides x 4 corners
    np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)
    # the positions and the triangles are the cube's: same faces by position, same winding
    np.testing.assert_allclose(out.vertices[out.faces], box.vertices[box.faces])


def test_cylinder_sides_smooth_and_radial_caps_flat():
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=32)  # axis z
    out = ops.crease_normals(_mesh(cyl), 30.0)
    side = np.abs(out.normals[:, 2]) < 0.5
    radial = out.vertices[side] * [1, 1, 0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    np.testing.assert_allclose(out.normals[side], radial, atol=1e-12)  # symmetric fan: exact
    np.testing.assert_allclose(np.abs(out.normals[~side][:, 2]), 1.0, atol=1e-12)
    assert len(out.vertices) == 32 * 2 + 2 * 33  # side rings, then each cap's rim and centre


@pytest.mark.parametrize("make", [
    lambda: trimesh.creation.box(),
    lambda: trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24),
    lambda: trimesh.creation.icosphere(2),
    lambda: trimesh.creation.cone(radius=1.0, height=1.0, sections=16),
    lambda: trimesh.load(PARTS / "stairs.obj", force="mesh").process(),
])
def test_vertex_count_matches_trimesh_smooth_shade(make):
    """Where every crease closes into loops, Blender's per-vertex fans and trimesh's smooth
    patches are the same split; trimesh's count is the independent reference."""
    t = make()
    t.merge_vertices()
    reference = trimesh.graph.smooth_shade(t, angle=np.radians(30.0), facet_minarea=None)
    out = ops.crease_normals(_mesh(t), 30.0)
    assert len(out.vertices) == len(reference.vertices)


def test_two_triangle_tent_splits_only_past_the_threshold():
    """A symmetric tent: two triangles on a ridge whose normals are `fold` degrees apart."""
    def tent(fold: float) -> Mesh:
        half = np.radians(fold) / 2
        # ridge along x at the origin; the two flanks go down at +-z, tilted by half the fold
        y, z = -np.sin(half), np.cos(half)
        v = np.array([[0, 0, 0], [1, 0, 0], [0.5, y, z], [0.5, y, -z]], dtype=float)
        return Mesh(v, np.array([[0, 2, 1], [0, 1, 3]]), np.zeros_like(v))

    smooth = ops.crease_normals(tent(20.0), 30.0)
    assert len(smooth.vertices) == 4
    ridge = smooth.vertices[:, 1] == 0  # both ends of the shared edge
    np.testing.assert_allclose(smooth.normals[ridge], [[0, 1, 0], [0, 1, 0]], atol=1e-12)
    split = ops.crease_normals(tent(40.0), 30.0)
    assert len(split.vertices) == 6
    corner, face = _corner_face_normals(split)
    np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)
    # 180: everything smooth; the shared ridge normal is the bisector, straight up
    wide = ops.crease_normals(tent(120.0), 180.0)
    np.testing.assert_allclose(wide.normals[wide.vertices[:, 1] == 0], [[0, 1, 0]] * 2, atol=1e-12)


def test_faces_wound_against_each_other_do_not_share_a_normal():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, -1]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 3, 1]])  # flat, but the second is wound the other way
    out = ops.crease_normals(Mesh(v, faces, np.zeros_like(v)), 30.0)
    assert len(out.vertices) == 6


def test_flat_mesh_gives_every_face_its_normal():
    sphere = shapes.SHAPES["sphere"]
    params = {k: p.default for k, p in sphere.params.items()}
    flat = sphere.make(params, smooth=0.0)
    corner, face = _corner_face_normals(flat)
    assert len(flat.vertices) == 3 * len(flat.faces)
    np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)


def test_obj_cube_with_shared_corners_loads_flat():
    mesh = load_mesh(PARTS / "cube.obj")
    reference = trimesh.load(PARTS / "cube.obj", process=False)
    assert len(reference.vertices) == 8  # the file shares its corners
    corner, face = _corner_face_normals(mesh)
    np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)
    # the face normals are the file's own (trimesh's), in the file's face order
    np.testing.assert_allclose(face, reference.face_normals, atol=1e-12)
    smooth = load_mesh(PARTS / "cube.obj", smooth=180.0)
    assert len(smooth.vertices) == 8
    np.testing.assert_allclose(np.abs(smooth.normals), 1 / np.sqrt(3), atol=1e-12)


def _jar(profile, smooth):
    spec = shapes.SHAPES["jar"]
    params = {k: p.default for k, p in spec.params.items()}
    params.update(profile=tuple(map(tuple, profile)), segments=32, closed=False)
    return spec.make(params, smooth)


def test_jar_profile_corner_is_a_crease():
    """A cylinder under a cone: the corner ring at (1, 1) turns by 45 degrees."""
    mesh = _jar([(1, 0), (1, 1), (0, 2)], 30.0)
    ring = np.isclose(mesh.vertices[:, 1], 1.0)
    radial = mesh.vertices[ring] * [1, 0, 1]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    below = mesh.normals[ring][np.abs(mesh.normals[ring][:, 1]) < 1e-12]
    above = mesh.normals[ring][mesh.normals[ring][:, 1] > 1e-12]
    assert len(below) == len(above) == 32  # two copies of the corner ring
    slant = 1 / np.sqrt(2)  # the cone's normal: radial and up at 45 degrees
    np.testing.assert_allclose(above[:, 1], slant, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(below, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(below[:, 1]), 0.0, atol=1e-12)
    # with a wider angle the corner is smooth: one ring, the normal half way
    smooth = _jar([(1, 0), (1, 1), (0, 2)], 60.0)
    ring = np.isclose(smooth.vertices[:, 1], 1.0)
    assert ring.sum() == 32
    np.testing.assert_allclose(smooth.normals[ring][:, 1], np.sin(np.radians(22.5)), atol=1e-12)


def test_jar_curved_profile_keeps_exact_normals():
    """A finely sampled half circle: no corner, and the normals are the sphere's (the averaged
    segment tangent of a uniformly sampled arc is the exact tangent)."""
    t = np.linspace(0.05, np.pi - 0.05, 40)
    mesh = _jar(np.stack([np.sin(t), -np.cos(t)], 1), 30.0)
    assert len(mesh.vertices) == 40 * 32
    exact = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    interior = np.abs(mesh.vertices[:, 1]) < np.cos(0.06)
    np.testing.assert_allclose(mesh.normals[interior], exact[interior], atol=1e-12)


def test_teapot_normals_are_the_patches_exact_normals():
    """Inside every patch, a vertex's normal is the patch's own, by central differences of the
    Bezier surface (not the faces' average, which was 27 degrees off at the lip)."""
    from scenec.geometry.teapot import _YUP_FROM_ZUP, bernstein3, load_patches, teapot

    n, h = 8, 1e-6
    mesh = teapot(1.0, n)
    control = load_patches() @ _YUP_FROM_ZUP.T
    t = np.arange(1, n) / n  # interior grid parameters
    u, v = (a.ravel() for a in np.meshgrid(t, t, indexing="ij"))

    def surface(uu, vv):
        return np.einsum("ni,nj,pijk->pnk", bernstein3(uu)[0], bernstein3(vv)[0], control)

    points = surface(u, v).reshape(-1, 3)
    su = (surface(u + h, v) - surface(u - h, v)).reshape(-1, 3) / (2 * h)
    sv = (surface(u, v + h) - surface(u, v - h)).reshape(-1, 3) / (2 * h)
    expected = -np.cross(su, sv)  # the patches' u x v points inward
    ok = np.linalg.norm(expected, axis=1) > 1e-9
    lo, hi = control.reshape(-1, 3).min(axis=0), control.reshape(-1, 3).max(axis=0)
    points = (points - [0.0, lo[1], 0.0]) / (hi[1] - lo[1])  # as teapot() scales
    from scipy.spatial import cKDTree

    distance, nearest = cKDTree(mesh.vertices).query(points[ok])
    assert distance.max() < 1e-9
    cosine = np.einsum("ij,ij->i", mesh.normals[nearest], ops.normalize(expected[ok]))
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).max() < 1e-3
    # and they agree with the winding: every face's corners lean its way
    corner = np.einsum("mkd,md->mk", mesh.normals[mesh.faces], ops.face_normals(mesh.vertices, mesh.faces))
    assert (corner > 0).mean() > 0.999
