"""Transforms against POV-Ray's own `vtransform` of the same modifiers, in the same order."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from scenec.geometry.mesh import Mesh
from scenec.geometry.transform import (
    compose,
    rotate_matrix,
    scale_matrix,
    transform_mesh,
    transform_points,
    translate_matrix,
)

CHAINS = [
    [("rotate", (90, 0, 0))],
    [("rotate", (30, -40, 75))],
    [("scale", (2, 0.5, 3)), ("rotate", (10, 20, 30)), ("translate", (1, -2, 3))],
    [("translate", (1, 0, 0)), ("rotate", (0, 90, 0)), ("scale", (1, -2, 1))],
]
POINTS = np.array([[1.0, 2.0, 3.0], [-0.5, 0.25, 4.0], [0.0, 0.0, 0.0]])
BUILD = {"scale": scale_matrix, "rotate": rotate_matrix, "translate": translate_matrix}


def _matrix(chain):
    return compose([BUILD[kind](np.array(v, float)) for kind, v in chain])


def _pov_vtransform(tmp_path, chain) -> np.ndarray:
    mods = " ".join(f"{k} <{','.join(map(str, v))}>" for k, v in chain)
    lines = "\n".join(
        f'#debug concat("P ", vstr(3, vtransform(<{",".join(map(repr, p))}>, T), " ", 0, 12), "\\n")'
        for p in POINTS.tolist())
    (tmp_path / "t.pov").write_text(
        f"#version 3.7;\nglobal_settings {{ assumed_gamma 1.0 }}\n#include \"transforms.inc\"\n"
        f"#declare T = transform {{ {mods} }}\n{lines}\n")
    proc = subprocess.run(["povray", "+It.pov", "-F", "+W8", "+H8", "-D", "+WT1"],
                          cwd=tmp_path, capture_output=True, text=True)
    rows = re.findall(r"^P (.*)$", proc.stderr + proc.stdout, re.M)
    assert len(rows) == len(POINTS), proc.stderr
    return np.array([[float(x) for x in r.split()] for r in rows])


@pytest.mark.povray
@pytest.mark.parametrize("chain", CHAINS, ids=lambda c: "-".join(k for k, _ in c))
def test_matches_povray_vtransform(tmp_path, chain):
    ours = transform_points(_matrix(chain), POINTS)
    assert np.allclose(ours, _pov_vtransform(tmp_path, chain), atol=1e-9)


def test_rotate_x_90_takes_y_to_z():
    assert np.allclose(transform_points(rotate_matrix(np.array([90.0, 0, 0])), [[0, 1, 0]]),
                       [[0, 0, 1]])


def test_normals_use_inverse_transpose_and_mirror_flips_winding():
    mesh = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]]),
                np.tile([0.0, 0, 1], (3, 1)))
    sheared = transform_mesh(mesh, scale_matrix(np.array([1.0, 1.0, -1.0])))
    assert sheared.faces.tolist() == [[2, 1, 0]]
    assert np.allclose(sheared.normals, [0, 0, -1])
    squashed = transform_mesh(
        Mesh(mesh.vertices, mesh.faces, np.tile([1.0, 1, 0], (3, 1)) / np.sqrt(2)),
        scale_matrix(np.array([2.0, 1.0, 1.0])))
    # a plane x + y = c becomes x/2 + y = c: normal along (1/2, 1, 0)
    assert np.allclose(squashed.normals, np.array([0.5, 1, 0]) / np.linalg.norm([0.5, 1, 0]))


@pytest.mark.parametrize("n", [1, 2, 7, 100_000])
def test_mesh_bounds_are_numpys(n):
    """Mesh.bounds (one compiled pass) against numpy's min and max down the rows, bit for bit;
    boxes with a zero or NaN take numpy's own answer."""
    from scenec.geometry.mesh import Mesh

    rng = np.random.default_rng(n)
    for vertices in (rng.normal(size=(n, 3)) * 1e3, np.abs(rng.normal(size=(n, 3))),
                     np.concatenate([rng.normal(size=(n, 3)), [[0.0, -0.0, np.nan]]])):
        mesh = Mesh(vertices, np.zeros((1, 3), dtype=np.int64), vertices)
        reference = np.stack([vertices.min(axis=0), vertices.max(axis=0)])
        np.testing.assert_array_equal(mesh.bounds.view(np.int64), reference.view(np.int64))
