"""The corpus of broken mesh files (tests/geometry/bad_meshes/): each is a located error that
names the file and says why in words, or (non-manifold) loads; never exit 70."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from tests.helpers import run_cli

CORPUS = Path(__file__).parent / "bad_meshes"
REASONS = {
    "nan.obj": "not finite", "inf.obj": "not finite", "degenerate.obj": "degenerate",
    "empty.obj": "no triangles", "empty.stl": "no triangles", "bad_index.obj": "does not have",
    "truncated.stl": "header says 100 triangles", "garbage.stl": "cut short",
    "wrong_header.ply": "PLY header is malformed", "png.obj": "PNG image",
    "text.off": "malformed",
}
SCENE = """camera {{ location <0, 2, -5> }}
light {{ location <1, 5, -5> }}
solid x {{ mesh "{name}" }}
"""


def test_corpus_is_complete():
    assert sorted([*REASONS, "nonmanifold.obj"]) == sorted(p.name for p in CORPUS.iterdir())


@pytest.mark.parametrize("name", sorted(REASONS))
def test_bad_mesh_is_a_located_error(name, tmp_path, capsys, monkeypatch):
    shutil.copy(CORPUS / name, tmp_path / name)
    (tmp_path / "s.place").write_text(SCENE.format(name=name))
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "check", "s.place")
    assert code == 1, err
    first = err.splitlines()[0]
    assert re.match(r"s\.place:3:\d+: error: cannot load mesh `" + re.escape(name) + "`", first), err
    assert REASONS[name] in first, err
    assert not re.search(r"\b\w+(Error|Exception):", first), err  # words, not exception names


def test_non_manifold_mesh_loads(tmp_path, capsys, monkeypatch):
    shutil.copy(CORPUS / "nonmanifold.obj", tmp_path / "n.obj")
    (tmp_path / "s.place").write_text(SCENE.format(name="n.obj"))
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "check", "s.place")
    assert code == 0, err
