"""Mesh loading: the vectorised plain-OBJ reader gives exactly what trimesh gives for the same
file (vertices and faces bit for bit, so the same normals), and anything past the plain subset is
left to trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenec.geometry import load, ops
from scenec.geometry.load import load_mesh, read_plain_obj
from scenec.geometry.mesh import Mesh

ROOT = Path(__file__).resolve().parents[2]
TUBE = ROOT / "tests" / "assets" / "tube.obj"
BAD = Path(__file__).parent / "bad_meshes"


def trimesh_reference(path: Path):
    """(vertices, faces) as trimesh reads the file (its pieces, unprocessed), and the Mesh the
    trimesh path of load_mesh makes of them (normals by the same crease angle)."""
    pieces = trimesh.load_scene(path, process=False).dump()
    assert len(pieces) == 1
    vertices, faces = np.asarray(pieces[0].vertices), np.asarray(pieces[0].faces)
    return vertices, faces, ops.crease_normals(Mesh(vertices, faces, np.zeros_like(vertices)), 30.0)


def assert_same_mesh(mesh: Mesh, reference: Mesh) -> None:
    np.testing.assert_array_equal(mesh.vertices, reference.vertices)
    np.testing.assert_array_equal(mesh.faces, reference.faces)
    np.testing.assert_array_equal(mesh.normals, reference.normals)


def random_obj(rng, n_vertices=400, n_faces=700, unused=0) -> str:
    """Random vertices in awkward notations and random faces (some degenerate); `unused`
    vertices no face refers to."""
    v = rng.normal(size=(n_vertices + unused, 3)) * 10.0 ** rng.integers(-6, 6, size=(1, 3))
    f = rng.integers(0, n_vertices, size=(n_faces, 3)) + 1
    f[:5, 1] = f[:5, 0]  # repeated index: zero area
    v[f[5:40, 2] - 1] = v[f[5:40, 0] - 1] + 1e-3 * (v[f[5:40, 1] - 1] - v[f[5:40, 0] - 1])
    v[f[5:20, 2] - 1] += 1e-9  # slivers: a corner angle below trimesh's merge tolerance
    lines = ["# random mesh", ""]
    forms = ["%.17g", "%.3e", "%s", "%.9f", "%+.6g", "%.0f."]
    for i, row in enumerate(v):
        lines.append("v " + " ".join(forms[(i + j) % len(forms)] % float(x) for j, x in enumerate(row)))
    lines += ["", "# faces"] + ["f %d %d %d" % tuple(row) for row in f]  # noqa: UP031 (printf forms on purpose)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("unused", [0, 37])
def test_random_obj_matches_trimesh_bit_for_bit(tmp_path, unused):
    path = tmp_path / "r.obj"
    path.write_text(random_obj(np.random.default_rng(unused), unused=unused))
    plain = read_plain_obj(path.read_bytes())
    assert plain is not None  # the fast path ran
    vertices, faces, reference = trimesh_reference(path)
    assert len(plain[0]) == len(vertices)  # unreferenced vertices dropped, as trimesh does
    np.testing.assert_array_equal(plain[0], vertices)
    np.testing.assert_array_equal(plain[1], faces)
    assert_same_mesh(load_mesh(path), reference)


def test_tube_asset_matches_trimesh():
    vertices, faces, reference = trimesh_reference(TUBE)
    np.testing.assert_array_equal(read_plain_obj(TUBE.read_bytes())[0], vertices)
    assert_same_mesh(load_mesh(TUBE), reference)


@pytest.mark.parametrize("text", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\n",          # a quad: trimesh triangulates
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 3/3\n",              # texture indices
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",  # normals
    "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",               # objects and groups
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",                 # relative indices
    "v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n",              # a w coordinate
    "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n",            # CRLF
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",                    # an index out of range
    "v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n",                    # not a number
    "v 0 0 0\nv 1 0 0\nv 0 1 0\n",                             # no faces
])
def test_anything_past_the_plain_subset_goes_to_trimesh(tmp_path, text):
    assert read_plain_obj(text.encode()) is None
    path = tmp_path / "m.obj"
    path.write_text(text)
    try:
        _, faces, reference = trimesh_reference(path)
    except Exception:
        return  # trimesh cannot read it either: load_mesh's error path (test_bad_meshes)
    if len(faces):
        assert_same_mesh(load_mesh(path), reference)


@pytest.mark.parametrize("name", ["nan.obj", "inf.obj", "degenerate.obj", "bad_index.obj",
                                  "empty.obj"])
def test_bad_obj_files_still_fail_in_words(name):
    with pytest.raises(ValueError) as info:
        load_mesh(BAD / name)
    assert "Error" not in str(info.value)


@pytest.mark.parametrize("faces_text", ["f 1 2 3\nf  3   4 1 \nf 2 3 4",
                                        "f 1 2 3\n\nf 3 4 1\n# c\nf 2 3 4\n"])
def test_face_lines_with_any_spacing_and_no_last_newline_match_trimesh(tmp_path, faces_text):
    path = tmp_path / "s.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 1\n" + faces_text)
    plain = read_plain_obj(path.read_bytes())
    assert plain is not None  # the compiled face reader took it
    vertices, faces, _ = trimesh_reference(path)
    np.testing.assert_array_equal(plain[0], vertices)
    np.testing.assert_array_equal(plain[1], faces)


@pytest.mark.parametrize("seed", range(3))
def test_compiled_reader_rounds_as_numpys_parser_bit_for_bit(seed, monkeypatch):
    """The compiled OBJ passes against numpy's fromstring path (_numpy_plain_obj) on numbers in
    every notation a writer uses, exponents from -30 to 30, signed zeros, padding spaces and no
    last newline: the same bits. Numbers off the exact fast path (17 digits, exponents past 22)
    are Python's float, so the fast path is checked on its own too."""
    rng = np.random.default_rng(seed)
    forms = ["%.17g", "%.3e", "%s", "%.9f", "%+.6g", "%.0f.", "%.9g", "%.15g", "%.16e", "%.1E"]
    v = rng.normal(size=(3000, 3)) * 10.0 ** rng.integers(-30, 30, size=(3000, 3))
    v[rng.random(v.shape) < 0.1] = 0.0
    v[rng.random(v.shape) < 0.05] *= -1.0
    lines = ["v " + "  ".join(forms[(i * 7 + j) % len(forms)] % x for j, x in enumerate(row))
             + (" " if i % 5 == 0 else "") for i, row in enumerate(v)]
    lines += ["# faces", ""] + ["f %d %d %d" % tuple(r)  # noqa: UP031
                                for r in rng.integers(1, 3001, size=(2000, 3))]
    data = "\n".join(lines).encode()
    reference = load._numpy_plain_obj(data)
    monkeypatch.setattr(load, "_SLOW_MIN", 10**9)  # every slow number by Python, none refused
    ours = load._compiled_plain_obj(data)
    assert ours is not None
    np.testing.assert_array_equal(ours[0].view(np.int64), reference[0].view(np.int64))
    np.testing.assert_array_equal(ours[1], reference[1])
    fast = np.array([[1.5, -0.0, 1e-22], [123456789e-30, 0.1, 9007199254740991.0]])
    text = "v %.9g %.17g %.17g\nv %.9g %.1f %.17g\nf 1 2 1\n" % tuple(fast.ravel())  # noqa: UP031
    _, _, slow, ok = load._plain_obj(np.frombuffer(text.encode(), np.uint8), 2, 1, load._P10)
    assert ok and len(slow) == 1  # only 123456789e-30's exponent is past 22
    monkeypatch.setattr(load, "_SLOW_MIN", 0)
    monkeypatch.setattr(load, "_SLOW_SHARE", 0.0)
    assert load._compiled_plain_obj(data) is None  # many slow numbers: numpy's vectorised path


@pytest.mark.parametrize("line", ["v 1 2 nan", "v 1 2 1e", "v 1 2 .", "v 1 2 +", "v 1 2 3 4",
                                  "v 1 2", "v 1 2 3v", "v 1 2 0x10", "v 1 2 1,5", "# tab\there"])
def test_compiled_reader_leaves_anything_else_to_numpy(line):
    """Lines past the compiled reader's strict form send the whole file to the numpy path,
    which decides as before (nan is a number to it; the rest is not plain)."""
    data = ("v 0 0 0\nv 1 0 0\n" + line + "\nf 1 2 3\n").encode()
    assert load._compiled_plain_obj(data) is None
    assert (read_plain_obj(data) is None) == (load._numpy_plain_obj(data) is None)
