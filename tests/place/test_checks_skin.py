"""checks.skin_contact (compiled, in blocks of faces) against a plain numpy reference: every
sample probed in one pass, as the figures are defined in the module's docstring."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import scenec.place.checks as checks
from scenec.geometry.mesh import Mesh
from scenec.lang.resolve import load_scene
from scenec.place.stage import run_placements
from scenec.place.surface import crease_intervals
from scenec.raycast import Raycaster

ROOT = Path(__file__).resolve().parents[2]


def reference(mesh, uvw, grid_u, grid_normals, raycaster, height, near_crease):
    """(figures, u-range of the deepest samples) from all samples at once."""
    corners = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    inner = np.einsum("sk,fkd->fsd", checks._INNER, corners).reshape(-1, 3)
    points = np.concatenate([mesh.vertices, inner])
    suvw = np.concatenate([uvw, np.einsum("sk,fkd->fsd", checks._INNER, uvw[mesh.faces]).reshape(-1, 3)])
    u = suvw[:, 0]
    out = np.stack([np.interp(u, grid_u, grid_normals[:, k]) for k in range(3)], axis=1)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    bound = raycaster.offset_bounds(points, out)
    depth = np.where(np.isfinite(bound), bound, -np.inf)
    inside = depth > checks._INSIDE * height
    area_inside = float((np.repeat(area / 4, 4) * inside[len(mesh.vertices):]).sum() / area.sum())
    bottom = (suvw[:, 2] <= checks._BOTTOM) & ~inside
    # touch: the bottom's least gap anywhere (creases included), 0 where it is inside
    near = -depth[bottom][-depth[bottom] <= checks._SUPPORT * height]
    touch = (0.0 if (inside & (suvw[:, 2] <= checks._BOTTOM)).any()
             else float(max(near.min(), 0.0)) if near.size else None)
    for u0, u1 in near_crease:
        bottom &= ~((u >= u0) & (u <= u1))
    gap = -depth[bottom]
    rest = gap[gap <= checks._SUPPORT * height]
    figures = {"penetration": float(max(0.0, depth.max())), "area_inside": area_inside,
               "rest_median": float(np.median(rest)) if rest.size else None,
               "rest_p95": float(np.percentile(rest, 95)) if rest.size else None,
               "bottom_samples": int(bottom.sum()),
               "bottom_unsupported": int((gap > checks._SUPPORT * height).sum()), "touch": touch}
    deep = depth > checks.PENETRATION * height
    return figures, (u[deep].min(), u[deep].max()) if deep.any() else None


@pytest.fixture(scope="module")
def placed_snake():
    scene = load_scene(ROOT / "scenes" / "snake_stairs.place")
    (placed,), _ = run_placements(scene)
    caster = Raycaster([s.mesh for s in scene.solids])
    return scene, placed, caster


@pytest.mark.parametrize("lift", [0.0, -0.3, 0.25])  # as placed, sunk into the stairs, floating
def test_blocks_give_the_reference_figures(placed_snake, lift, monkeypatch):
    scene, placed, caster = placed_snake
    height = placed.report["height"]
    mesh = placed.mesh
    moved = Mesh(mesh.vertices + [0.0, lift * height, 0.0], mesh.faces, mesh.normals)
    grid = placed.contact
    creases = crease_intervals(grid.points, grid.u, height) if lift <= 0 else np.zeros((0, 2))
    monkeypatch.setattr(checks, "_FACE_BLOCK", 997)  # many blocks, one ragged
    camera = scene.sketch_camera(placed.placement.path)
    figures, findings = checks.skin_contact(moved, placed.uvw, grid.u, grid.normals, caster, camera,
                                            height, near_crease=creases)
    expected, deep_range = reference(moved, placed.uvw, grid.u, grid.normals, caster, height, creases)
    assert figures.keys() == expected.keys()
    for key, value in expected.items():
        if value is None or isinstance(value, int):
            assert figures[key] == value, key
        else:
            assert figures[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    monkeypatch.setattr(checks, "_CULL", False)  # every face's samples probed: the same figures
    every, every_findings = checks.skin_contact(moved, placed.uvw, grid.u, grid.normals, caster,
                                                camera, height, near_crease=creases)
    assert every == figures
    assert [f.text() for f in every_findings] == [f.text() for f in findings]
    cuts = [f for f in findings if "cuts" in f.message]
    floats = [f for f in findings if "floats" in f.message]
    if lift < 0:
        assert cuts and (cuts[0].u0, cuts[0].u1) == pytest.approx(deep_range)
        assert cuts[0].pixel is not None
    if lift > 0:
        assert floats and not cuts, figures
    if lift == 0:
        assert not cuts


@pytest.mark.parametrize("n", [1, 5, 20_000])
def test_compiled_cross_section_distortion_is_the_numpy_formulations(n):
    """checks._distortion (one compiled pass per vertex) against the numpy formulation it
    replaced, bit for bit: random J A at scales 1e-2..1e1, zero columns (normalize's +y
    fallback), tiny ones and a NaN row (np.maximum's NaN)."""
    from scenec.place import checks

    rng = np.random.default_rng(n)
    total = rng.normal(size=(n, 3, 3)) * 10.0 ** rng.integers(-2, 2, size=(n, 1, 1))
    total[: n // 7 + 1, :, 1] = 0.0
    total[n // 7 : n // 5, :, 0] *= 1e-302
    total[-1, 2, 2] = np.nan
    ours = checks._distortion(total, 0.7, 1.3)
    np.testing.assert_array_equal(ours.view(np.int64),
                                  checks._distortion_numpy(total, 0.7, 1.3).view(np.int64))


def test_a_model_over_creases_only_must_still_touch(placed_snake):
    """Where no part of the bottom lies flat on terrain (every u near a crease or bridged), the
    rest figures are empty, and a model lifted off the stairs is caught by `touch` instead."""
    scene, placed, caster = placed_snake
    height = placed.report["height"]
    grid = placed.contact
    camera = scene.sketch_camera(placed.placement.path)
    everywhere = np.array([[0.0, 1.0]])
    for lift, floats in ((0.0, False), (0.2, True)):
        moved = Mesh(placed.mesh.vertices + [0.0, lift * height, 0.0], placed.mesh.faces,
                     placed.mesh.normals)
        figures, findings = checks.skin_contact(moved, placed.uvw, grid.u, grid.normals, caster,
                                                camera, height, near_crease=everywhere)
        assert figures["rest_median"] is None
        assert (figures["touch"] > 0.1 * height) == floats, figures["touch"]
        assert any("touches the terrain nowhere" in f.message for f in findings) == floats


def _sheet(n: int, y: float):
    """A flat n x n grid of triangles over [-2, 2]^2 at height y, every vertex at w = 0.5
    (no bottom skin): its figures come from the faces' inside samples alone."""
    x = np.linspace(-2.0, 2.0, n + 1)
    xx, zz = np.meshgrid(x, x, indexing="ij")
    vertices = np.stack([xx.ravel(), np.full(xx.size, y), zz.ravel()], axis=1)
    i, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a, b = (i * (n + 1) + k).ravel(), (i * (n + 1) + k + 1).ravel()
    c, d = a + n + 1, b + n + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)])
    uvw = np.stack([(vertices[:, 0] + 2) / 4, (vertices[:, 2] + 2) / 4,
                    np.full(len(vertices), 0.5)], axis=1)
    return Mesh(vertices, faces, np.tile([0.0, 1.0, 0.0], (len(vertices), 1))), uvw


