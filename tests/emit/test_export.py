"""`scenec export` by the targets' conventions (issue 12): reloaded in trimesh, a GLB or OBJ is
right-handed y up (a known scene point lands where Blender shows it), wound outward, welded
watertight, with named meshes and its materials."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from scenec.emit.export import export_files
from scenec.geometry.shapes import CAR_TYRES, SHAPES
from scenec.ir import Appearance
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from scenec.place.stage import run_placements


def _shape(name: str, **params):
    spec = SHAPES[name]
    values = {k: p.default for k, p in spec.params.items()}
    values.update(params)
    return spec.make(values)


def _placed(name: str, mesh, pigment=(0.8, 0.2, 0.1)):
    """What export_files reads of a placement: its name, appearance and mesh."""
    return SimpleNamespace(placement=SimpleNamespace(name=name, appearance=Appearance(pigment)),
                           mesh=mesh)


def _reload(path: Path) -> dict[str, trimesh.Trimesh]:
    scene = trimesh.load_scene(path, process=False)
    return {name: scene.geometry[geom].copy().apply_transform(scene.graph[name][0])
            for name, geom in ((n, scene.graph[n][1]) for n in scene.graph.nodes_geometry)}


def blender_from_gltf(points: np.ndarray) -> np.ndarray:
    """Blender's glTF importer: +y up becomes +z up, glTF +z (towards the viewer) becomes -y."""
    x, y, z = points.T
    return np.stack([x, -z, y], axis=1)


@pytest.mark.parametrize("fmt", ["glb", "obj"])
def test_orientation_winding_and_watertight(tmp_path, fmt):
    """A box from the origin to <1, 2, 3> in scene (POV-Ray) coordinates: its far corner is at
    glTF (1, 2, -3), which Blender shows at (1, 3, 2): x right, y (the depth into the screen)
    back, z up, as POV-Ray's camera looks along +z."""
    box = _shape("box", corner1=(0, 0, 0), corner2=(1, 2, 3))
    files = export_files([_placed("box_along_p", box)], tmp_path, fmt)
    for path, data in files.items():
        path.write_bytes(data)
    meshes = _reload(tmp_path / f"box_along_p.{fmt}")
    (mesh,) = meshes.values()
    assert np.isclose(mesh.vertices, [1, 2, -3]).all(axis=1).any()
    assert np.isclose(blender_from_gltf(mesh.vertices), [1, 3, 2]).all(axis=1).any()
    assert mesh.vertices[:, 2].max() == 0 and mesh.vertices[:, 2].min() == -3
    assert len(mesh.vertices) == 8 and mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(6.0)  # positive: the faces are wound outward
    outward = mesh.triangles_center - mesh.vertices.mean(axis=0)
    assert (np.einsum("ij,ij->i", mesh.face_normals, outward) > 0).all()
    if fmt == "glb":
        assert list(meshes) == ["box_along_p"]  # the placement's name, not geometry_0
        colour = mesh.visual.material.baseColorFactor[:3] / 255
        np.testing.assert_allclose(colour, (0.8, 0.2, 0.1), atol=1 / 255)
    else:
        assert (tmp_path / "box_along_p.mtl").is_file()
        np.testing.assert_allclose(mesh.visual.material.main_color[:3] / 255, (0.8, 0.2, 0.1),
                                   atol=1 / 255)


@pytest.mark.parametrize("fmt", ["glb", "obj"])
def test_parts_become_named_meshes_with_their_materials(tmp_path, fmt):
    car = _shape("car")
    files = export_files([_placed("car_along_p", car, (0.2, 0.4, 0.8))], tmp_path, fmt)
    for path, data in files.items():
        path.write_bytes(data)
    assert files == export_files([_placed("car_along_p", car, (0.2, 0.4, 0.8))], tmp_path, fmt)
    scene = trimesh.load_scene(tmp_path / f"car_along_p.{fmt}", process=False)
    colours = {tuple(np.round(g.visual.material.main_color[:3] / 255, 2))
               for g in scene.geometry.values()}
    assert colours == {(0.2, 0.4, 0.8), tuple(np.round(CAR_TYRES.color, 2))}
    if fmt == "glb":
        assert sorted(scene.graph.nodes_geometry) == ["car_along_p", "car_along_p.tyres"]
    else:
        assert "o car_along_p.tyres" in files[tmp_path / "car_along_p.obj"].decode()
    faces = sum(len(g.faces) for g in scene.geometry.values())
    assert faces == len(car.faces)


SCENE = """
camera { location <0, 4, -6> look_at <0, 0, 0> angle 60 }
light  { location <-10, 20, -10> }
solid floor { plane { size 20 } }
model snake { snake { length 3 radius 0.1 rings 48 segments 12 } }
model rug   { rug { length 2 width 0.8 thickness 0.03 divisions 16 } }
path a { fractions <0.2, 0.4> <0.8, 0.45> }
path b { fractions <0.25, 0.75> <0.75, 0.75> }
place snake along a { }
place rug along b { }
"""


@pytest.mark.parametrize("fmt", ["glb", "obj"])
def test_builtin_snake_and_rug_exports_are_watertight(tmp_path, fmt):
    """Placed (refined, deformed) models reload watertight: coincident vertices are welded."""
    path = tmp_path / "export.place"
    scene = resolve(SceneFile(path, parse_text(SCENE, str(path)), (path,)))
    placed, _ = run_placements(scene)
    files = export_files(placed, tmp_path, fmt)
    for path, data in files.items():
        path.write_bytes(data)
    for p in placed:
        (mesh,) = trimesh.load_scene(tmp_path / f"{p.placement.name}.{fmt}",
                                     process=False).geometry.values()
        assert mesh.is_watertight and mesh.is_winding_consistent, p.placement.name
        assert mesh.volume > 0
        # the same surface: the welded export's area is the placed mesh's
        area = trimesh.triangles.area(p.mesh.vertices[p.mesh.faces]).sum()
        assert mesh.area == pytest.approx(area, rel=1e-6)
