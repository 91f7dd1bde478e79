"""Placements against closed forms: a top-down orthographic camera over a floor makes the FFD
affine, so a placed box must come out an exact box of the requested size; a perspective view of
a plane must leave the model's bottom exactly on the plane; and so on."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.compile import compile_scene
from scenec.lang.errors import SceneError
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve

TOP_DOWN = """
image  { width 200 height 100 }
camera { location <0, 10, 0>  look_at <0, 0, 0>  angle 60  sky <0, 0, 1>  orthographic }
light  { location <0, 20, 0> }
solid floor { plane { size 40 } }
model brick { box { corner1 <0, 0, -0.5>  corner2 <4, 1, 0.5> } }
path line { fractions <0.1, 0.5> <0.9, 0.5> }
"""

OBLIQUE = """
image  { width 160 height 120 }
camera { location <0, 4, -8>  look_at <0, 0, 0>  angle 50 }
light  { location <-5, 9, -5> }
solid floor { plane { size 40 } }
model worm { snake { length 2  radius 0.1 } }
path curve { fractions <0.2, 0.7> <0.45, 0.55> <0.7, 0.6> <0.85, 0.45> }
"""


def _scene(text: str, tmp_path):
    path = tmp_path / "t.place"
    tmp_path.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    statements = parse_text(text, str(path))
    return resolve(SceneFile(path, statements, (path,)))


def _compile(text: str, tmp_path, **kw):
    scene = _scene(text, tmp_path)
    return compile_scene(scene, tmp_path / "out", "t.place", **kw)


def test_top_down_box_is_an_exact_box(tmp_path):
    """Affine FFD: length along the path, width 2d across, height h, bottom on the floor."""
    result = _compile(TOP_DOWN + "place brick along line { width 0.75  height 0.5 }\n", tmp_path)
    placed = result.placed[0]
    v = placed.mesh.vertices
    low, high = v.min(axis=0), v.max(axis=0)
    # the image is 2 * 10 * tan(30 deg) = 11.547 wide; x runs from 0.1 to 0.9 of it
    world_width = 20 * np.tan(np.radians(30))
    assert low[0] == pytest.approx(-0.4 * world_width, abs=1e-9)
    assert high[0] - low[0] == pytest.approx(4.0, abs=1e-9)  # the model's own length
    assert high[2] - low[2] == pytest.approx(1.5, abs=1e-9)  # 2 d
    assert low[1] == pytest.approx(0.0, abs=1e-9) and high[1] == pytest.approx(0.5, abs=1e-9)
    box_normals = placed.mesh.normals
    assert np.allclose(np.abs(box_normals).max(axis=1), 1.0)  # still axis-aligned faces


def test_box_is_not_mirrored(tmp_path):
    """The model's +z side (its left, looking along +x) stays on its left along the path."""
    text = TOP_DOWN.replace("corner2 <4, 1, 0.5>", "corner2 <4, 1, 0.5> } } model wedge { "
                            "cone { base <0, 0, 0> base_radius 0.5 cap <4, 0, 0> cap_radius 0.1")
    text += "place wedge along line { width 0.5 height 0.5 }\n"
    result = _compile(text, tmp_path)
    mesh = result.placed[0].mesh
    faces = mesh.vertices[mesh.faces]
    cross = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    outward = np.einsum("ij,ij->i", cross, mesh.normals[mesh.faces].mean(axis=1))
    assert (outward > 0).mean() > 0.99  # winding and normals agree: no mirror


def test_perspective_bottom_rests_on_the_plane(tmp_path):
    result = _compile(OBLIQUE + "place worm along curve { }\n", tmp_path)
    placed = result.placed[0]
    bottom = placed.uvw[:, 2] < 1e-12
    assert bottom.any()
    assert np.abs(placed.mesh.vertices[bottom, 1]).max() < 1e-9
    assert placed.mesh.vertices[:, 1].min() > -1e-9
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    entry = report["placements"]["worm_along_curve"]
    assert entry["contact"]["largest_penetration"] < 1e-9
    assert entry["rays"] == 96 * 9 and entry["missed"] == 0
    assert entry["triangles_in"] == entry["triangles_out"] == len(placed.mesh.faces)
    assert set(entry["seconds"]) >= {"sketch", "contact", "surface", "volume", "deform"}


def test_normals_follow_the_deformed_surface(tmp_path):
    """n' ∝ J^-T n agrees with normals rebuilt from the deformed triangles."""
    from scenec.geometry.ops import smooth_normals

    result = _compile(OBLIQUE + "place worm along curve { }\n", tmp_path)
    mesh = result.placed[0].mesh
    rebuilt = smooth_normals(mesh.vertices, mesh.faces)
    cosine = np.einsum("ij,ij->i", rebuilt, mesh.normals)
    assert np.median(cosine) > 0.999 and np.percentile(cosine, 5) > 0.98


