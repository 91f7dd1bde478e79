"""mesh2 includes and .pov scenes: structure, number format, degenerate faces, and POV-Ray's
own parser as the judge (exit 0, no warnings)."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

import scenec
from scenec.emit import pov
from scenec.emit.pov import (
    EmitObject,
    drop_degenerate_faces,
    identifier,
    mesh2_include,
    mesh2_include_bytes,
    texture_text,
)
from scenec.geometry.mesh import Mesh
from scenec.ir import Appearance

TRI = Mesh(
    vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0]], float) + 0.1,
    faces=np.array([[0, 1, 2], [1, 3, 2], [0, 0, 1], [0, 3, 4]]),  # repeated index; collinear
    normals=np.tile([0.0, 0.0, 2.0], (5, 1)),
)
OBJ = EmitObject("tri-angle", TRI, Appearance(), "solid `tri-angle` from a.place:3")


def test_degenerate_faces_are_dropped():
    assert drop_degenerate_faces(TRI).tolist() == [[0, 1, 2], [1, 3, 2]]


def test_degenerate_in_single_precision_is_dropped():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-9, 0], [0, 1, 0]], float) + 1000.0
    mesh = Mesh(v, np.array([[0, 1, 2], [0, 1, 3]]), np.tile([0.0, 0, 1], (4, 1)))
    assert drop_degenerate_faces(mesh).tolist() == [[0, 1, 3]]


@pytest.mark.parametrize("small", [0, 1 << 62])  # the compiled pass / its numpy twin
def test_degenerate_mask_matches_the_numpy_expression(monkeypatch, small):
    """The compiled pass and the small-mesh numpy path keep exactly the faces the numpy
    expression keeps (np.cross and np.linalg.norm on float32-rounded positions), near the
    threshold included."""
    monkeypatch.setattr(pov, "SMALL", small)
    monkeypatch.setattr(pov, "SERVED_SMALL", small)
    rng = np.random.default_rng(5)
    v = rng.normal(size=(2000, 3)) * 10.0 ** rng.integers(-3, 4, size=(2000, 1))
    f = rng.integers(0, 2000, size=(20000, 3))
    # thin triangles: c on the segment ab, nudged off by ~the single-precision threshold
    t = rng.random(4000)
    v[f[:4000, 2]] = (v[f[:4000, 0]] * (1 - t)[:, None] + v[f[:4000, 1]] * t[:, None]
                      + rng.normal(size=(4000, 3)) * 10.0 ** rng.integers(-12, -4, size=(4000, 1)))
    f[:50, 2] = f[:50, 0]
    mesh = Mesh(v, f, v)
    r = v.astype(np.float32).astype(np.float64)
    a, b, c = r[f[:, 0]], r[f[:, 1]], r[f[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    keep &= area2 > 1e-12 * float(np.ptp(r, axis=0).max()) ** 2
    assert 0 < keep.sum() < len(f) - 50
    np.testing.assert_array_equal(drop_degenerate_faces(mesh), f[keep])


def test_mesh2_layout():
    text = mesh2_include(OBJ, "a.place")
    lines = text.splitlines()
    assert lines[0] == f"// scenec {scenec.__version__}: solid `tri-angle` from a.place:3"
    assert "#ifndef (scenec_inc_tri_angle)" in text and "#declare scenec_tri_angle = mesh2 {" in text
    assert "#version 3.7;" in text and text.rstrip().endswith("#end")
    assert "normal_indices" not in text
    faces = re.search(r"face_indices \{\n  (\d+),\n(.*?)\n  \}", text, re.S)
    assert faces[1] == "2" and faces[2].split("\n") == ["  <0,1,2>,", "  <1,3,2>"]
    normals = re.search(r"normal_vectors \{\n  5,\n  <([^>]*)>", text)[1]
    assert normals == "0,0,1"  # unit length on output
    assert "  <0.100000001,0.100000001,0.100000001>" not in text  # %.9g of 0.1 is 0.1
    assert "  <0.1,0.1,0.1>" in text


def _python_rows(array, fmt: str) -> str:
    line = "  <" + ",".join([fmt] * array.shape[1]) + ">"
    return (",\n".join([line] * len(array))) % tuple(array.ravel().tolist())


@pytest.mark.parametrize("piece_rows", [1 << 19, 64])
def test_include_bytes_match_python_formatting(piece_rows, monkeypatch, tmp_path):
    """The bytes path against the text the writer built before it: Python's `%` for every row,
    one f-string, UTF-8 (a non-ASCII origin and scene name included); and the file a compile
    writes from the pieces (rows formatted 64 at a time, compiled) the same bytes."""
    from scenec.emit import _text
    from scenec.emit.files import write_all

    monkeypatch.setattr(_text, "PIECE_ROWS", piece_rows)
    if piece_rows == 64:
        monkeypatch.setattr(_text, "SMALL", 0)
        monkeypatch.setattr(_text, "SERVED_SMALL", 0)
    rng = np.random.default_rng(11)
    v = rng.normal(size=(300, 3)) * 10.0 ** rng.integers(-6, 7, size=(300, 1))
    mesh = Mesh(v, rng.integers(0, 300, size=(500, 3)), rng.normal(size=(300, 3)))
    obj = EmitObject("snäke", mesh, Appearance(), "model `snäke` from ü.place:4")
    faces = drop_degenerate_faces(mesh)
    normals = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True)
    ident = identifier(obj.name)
    guard = f"scenec_inc_{ident[len('scenec_'):]}"
    n, m = len(v), len(faces)
    expected = (
        f"// scenec {scenec.__version__}: {obj.origin}\n"
        f"// {m} triangles, {n} vertices. Generated from ü.place; do not edit.\n"
        f"#ifndef ({guard})\n#declare {guard} = 1;\n#local scenec_saved_version = version;\n"
        f"#version 3.7;\n#declare {ident} = mesh2 {{\n"
        f"  vertex_vectors {{\n  {n},\n{_python_rows(v, '%.9g')}\n  }}\n"
        f"  normal_vectors {{\n  {n},\n{_python_rows(normals, '%.9g')}\n  }}\n"
        f"  face_indices {{\n  {m},\n{_python_rows(faces, '%d')}\n  }}\n"
        "}\n#version scenec_saved_version;\n#end\n"
    ).encode()
    assert mesh2_include_bytes(obj, "ü.place") == expected
    assert mesh2_include(obj, "ü.place") == expected.decode("utf-8")
    write_all({tmp_path / "snake.inc": pov.mesh2_include_parts(obj, "ü.place")})
    assert (tmp_path / "snake.inc").read_bytes() == expected


def test_non_finite_vertices_are_refused():
    bad = Mesh(TRI.vertices * np.array([np.nan, 1, 1]), TRI.faces, TRI.normals)
    with pytest.raises(ValueError, match="non-finite"):
        mesh2_include(EmitObject("bad", bad, Appearance(), "x"), "a.place")


def test_texture_text():
    assert texture_text(Appearance((1, 0.5, 0), (("diffuse", 0.7),))) == (
        "texture { pigment { color rgb <1, 0.5, 0> } finish { diffuse 0.7 } }")
    assert texture_text(Appearance(texture="pigment { checker }")) == "texture { pigment { checker } }"


@pytest.mark.povray
def test_povray_parses_include_twice_without_warnings(tmp_path):
    """The guard makes a second #include harmless; the #version is restored afterwards."""
    (tmp_path / "tri.inc").write_text(mesh2_include(OBJ, "a.place"))
    (tmp_path / "t.pov").write_text(
        "#version 3.6;\nglobal_settings { assumed_gamma 1.0 }\n"
        '#include "tri.inc"\n#include "tri.inc"\n'
        '#if (version != 3.6) #error "version not restored" #end\n'
        "camera { location <0.5, 0.5, -3> look_at <0.5, 0.5, 0> }\n"
        "object { scenec_tri_angle pigment { rgb 1 } }\n")
    proc = subprocess.run(["povray", "+It.pov", "-Ot.png", "+W16", "+H12", "-D", "-V", "+WT1"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "Parse Warning" not in proc.stderr and "Possible Parse Error" not in proc.stderr
