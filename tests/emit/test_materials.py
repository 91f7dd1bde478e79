"""Per-face materials (issue 12): read from OBJ/MTL and GLB through trimesh, carried through
refinement and deformation, written as mesh2 `texture_list` and drawn so by POV-Ray itself."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from trimesh.visual.material import PBRMaterial

from scenec.emit import _text
from scenec.emit._text import int_rows_tagged_bytes
from scenec.emit.pov import EmitObject, mesh2_include, mesh2_include_bytes
from scenec.geometry import ops
from scenec.geometry.load import load_mesh
from scenec.geometry.mesh import Material, Mesh
from scenec.geometry.shapes import CAR_TYRES, SHAPES
from scenec.ir import Appearance
from scenec.place.deform import deform, model_to_uvw
from scenec.place.refine import refine
from scenec.spline.trivariate import Trivariate

PARTS = Path(__file__).parents[2] / "scenes" / "parts"


def _defaults(name: str, **params) -> dict:
    spec = SHAPES[name]
    values = {k: p.default for k, p in spec.params.items()}
    values.update(params)
    return values


@pytest.mark.parametrize("small", [0, 1 << 62])  # compiled layout / Python's `%`
def test_tagged_rows_match_python_formatting(monkeypatch, small):
    monkeypatch.setattr(_text, "SMALL", small)
    monkeypatch.setattr(_text, "SERVED_SMALL", small)
    faces = np.array([[0, 1, 2], [3, 40, 5], [60, 7, 8]])
    tags = np.array([-1, 0, 12])
    text = bytes(int_rows_tagged_bytes(faces, tags)).decode()
    assert text == "  <0,1,2>,\n  <3,40,5>,0,\n  <60,7,8>,12"
    rng = np.random.default_rng(3)
    faces, tags = rng.integers(0, 10**9, (500, 3)), rng.integers(-1, 300, 500)
    expected = ",\n".join(f"  <{a},{b},{c}>" + (f",{t}" if t >= 0 else "")
                          for (a, b, c), t in zip(faces.tolist(), tags.tolist(), strict=True))
    assert bytes(int_rows_tagged_bytes(faces, tags)).decode() == expected


def test_obj_mtl_materials_by_face():
    mesh = load_mesh(PARTS / "stairs.obj")
    names = {m.name: m for m in mesh.materials}
    assert set(names) == {"tread", "riser"}
    np.testing.assert_allclose(names["tread"].color, (0.72, 0.52, 0.3), atol=1 / 255)
    np.testing.assert_allclose(names["riser"].color, (0.92, 0.9, 0.85), atol=1 / 255)
    normal = ops.face_normals(mesh.vertices, mesh.faces)
    part = mesh.face_parts()
    tread = part == mesh.materials.index(names["tread"])
    riser = part == mesh.materials.index(names["riser"])
    assert tread.sum() == riser.sum() == 6  # 3 steps, 2 triangles each
    np.testing.assert_allclose(normal[tread], [[0, 1, 0]] * 6, atol=1e-12)
    np.testing.assert_allclose(normal[riser], [[-1, 0, 0]] * 6, atol=1e-12)
    assert (part[~tread & ~riser] == -1).all()  # sides, back, bottom: the object's pigment


def test_missing_mtl_is_a_located_warning(tmp_path, capsys):
    from tests.helpers import run_cli

    (tmp_path / "m.obj").write_text("mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    (tmp_path / "m.place").write_text('camera { location <0, 2, -5> }\nlight { location <0, 5, -5> }\n'
                                      'model m { mesh "m.obj" }\n')
    code, _, err = run_cli(capsys, "check", tmp_path / "m.place")
    assert code == 0
    assert "m.place:3:16: warning: mesh `m.obj` names the material file `gone.mtl`" in err
    assert err.count("gone.mtl") == 1


def test_glb_materials_by_mesh(tmp_path):
    scene = trimesh.Scene()
    red = trimesh.creation.box(extents=(1, 1, 1))
    red.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
        name="red", baseColorFactor=[0.8, 0.1, 0.1, 1.0]))
    blue = trimesh.creation.box(extents=(1, 1, 1))
    blue.apply_translation((3, 0, 0))
    blue.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
        name="glass", baseColorFactor=[0.1, 0.2, 0.9, 0.5]))
    scene.add_geometry(red, geom_name="a")
    scene.add_geometry(blue, geom_name="b")
    (tmp_path / "two.glb").write_bytes(scene.export(file_type="glb"))
    mesh = load_mesh(tmp_path / "two.glb")
    by_name = {m.name: m for m in mesh.materials}
    np.testing.assert_allclose(by_name["red"].color, (0.8, 0.1, 0.1), atol=1 / 255)
    np.testing.assert_allclose(by_name["glass"].color, (0.1, 0.2, 0.9), atol=1 / 255)
    assert by_name["glass"].transmit == pytest.approx(0.5, abs=1 / 255)
    centre_x = mesh.vertices[mesh.faces].mean(axis=1)[:, 0]
    part = mesh.face_parts()
    assert (part[centre_x > 1.5] == mesh.materials.index(by_name["glass"])).all()
    assert (part[centre_x < 1.5] == mesh.materials.index(by_name["red"])).all()
    # the boxes come out flat: 24 vertices each, every corner normal its face's (issue 12: an
    # imported GLB box had vertex normals up to 55 degrees off its faces)
    assert len(mesh.vertices) == 48
    corner, face = mesh.normals[mesh.faces], ops.face_normals(mesh.vertices, mesh.faces)
    np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)


def test_builtin_models_have_parts():
    car = SHAPES["car"].make(_defaults("car"))
    assert car.materials == (CAR_TYRES,)
    tyre = car.face_parts() == 0
    # the tyres are the faces whose centroid lies below the body's floor or beside it
    low = car.vertices[car.faces].mean(axis=1)
    assert tyre.any() and (~tyre).any()
    assert (np.abs(low[tyre][:, 2]) > 0.5 * 1.8 - 0.12 * 1.8 - 1e-9).all()
    ant = SHAPES["ant"].make(_defaults("ant"))
    assert [m.name for m in ant.materials] == ["legs"]
    legs = ant.face_parts() == 0
    assert 0 < legs.sum() < len(ant.faces)


def _bending_volume() -> Trivariate:
    base = Trivariate.identity((9, 4, 3), (3, 2, 2), box=[[0, 0, 0], [4, 1, 1]])
    lattice = base.lattice.copy()
    lattice[..., 1] += 0.35 * np.sin(2.2 * lattice[..., 0])
    return Trivariate(lattice, base.knots, base.degrees)


def test_materials_survive_refinement_and_deformation():
    """Every refined face lies inside one input face (trimesh's closest point finds it, by the
    model-frame centroid), and keeps that face's material through the deformation."""
    car = SHAPES["car"].make(_defaults("car"))
    volume = _bending_volume()
    uvw, A = model_to_uvw(car, (0.0, 1.0), flip_v=False)
    refined, r_uvw, report = refine(volume, car, uvw, {"tolerance": 0.002, "method": "maxerror"})
    assert report["triangles_out"] > 4 * report["triangles_in"]
    placed = deform(volume, refined, r_uvw, A)
    assert placed.materials == car.materials
    np.testing.assert_array_equal(placed.face_parts(), refined.face_parts())
    centroid = refined.vertices[refined.faces].mean(axis=1)
    for part in (-1, 0):
        mine, theirs = refined.face_parts() == part, car.face_parts() == part
        # model-frame area per part is kept exactly by subdivision
        area = trimesh.triangles.area(refined.vertices[refined.faces[mine]])
        assert area.sum() == pytest.approx(
            trimesh.triangles.area(car.vertices[car.faces[theirs]]).sum(), rel=1e-12)
        # and every face lies on a face of its own part (the tyres touch the body side, so
        # a face may lie on both; it must lie on its own)
        _, distance, _ = trimesh.proximity.closest_point(
            trimesh.Trimesh(car.vertices, car.faces[theirs], process=False), centroid[mine])
        assert distance.max() < 1e-9