def test_ffd_export_matches_an_independent_evaluation(tmp_path):
    _compile(OBLIQUE + "place worm along curve { volume extrude }\n", tmp_path, export_ffd=True)
    data = np.load(tmp_path / "out" / "worm_along_curve.ffd.npz")
    assert data["lattice"].shape[3] == 3 and data["degrees"].shape == (3,)
    knots = (data["knots_u"], data["knots_v"], data["knots_w"])
    spline = NdBSpline(knots, data["lattice"], tuple(int(p) for p in data["degrees"]))
    assert np.allclose(spline(data["uvw"]), data["vertices"], atol=1e-10)
    assert data["faces"].shape[1] == 3 and data["normals"].shape == data["vertices"].shape


def test_missing_terrain_is_a_located_error_naming_u_ranges(tmp_path):
    text = TOP_DOWN.replace("plane { size 40 }", "box { corner1 <-6, -1, -3>  corner2 <0, 0, 3> }")
    with pytest.raises(SceneError) as info:
        _compile(text + "place brick along line { }\n", tmp_path)
    message = info.value.format()
    assert "t.place:8:1: error: path `line`:" in message and "hit nothing" in message
    assert "u 0.5" in message and "on_miss floor" in message
    result = _compile(text + "place brick along line { on_miss floor }\n", tmp_path)
    assert np.abs(result.placed[0].mesh.vertices[:, 1].min()) < 1e-9


def test_tight_bend_with_wide_offset_is_an_error(tmp_path):
    text = TOP_DOWN.replace("fractions <0.1, 0.5> <0.9, 0.5>",
                            "pixels <40, 50> <100, 20> <104, 50> <100, 80> <160, 50>")
    with pytest.raises(SceneError) as info:
        _compile(text + "place brick along line { width 20 px }\n", tmp_path)
    message = info.value.format()
    assert "folds over itself near u = 0.6" in message and "t.place:8:26:" in message
    assert "half-width of 20.0 px" in message


def test_stacking_on_a_solid_placement(tmp_path):
    text = TOP_DOWN + ("place brick along line { width 1  height 0.5  span 0 1  solid yes }\n"
                       "place brick along line { width 0.5  height 0.25 }\n")
    result = _compile(text, tmp_path)
    first, second = result.placed
    # the rays at the ends of the path graze the first brick's end faces; the contact surface
    # may be lifted there by up to the clearance (1% of the height, 0.0025)
    assert second.mesh.vertices[:, 1].min() == pytest.approx(0.5, abs=0.0025)
    assert second.mesh.vertices[:, 1].max() == pytest.approx(0.75, abs=0.0025)
    assert [p.name for p in result.files if p.suffix == ".inc"] == [
        "brick_along_line.inc", "brick_along_line_2.inc", "floor.inc"]


def test_compile_with_placements_is_byte_identical(tmp_path):
    text = OBLIQUE + "place worm along curve { }\n"
    a = _compile(text, tmp_path / "a")
    _compile(text, tmp_path / "b")
    for path in a.files:
        if path.suffix in (".pov", ".inc"):
            assert path.read_bytes() == (tmp_path / "b" / "out" / path.name).read_bytes()


def test_flat_terrain_only_translates_the_model(tmp_path):
    """Top-down over a floor, a straight path along +x, the model's own width, height and
    length: the FFD is a pure translation, to 1e-9."""
    from scenec.lang.resolve import load_scene  # noqa: F401

    result = _compile(TOP_DOWN + "place brick along line { }\n", tmp_path)
    placed = result.placed[0]
    model = _scene(TOP_DOWN + "place brick along line { }\n", tmp_path / "m").models[0].mesh
    shift = placed.mesh.vertices - model.vertices
    assert np.abs(shift - shift[0]).max() < 1e-9
    assert shift[0][1] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(placed.mesh.normals - model.normals).max() < 1e-9


