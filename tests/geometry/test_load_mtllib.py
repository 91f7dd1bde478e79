"""load.missing_material_files: the MTL files an OBJ names at the start of a line, not beside it."""

from __future__ import annotations

from scenec.geometry.load import missing_material_files


def test_named_at_line_starts_only(tmp_path):
    (tmp_path / "here.mtl").write_text("newmtl a\nKd 1 0 0\n")
    obj = tmp_path / "m.obj"
    obj.write_bytes(b"# a comment naming mtllib gone.mtl is not a statement\n"
                    b"mtllib here.mtl away.mtl\r\nv 0 0 0\nv 1 0 0\nv 0 1 0\nmtllib  far.mtl\nf 1 2 3\n")
    assert missing_material_files(obj) == ["away.mtl", "far.mtl"]
    plain = tmp_path / "p.obj"
    plain.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert missing_material_files(plain) == []
    assert missing_material_files(tmp_path / "none.obj") == []
