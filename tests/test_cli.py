"""The command line: exit codes, outputs, and that failure leaves nothing behind."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import scenec
from scenec import cli
from tests.helpers import files_under, run_cli

SCENE = """
image  { width 160 height 120 }
camera { location <0, 2, -5>  look_at <0, 0.5, 0>  angle 50 }
light  { location <-5, 8, -5> }
solid floor { plane { size 10 } pigment <0.8, 0.8, 0.8> }
solid cube  { box { corner1 <-0.5, 0, -0.5>  corner2 <0.5, 1, 0.5> } rotate <0, 30, 0> }
"""


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "cube.place"
    path.write_text(SCENE)
    return path


def test_version(capsys):
    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"scenec {scenec.__version__}"


def test_usage_error_exits_2(capsys):
    code, _, err = run_cli(capsys, "compile")
    assert code == 2 and "scene" in err
    code, _, err = run_cli(capsys, "render", "x.place", "--width", "0")
    assert code == 2 and "--width" in err


def test_help_documents_exit_codes(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    for line in ("0   success", "1   the scene has errors", "2   wrong command-line usage",
                 "3   povray is missing or failed", "70  internal error"):
        assert line in out


def test_check_writes_nothing(scene, capsys, tmp_path):
    before = files_under(tmp_path)
    code, _, err = run_cli(capsys, "check", scene)
    assert code == 0, err
    assert "2 solids" in err
    assert files_under(tmp_path) == before


def test_compile_writes_pov_and_includes(scene, capsys, tmp_path):
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "compile", scene, "-o", out)
    assert code == 0, err
    assert [p.name for p in files_under(out)] == ["cube.inc", "cube.pov", "floor.inc", "report.json"]


def test_compile_is_byte_identical(scene, capsys, tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    assert run_cli(capsys, "compile", scene, "-o", first)[0] == 0
    assert run_cli(capsys, "compile", scene, "-o", second)[0] == 0
    for a in files_under(first):
        if a.name == "report.json":  # holds timings
            continue
        assert a.read_bytes() == (second / a.name).read_bytes(), a.name


def test_missing_scene_file_exits_1(capsys, tmp_path):
    code, _, err = run_cli(capsys, "compile", tmp_path / "nope.place")
    assert code == 1 and "no such file" in err and "Traceback" not in err


def test_scene_error_keeps_previous_output(scene, capsys, tmp_path):
    """A failed compile neither deletes nor half-overwrites the last good output."""
    out = tmp_path / "out"
    assert run_cli(capsys, "compile", scene, "-o", out)[0] == 0
    before = {p: p.read_bytes() for p in files_under(out)}
    scene.write_text(SCENE.replace("size 10", "size ten"))
    code, _, err = run_cli(capsys, "compile", scene, "-o", out)
    assert code == 1 and "cube.place:5:" in err
    assert {p: p.read_bytes() for p in files_under(out)} == before


def test_internal_error_is_one_line_and_exit_70(scene, capsys, monkeypatch, tmp_path):
    def boom(*args, **kwargs):
        raise RuntimeError("kaboom")

    monkeypatch.chdir(tmp_path)  # the default output folder build/ is relative: keep it out of the tree

    monkeypatch.setattr("scenec.compile.compile_scene", boom)
    code, _, err = run_cli(capsys, "compile", scene)
    assert code == cli.EXIT_INTERNAL == 70
    assert err.strip().splitlines()[-1] == (
        "scenec: internal error: RuntimeError: kaboom (rerun with --traceback)")
    assert "Traceback" not in err
    code, _, err = run_cli(capsys, "--traceback", "compile", scene)
    assert code == 70 and "Traceback" in err and "kaboom" in err


def test_missing_povray_exits_3(scene, capsys, monkeypatch, tmp_path):
    monkeypatch.setattr("shutil.which", lambda name: None)
    monkeypatch.chdir(tmp_path)  # the default output folder build/ is relative: keep it out of the tree
    code, _, err = run_cli(capsys, "render", scene, "-o", tmp_path / "x.png")
    assert code == 3 and "povray" in err and "apt-get install -y povray" in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.povray
def test_render_writes_png_of_requested_size(scene, capsys, tmp_path):
    from scenec.imagecmp import read_pixels

    png = tmp_path / "cube.png"
    code, out, err = run_cli(capsys, "render", scene, "-o", png, "--outdir", tmp_path / "b",
                             "--width", "80", "--height", "60")
    assert code == 0, err
    assert str(png) in out
    pixels = read_pixels(png)
    assert pixels.shape == (60, 80, 3)
    # no temporary file anywhere; the only hidden entry is the compiled sets of `b` (emit/files.py)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [".b.sets"]
    assert sorted(p.name for p in (tmp_path / ".b.sets").iterdir())[0] == "lock"
    assert len(list((tmp_path / ".b.sets").iterdir())) == 2


@pytest.mark.povray
def test_povray_error_in_a_texture_is_located_at_its_string(scene, capsys, tmp_path):
    """POV-Ray's error at a line of the generated .pov is reported at the solid's raw texture
    string (exit 1: the scene's to fix), with the generated file and line as a note."""
    scene.write_text(SCENE.replace("<0.8, 0.8, 0.8>", "<0.8, 0.8, 0.8>\n  texture \"pigment { colr }\""))
    code, _, err = run_cli(capsys, "render", scene, "-o", tmp_path / "x.png", "--outdir", tmp_path / "b")
    assert code == 1, err
    assert f"{scene}:6:11: error: povray: Parse Error:" in err and "colr" in err
    assert '      texture "pigment { colr }" }\n' + " " * 14 + "^" + "~" * 17 + "\n" in err
    note = re.search(r"note: generated (\S+\.pov):(\d+)", err)
    assert note, err
    generated = Path(note[1]).read_text().splitlines()
    assert "colr" in generated[int(note[2]) - 1]  # the line POV-Ray named holds the bad text
    assert generated[int(note[2]) - 2] == f"// {scene.name}:5"
    assert not (tmp_path / "x.png").exists()


def test_keys_lists_every_block_with_defaults(capsys):
    code, out, _ = run_cli(capsys, "keys")
    assert code == 0
    for block in ("camera:", "place:", "springs (in place):", "refine (in place):", "shape teapot:",
                  "shape snake (model):"):
        assert block in out.splitlines(), block
    assert any(line.split()[:1] == ["look_at"] and "default <0, 0, 0>" in line
               for line in out.splitlines())
    assert any(line.split()[:1] == ["bending"] and "default 0" in line for line in out.splitlines())


def test_bytes_do_not_depend_on_how_the_scene_path_is_typed(scene, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(scene.parent)
    outs = [tmp_path / "a", tmp_path / "b"]
    assert run_cli(capsys, "compile", scene.resolve(), "-o", outs[0])[0] == 0
    assert run_cli(capsys, "compile", scene.name, "-o", outs[1])[0] == 0
    for name in ("cube.pov", "floor.inc", "cube.inc"):
        a, b = ((o / name).read_bytes() for o in outs)
        assert a == b and str(tmp_path).encode() not in a


@pytest.mark.parametrize(("args", "reason"), [
    (["compile", "-o", "FILE"], "is a file, not a folder"),
    (["render", "-o", "DIR"], "it is a folder"),
    (["compile", "-o", "RO/out"], "read-only"),
])
def test_output_paths_are_checked_before_any_work(scene, capsys, tmp_path, monkeypatch, args, reason):
    if os.geteuid() == 0 and "RO" in args[-1]:
        pytest.skip("root writes into read-only folders")
    (tmp_path / "FILE").write_text("x")
    (tmp_path / "DIR").mkdir()
    (tmp_path / "RO").mkdir(mode=0o500)
    monkeypatch.setattr("scenec.lang.resolve.load_scene", lambda *a: pytest.fail("did the work"))
    argv = [args[0], scene, args[1], tmp_path / args[2]]
    code, _, err = run_cli(capsys, *argv)
    assert code == 1 and reason in err and str(tmp_path / args[2]) in err, err


def test_povray_options_get_a_hint(scene, capsys):
    code, _, err = run_cli(capsys, "render", scene, "+W800")
    assert code == 2 and "--width" in err


def test_missing_scene_file_names_it_without_the_include_hint(capsys, tmp_path):
    code, _, err = run_cli(capsys, "check", tmp_path / "nope.place")
    assert code == 1 and "no such file" in err and "nope.place" in err
    assert "include" not in err


PLACED = """
image  { width 320 height 240 }
camera front { location <-2, 3, -5>  look_at <0.5, 0.3, 0>  angle 50 }
camera top   { location <0.5, 8, 0>  look_at <0.5, 0, 0>  sky <0, 0, 1>  angle 60  orthographic }
light  { location <-5, 8, -5> }
solid floor { plane { size 12 } }
solid step  { box { corner1 <0, 0, -1>  corner2 <1, 0.3, 1> } }
model worm  { snake { length 2.5  radius 0.1 } }
path p { pixels <60, 190> <150, 150> <230, 120> <290, 110> }
path q { camera top  pixels <60, 100> <160, 130> <260, 110> }
place worm along p { width 9 px  samples 64 9 }
place worm along q { samples 64 9 }
"""


def _compiled(capsys, scene: Path, out: Path, *args: str) -> dict[str, bytes]:
    code, _, err = run_cli(capsys, "compile", scene, "-o", out, *args)
    assert code == 0, err
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.suffix in (".inc", ".pov")}


def test_geometry_does_not_depend_on_the_render_size(capsys, tmp_path):
    """Paths sketched in `pixels` (and a `px` width) of the scene's 320x240 image: the .inc
    files, and the .pov, are the same bytes at 160x120, 320x240 and 1280x960."""
    scene = tmp_path / "placed.place"
    scene.write_text(PLACED)
    sizes = [("--width", "160", "--height", "120"), (), ("--width", "1280", "--height", "960"),
             ("--height", "960")]
    sets = [_compiled(capsys, scene, tmp_path / f"out{i}", *size) for i, size in enumerate(sizes)]
    assert sorted(sets[0]) == ["floor.inc", "placed.pov", "step.inc", "worm_along_p.inc",
                               "worm_along_q.inc"]
    for other in sets[1:]:
        assert other == sets[0]


def test_inc_files_do_not_depend_on_the_rendering_camera(capsys, tmp_path):
    scene = tmp_path / "placed.place"
    scene.write_text(PLACED)
    front = _compiled(capsys, scene, tmp_path / "a")
    top = _compiled(capsys, scene, tmp_path / "b", "--camera", "top")
    assert {k: v for k, v in front.items() if k.endswith(".inc")} == {
        k: v for k, v in top.items() if k.endswith(".inc")}
    assert b"  orthographic\n" in top["placed.pov"] and b"orthographic" not in front["placed.pov"]


@pytest.mark.povray
def test_width_alone_keeps_the_aspect_ratio(scene, capsys, tmp_path):
    from scenec.imagecmp import read_pixels

    png = tmp_path / "w.png"
    code, _, err = run_cli(capsys, "render", scene, "-o", png, "--outdir", tmp_path / "b",
                           "--width", "80")
    assert code == 0, err
    assert "rendering 80x60" in err and read_pixels(png).shape == (60, 80, 3)
    code, _, err = run_cli(capsys, "render", scene, "-o", png, "--outdir", tmp_path / "b",
                           "--width", "80", "--height", "80")
    assert code == 2 and "does not keep the scene's aspect ratio 4:3" in err


def test_an_animation_places_paths_through_their_own_camera(capsys, tmp_path):
    """Frames are placed like a still scene: the .inc files do not depend on which camera
    renders (an animation once placed every path through the rendering camera)."""
    scene = tmp_path / "placed.place"
    scene.write_text(PLACED.replace("image ", "animate { frames 2 }\nimage ", 1)
                     .replace("place worm along p { width 9 px  samples 64 9 }\n", ""))
    front = _compiled(capsys, scene, tmp_path / "a")
    top = _compiled(capsys, scene, tmp_path / "b", "--camera", "top")
    assert "worm_along_q.inc" in front
    assert {k: v for k, v in front.items() if k.endswith(".inc")} == {
        k: v for k, v in top.items() if k.endswith(".inc")}