def _two_triangles(parts):
    v = np.array([[-1, -1, 0], [0, -1, 0], [-1, 1, 0], [0, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    mesh = Mesh(v, [[0, 2, 1], [3, 5, 4]], np.tile([0.0, 0.0, -1.0], (6, 1)), parts,
                (Material("blue", (0.0, 0.0, 1.0)),) if parts is not None else ())
    return EmitObject("pair", mesh, Appearance((1.0, 0.0, 0.0), (("diffuse", 0.8),)), "test")


def test_mesh2_texture_list_text():
    text = mesh2_include(_two_triangles([-1, 0]), "a.place")
    block = re.search(r"texture_list \{\n  1,\n  (.*)\n  \}", text)
    assert block and block[1] == ("texture { pigment { color rgb <0, 0, 1> } "
                                  "finish { diffuse 0.8 } } // blue")
    assert "  <0,2,1>,\n  <3,5,4>,0\n" in text
    plain = mesh2_include_bytes(_two_triangles(None), "a.place")
    assert b"texture_list" not in plain and b"  <0,2,1>,\n  <3,5,4>\n" in plain


@pytest.mark.povray
def test_povray_draws_the_material_and_the_objects_pigment(tmp_path):
    """POV-Ray itself: the face with a material is blue, the other takes the object's red."""
    import OpenImageIO as oiio

    (tmp_path / "pair.inc").write_text(mesh2_include(_two_triangles([-1, 0]), "a.place"))
    (tmp_path / "t.pov").write_text(
        "#version 3.7;\nglobal_settings { assumed_gamma 1.0 }\n#include \"pair.inc\"\n"
        "camera { location <0, 0, -3> look_at <0, 0, 0> angle 60 }\n"
        "light_source { <0, 0, -10> color rgb 1 }\n"
        "object { scenec_pair texture { pigment { color rgb <1, 0, 0> } } }\n")
    proc = subprocess.run(["povray", "+It.pov", "+Ot.png", "+W40", "+H40", "-D", "-V", "+WT1",
                           "+FN"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    pixels = oiio.ImageBuf(str(tmp_path / "t.png")).get_pixels()
    left, right = pixels[22, 13], pixels[22, 22]  # inside the left and the right triangle
    assert left[0] > 0.5 and left[2] < 0.05
    assert right[2] > 0.5 and right[0] < 0.05