@pytest.mark.parametrize("terrain", [
    "solid ramp { box { corner1 <-20, -1, -20>  corner2 <20, 0, 20> }  rotate <0, 0, 12> }",
    "solid ball { sphere { center <0, -40, 0>  radius 40  segments 720 } }",
])
def test_bottom_rests_on_analytic_terrain(tmp_path, terrain):
    """A tilted plane and a large sphere: the bottom vertices (w = 0) lie on the terrain's
    surface within 2e-3 of the model's height (trimesh's closest-point distance). The sphere's
    own facets sag 40 (1 - cos(pi / 720)) = 3.8e-4 = 1.3e-3 h from the round sphere, which is
    what a smooth contact surface through them follows."""
    import trimesh

    text = OBLIQUE.replace("solid floor { plane { size 40 } }", terrain) + (
        "model mat { rug { length 2  width 0.6  thickness 0.3 } }\n")
    result = _compile(text + "place mat along curve { }\n", tmp_path)
    placed = result.placed[0]
    solid = _scene(text, tmp_path / "t").solids[0].mesh
    bottom = placed.mesh.vertices[placed.uvw[:, 2] < 1e-12]
    _, distance, _ = trimesh.proximity.closest_point(trimesh.Trimesh(solid.vertices, solid.faces), bottom)
    height = np.ptp(_scene(text, tmp_path / "m").models[1].mesh.vertices[:, 1])
    assert len(bottom) > 20 and distance.max() < 2e-3 * height, distance.max()


def test_contact_layer_is_the_fitted_surface_through_the_hits(tmp_path):
    """F(u, v, 0) is S(u, v): the B-spline surface of the lattice's first layer, and on a plane
    that surface passes through every hit (the least-squares fit reproduces the plane)."""
    from scenec.spline.fit import surface_grid_params
    from scenec.spline.surface import surface_eval

    result = _compile(OBLIQUE + "place worm along curve { }\n", tmp_path)
    placed = result.placed[0]
    volume = placed.volume
    rng = np.random.default_rng(0)
    uv = rng.random((200, 2))
    on_layer = volume.evaluate(np.column_stack([uv, np.zeros(200)]))
    surface = surface_eval(volume.lattice[:, :, 0], volume.knots[0], volume.knots[1],
                           volume.degrees[0], volume.degrees[1], uv[:, 0], uv[:, 1])
    assert np.allclose(on_layer, surface, atol=1e-12)
    hits = placed.contact.points
    pu, pv = surface_grid_params(hits)
    uu, vv = np.meshgrid(pu, pv, indexing="ij")
    at_hits = volume.evaluate(np.column_stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)]))
    assert np.abs(at_hits[:, 1]).max() < 1e-9  # on the plane y = 0
    assert np.linalg.norm(at_hits - hits.reshape(-1, 3), axis=1).max() < 0.05


SIDE_STAIRS = """
image  { width 320 height 240 }
camera { location <1.5, 5.5, -4.6>  look_at <1.5, 0.6, 0>  angle 55 }
light  { location <-10, 14, -8> }
solid floor { plane { size 60 } }
solid stairs { stairs { steps 4  width 2.4  depth 1.0  rise 0.4 } }
model tube { snake { length 6  radius 0.1 } }
path up { fractions <0.0438, 0.5735> <0.1646, 0.5735> <0.3601, 0.5255> <0.5000, 0.4733>
                    <0.6529, 0.4163> <0.8366, 0.3537> }
"""


@pytest.mark.parametrize("volume", ["extrude", "offset"])
def test_contact_surface_follows_treads_without_ringing(tmp_path, volume):
    """Paper §6's sharp features, issue 9: stairs seen from the side, so the camera's hit depth
    jumps at every riser. Over each tread, away from its nose and the riser behind it by the
    model's height, the contact surface F(u, 1/2, 0) neither rings above the tread by more than 1%
    of the height nor dips below it by more than the clearance (1%). The tread heights are the
    staircase's own (rise 0.4 per step of depth 1), not the pipeline's."""
    result = _compile(SIDE_STAIRS + f"place tube along up {{ width 0.1  height 0.2  volume {volume} }}\n",
                      tmp_path)
    placed = result.placed[0]
    u = np.linspace(*placed.span, 2000)
    bottom = placed.volume.evaluate(np.stack([u, np.full_like(u, 0.5), np.zeros_like(u)], axis=1))
    x, y = bottom[:, 0], bottom[:, 1]
    h = 0.2
    step = np.floor(x)  # tread k spans x in [k, k + 1] at height 0.4 (k + 1); the floor is x < 0
    margin = 1.5 * h  # the surface rounds the nose (a C2 spline cannot turn 90 degrees) this far
    # `volume offset` also fills the foot of the next riser to a concave radius of at least h
    # (Eq. 6: a tighter bend folds the volume), and its control polygon reaches further than the arc
    before_riser = 2.0 * h if volume == "offset" else margin
    inside = (x - step > margin) & (step + 1 - x > before_riser) & (step >= 0) & (step <= 3)
    tread = 0.4 * (step + 1)
    assert inside.sum() > 30
    offset = y[inside] - tread[inside]
    assert offset.max() <= 0.01 * h + 1e-9, (offset.max(), x[inside][np.argmax(offset)])
    assert offset.min() >= -0.01 * h - 1e-9, offset.min()
