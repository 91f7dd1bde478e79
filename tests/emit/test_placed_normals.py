"""Normals of placed models (issue 12): inside a smooth region they are the deformed surface's
own normals (checked against central differences of scipy's NdBSpline on the --export-ffd
data), at the model's creases they stay split, and `smooth` on a `place` block overrides the
model's."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.compile import compile_scene
from scenec.geometry import ops
from scenec.lang.resolve import load_scene

PARTS = Path(__file__).parents[2] / "scenes" / "parts"

SCENE = """
camera { location <0, 3, -6> look_at <0, 0.4, 0> angle 55 }
light  { location <-10, 20, -10> }
solid floor { plane { size 20 } }
solid bump  { cylinder { base <0, -1.6, -2> cap <0, -1.6, 2> radius 2 segments 96 } }
model block { mesh "cube.obj" scale <3, 0.4, 0.8> }
path p { fractions <0.2, 0.6> <0.8, 0.6> }
place block along p { height 0.4 PLACE }
"""


def _placed(tmp_path: Path, place: str = "", model: str = ""):
    shutil.copy(PARTS / "cube.obj", tmp_path / "cube.obj")
    scene_file = tmp_path / "block.place"
    scene_file.write_text(SCENE.replace("PLACE", place).replace("<3, 0.4, 0.8> }",
                                                                f"<3, 0.4, 0.8> {model} }}"))
    scene = load_scene(scene_file)
    result = compile_scene(scene, tmp_path / "out", "block.place", export_ffd=True)
    return result.placed[0], np.load(tmp_path / "out" / "block_along_p.ffd.npz")


def _top_normals(data, uvw: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Unit F_u x F_v at uvw (n, 3) by central differences of scipy's NdBSpline."""
    spline = NdBSpline((data["knots_u"], data["knots_v"], data["knots_w"]), data["lattice"],
                       tuple(int(d) for d in data["degrees"]))
    du = (spline(uvw + [h, 0, 0]) - spline(uvw - [h, 0, 0])) / (2 * h)
    dv = (spline(uvw + [0, h, 0]) - spline(uvw - [0, h, 0])) / (2 * h)
    return ops.normalize(np.cross(du, dv))


def test_smooth_inside_faces_split_at_the_models_creases(tmp_path):
    placed, data = _placed(tmp_path)
    uvw, normals = data["uvw"], data["normals"]
    u0, u1 = uvw[:, 0].min(), uvw[:, 0].max()  # the model's span along the path
    top = (uvw[:, 2] == 1.0) & (uvw[:, 1] > 0) & (uvw[:, 1] < 1) & (uvw[:, 0] > u0) & (uvw[:, 0] < u1)
    assert top.sum() > 20  # refinement put vertices inside the bent top face
    cosine = np.abs(np.einsum("ij,ij->i", normals[top], _top_normals(data, uvw[top])))
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).max() < 0.01
    # the top face bends over the bump: its normals are not all one (not flat)
    assert np.degrees(np.arccos(np.clip(normals[top] @ normals[top].mean(0) /
                                        np.linalg.norm(normals[top].mean(0)), -1, 1))).max() > 5
    # the top's long edge (w = 1, v = 0) is a crease: two normals, near 90 degrees apart, and
    # three at its ends (the cube's corners)
    edge = (uvw[:, 2] == 1.0) & (uvw[:, 1] == 0.0)
    corner = edge & ((uvw[:, 0] == u0) | (uvw[:, 0] == u1))
    assert corner.sum() == 6
    edge &= ~corner
    _, group = np.unique(uvw[edge], axis=0, return_inverse=True)
    counts = np.bincount(group.ravel())
    assert (counts == 2).all() and counts.size > 5
    pairs = normals[edge][np.argsort(group.ravel(), kind="stable")].reshape(-1, 2, 3)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", pairs[:, 0], pairs[:, 1]), -1, 1)))
    assert angle.min() > 60


@pytest.mark.parametrize(("smooth", "model"), [("smooth flat", ""), ("smooth 180", ""),
                                               ("pigment <1, 0, 0>", "smooth 180")])
def test_place_smooth_overrides_the_model(tmp_path, smooth, model):
    """`smooth` on the place wins; a place that does not give it keeps the model's."""
    placed, _ = _placed(tmp_path, smooth, model)
    mesh = placed.mesh
    corner = mesh.normals[mesh.faces]
    face = ops.face_normals(mesh.vertices, mesh.faces)
    if smooth == "smooth flat":
        assert len(mesh.vertices) == 3 * len(mesh.faces)
        np.testing.assert_allclose(corner, np.repeat(face[:, None], 3, axis=1), atol=1e-12)
    else:  # one normal per position: the cube's shared corners are welded again
        _, group = np.unique(mesh.vertices, axis=0, return_inverse=True)
        assert group.max() + 1 == len(mesh.vertices)