def test_a_post_through_a_face_between_its_corners_is_found(monkeypatch):
    """The cut a face's inside samples exist for: a thin post of the terrain pokes through
    the middle of one long triangle, whose corners are all outside it. Most faces are far from
    the terrain and go unprobed, yet the cut is found, with the figures of probing every face."""
    import trimesh

    from scenec.camera import Camera

    post = trimesh.creation.box(extents=[0.06, 0.6, 0.06])
    post.apply_translation([-5 / 3, 0.3, -5 / 3])  # at the centroid of the sheet's face 64
    floor = trimesh.Trimesh([[-5, 0, -5], [5, 0, -5], [5, 0, 5], [-5, 0, 5]], [[0, 2, 1], [0, 3, 2]])
    caster = Raycaster([Mesh(m.vertices, m.faces, np.zeros_like(m.vertices)) for m in (floor, post)])
    mesh, uvw = _sheet(8, 0.5)
    camera = Camera((0.0, 4.0, -6.0), (0.0, 0.0, 0.0), 50.0, 320, 240)
    grid_u, grid_normals = np.array([0.0, 1.0]), np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    args = (mesh, uvw, grid_u, grid_normals, caster, camera, 1.0)
    figures, findings = checks.skin_contact(*args)
    depth = checks._block_depth(caster, mesh.vertices, np.tile([0.0, 1.0, 0.0], (len(uvw), 1)),
                                uvw[:, 2], 1.0)
    assert np.all(depth == -np.inf)  # no corner is in the terrain
    probed, _ = checks._probed_faces(mesh.vertices, uvw, mesh.faces.astype(np.int64), depth, caster)
    assert 0 < probed.sum() <= 8  # the faces around the post, not the sheet's 128
    assert probed[64]
    assert figures["penetration"] == pytest.approx(0.1, abs=1e-6)  # the post's top, 0.6 - 0.5
    assert figures["area_inside"] == pytest.approx(0.25 * 0.125 / 16.0)  # 1 of the face's 4 samples
    (cut,) = [f for f in findings if "cuts" in f.message]
    assert cut.u0 == cut.u1 == pytest.approx((-5 / 3 + 2) / 4)
    monkeypatch.setattr(checks, "_CULL", False)
    assert checks.skin_contact(*args)[0] == figures
    mesh_far, uvw_far = _sheet(8, 1.5)  # above the post: clear of the terrain, nothing probed
    figures_far, findings_far = checks.skin_contact(mesh_far, uvw_far, *args[2:])
    monkeypatch.setattr(checks, "_CULL", True)
    assert checks.skin_contact(mesh_far, uvw_far, *args[2:]) == (figures_far, findings_far)
    assert figures_far["penetration"] == 0.0 and not findings_far
