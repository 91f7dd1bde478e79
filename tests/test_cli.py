"""The command line: exit codes, outputs, and that failure leaves nothing behind."""

from __future__ import annotations

import io
import json
import os
import re
import sys
from pathlib import Path

import pytest

import scenec
from scenec import cli
from scenec.progress import Progress, Task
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
    # the keys that take values at frames say so; choices do not
    marked = {line.split()[0] for line in out.splitlines() if line.endswith("[keyable]")}
    assert {"location", "samples", "neighborhood", "tolerance", "color"} <= marked
    assert not marked & {"volume", "solid", "orthographic", "direction", "pigment"}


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


# --- progress, --verbose, --quiet (issue 12) ---------------------------------------------------

SNAKE = """
image  { width 160 height 120 }
camera { location <-3, 3, -5>  look_at <1, 0, 0>  angle 55 }
light  { location <-5, 8, -5> }
solid floor { plane { size 20 } }
model snake { snake { length 2  radius 0.1  rings 32  segments 8 } }
path  crawl { fractions <0.2, 0.7> <0.5, 0.6> <0.8, 0.65> }
place snake along crawl { samples 48 5 }
"""

BAR_MARKS = ("\r", "%|", "█", "stage/s", "\x1b[")


@pytest.fixture
def placed_scene(tmp_path) -> Path:
    path = tmp_path / "snake.place"
    path.write_text(SNAKE)
    return path


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal, as a user's is."""

    def isatty(self) -> bool:
        return True


def test_no_bar_when_stderr_is_not_a_terminal(placed_scene, capsys, tmp_path, monkeypatch):
    monkeypatch.setattr("scenec.progress.DELAY", 0.0)  # a bar would show at once on a terminal
    code, out, err = run_cli(capsys, "compile", placed_scene, "-o", tmp_path / "out")
    assert code == 0, err
    assert "scenec: placing snake_along_crawl (1/1)" in err
    for mark in BAR_MARKS:
        assert mark not in err + out, repr(mark)


def test_a_terminal_gets_a_bar_per_stage(placed_scene, tmp_path, monkeypatch):
    monkeypatch.setattr("scenec.progress.DELAY", 0.0)
    monkeypatch.setattr("scenec.progress.REDRAW", 0.0)  # every step drawn
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["compile", str(placed_scene), "-o", str(tmp_path / "out")]) == 0
    err = terminal.getvalue()
    # the placement's bar counts its stages, names the one running and ends full
    assert re.search(r"place snake_along_crawl: +\d+%\|.*\| 1/1[01] \[.*stage/s, contact\]", err), err
    assert re.search(r"place snake_along_crawl: 100%\|.*\| 1[01]/1[01] ", err)
    assert re.search(r"  clearance: +\d+%\|", err) and re.search(r"emit: 100%\|.*\| 2/2 ", err)
    assert "scenec: placing snake_along_crawl (1/1)\n" in err  # a message is a line of its own
    assert err.endswith("report.json in " + err.rsplit("report.json in ", 1)[1])  # bars cleared first


def test_a_bar_waits_a_second(placed_scene, tmp_path, monkeypatch):
    """Work under the delay draws nothing even on a terminal (compiling this scene takes less
    than the 60 s set here)."""
    monkeypatch.setattr("scenec.progress.DELAY", 60.0)
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["compile", str(placed_scene), "-o", str(tmp_path / "out")]) == 0
    assert not any(mark in terminal.getvalue() for mark in BAR_MARKS)


def test_quiet_draws_no_bar_even_on_a_terminal(placed_scene, tmp_path, monkeypatch):
    monkeypatch.setattr("scenec.progress.DELAY", 0.0)
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["compile", str(placed_scene), "-o", str(tmp_path / "out"), "-q"]) == 0
    assert terminal.getvalue() == ""


def test_verbose_lists_every_stage_with_its_seconds(placed_scene, capsys, tmp_path):
    out_dir = tmp_path / "out"
    code, _, err = run_cli(capsys, "compile", placed_scene, "-o", out_dir, "--verbose")
    assert code == 0, err
    printed = dict(re.findall(r"^scenec: (.+?) +(\d+\.\d{3}) s$", err, flags=re.M))
    report = json.loads((out_dir / "report.json").read_text())
    stages = report["placements"]["snake_along_crawl"]["seconds"]
    assert {"contact", "clearance", "refine", "deform"} <= set(stages)
    for stage, seconds in stages.items():  # the very timings report.json keeps
        shown = float(printed.pop(f"place snake_along_crawl: {stage}"))
        assert abs(shown - seconds) <= 6e-4  # %.3f of the same number
    assert set(printed) == {"load (parse, resolve, build shapes)", "ray-cast scene (Embree)",
                            "emit (mesh2 text)", "write files"}
    code, _, err = run_cli(capsys, "compile", placed_scene, "-o", out_dir)
    assert code == 0 and not re.search(r"^scenec: place .* s$", err, flags=re.M)  # not without -v


def test_quiet_and_verbose_exclude_each_other(scene, capsys):
    code, _, err = run_cli(capsys, "compile", scene, "-q", "-v")
    assert code == 2 and "not allowed with" in err


def test_quiet_prints_nothing_on_success_not_even_warnings(scene, capsys, tmp_path):
    odd = tmp_path / "cube.txt"  # a scene not named .place: a warning
    odd.write_text(SCENE)
    code, _, err = run_cli(capsys, "check", odd)
    assert code == 0 and "warning: " in err and "does not end in .place" in err
    for argv in (["check", odd], ["compile", odd, "-o", tmp_path / "c"],
                 ["preview", odd, "-o", tmp_path / "p.png"]):
        code, out, err = run_cli(capsys, *argv, "-q")
        assert (code, out, err) == (0, "", ""), argv


def test_quiet_still_prints_errors(scene, capsys, tmp_path):
    scene.write_text(SCENE.replace("size 10", "size ten"))
    code, out, err = run_cli(capsys, "compile", scene, "-q", "-o", tmp_path / "out")
    assert code == 1 and out == "" and "cube.place:5:" in err and "error" in err


def test_quiet_export_prints_nothing(placed_scene, capsys, tmp_path):
    code, out, err = run_cli(capsys, "export", placed_scene, "-q", "-o", tmp_path / "x")
    assert (code, out, err) == (0, "", "")
    assert (tmp_path / "x" / "snake_along_crawl.obj").stat().st_size > 0


@pytest.mark.povray
def test_render_quiet_prints_nothing_and_verbose_times_povray(scene, capsys, tmp_path):
    png = tmp_path / "cube.png"
    code, out, err = run_cli(capsys, "render", scene, "-q", "-o", png, "--outdir", tmp_path / "b")
    assert (code, out, err) == (0, "", "") and png.stat().st_size > 0
    code, out, err = run_cli(capsys, "render", scene, "-v", "-o", png, "--outdir", tmp_path / "b")
    assert code == 0 and str(png) in out
    assert re.search(r"^scenec: render \(POV-Ray\) +\d+\.\d{3} s$", err, flags=re.M), err


@pytest.mark.povray
def test_a_render_past_its_timeout_is_killed_and_leaves_nothing(scene, tmp_path):
    from scenec.compile import compile_scene
    from scenec.lang.resolve import load_scene
    from scenec.render import PovrayError, render

    result = compile_scene(load_scene(scene), tmp_path / "b", "cube.place")
    out = tmp_path / "png"
    out.mkdir()
    with pytest.raises(PovrayError, match="took longer than 0.001 s"):
        render(result.pov, out / "x.png", 4000, 3000, timeout=0.001)
    assert list(out.iterdir()) == []


class _Recorder(Progress):
    """A Progress that keeps what it is told: tasks as [label, total, steps, stages]."""

    follows_steps = True

    def __init__(self):
        self.tasks: list[list] = []

    def task(self, label, total=None, unit="step"):
        record = [label, total, 0, []]
        self.tasks.append(record)
        recorder = self

        class _Counted(Task):
            def advance(self, n=1, stage=None):
                assert n >= 0 and recorder.tasks
                record[2] += n
                record[3].append(stage)
        return _Counted()


@pytest.mark.povray
def test_render_progress_counts_povrays_own_pixels(scene, capsys, tmp_path):
    """The render's task is fed by POV-Ray's "Rendered N of M pixels" lines: its steps add up
    to the image's pixel count, and the picture is the one rendered without following it."""
    from scenec.compile import compile_scene
    from scenec.imagecmp import read_pixels
    from scenec.lang.resolve import Overrides, load_scene
    from scenec.render import render

    result = compile_scene(load_scene(scene, Overrides(96, 72, None)), tmp_path / "b", "cube.place")
    recorder = _Recorder()
    render(result.pov, tmp_path / "a.png", 96, 72, antialias=False, progress=recorder)
    assert [t[:3] for t in recorder.tasks] == [["render 96x72", 96 * 72, 96 * 72]]
    phases = [p for p in recorder.tasks[0][3] if p]  # what the bar says povray is doing
    assert phases[0] == "parsing" and phases[-1] == "tracing" and set(phases) == {"parsing", "tracing"}
    render(result.pov, tmp_path / "c.png", 96, 72, antialias=False)
    assert (read_pixels(tmp_path / "a.png") == read_pixels(tmp_path / "c.png")).all()


@pytest.mark.povray
def test_a_terminal_gets_the_render_bar(scene, tmp_path, monkeypatch):
    monkeypatch.setattr("scenec.progress.DELAY", 0.0)
    monkeypatch.setattr("scenec.progress.REDRAW", 0.0)
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert cli.main(["render", str(scene), "--width", "96", "--height", "72", "--no-antialias",
                     "-o", str(tmp_path / "a.png"), "--outdir", str(tmp_path / "b")]) == 0
    assert re.search(r"render 96x72: 100%\|.*\| 6\.91k/6\.91k \[", terminal.getvalue())


STEP = "solid step { box { corner1 <-0.5, 0, -2>  corner2 <0.8, 0.25, 2> } }\n"


@pytest.mark.parametrize("springs", [False, True])
def test_placement_progress_counts_its_stages(placed_scene, springs):
    """The core's progress for one placement: a task over its stages that names each in turn
    and ends full, and a task per counted stage (report.json's names and counts)."""
    from scenec.compile import compile_scene
    from scenec.lang.resolve import Overrides, load_scene

    if springs:  # over a step, so the springs solver has work; no refine stage
        placed_scene.write_text(STEP + SNAKE.replace(
            "samples 48 5", "samples 48 5  springs { stiffness 4 }  refine { method off }"))
    recorder = _Recorder()
    result = compile_scene(load_scene(placed_scene, Overrides(None, None, None)),
                           placed_scene.parent / "out", "snake.place", progress=recorder)
    report = result.report["placements"]["snake_along_crawl"]
    place, *inner = recorder.tasks
    stages = list(report["seconds"])  # in the order they ran
    assert place[:3] == ["place snake_along_crawl", len(stages), len(stages)]
    assert place[3] == stages + [""]  # the first named before it runs, then each next one
    by_label = {t[0]: t for t in inner}
    if report["springs"]:
        assert by_label["  springs"][2] == report["springs"]["iterations"] > 0
        assert "  refine" not in by_label and "refine" not in stages
    else:
        assert by_label["  refine"][2] == report["refine"]["rounds"]
    lifts, lifted = by_label["  clearance"][2], report["contact"]["control_points_lifted"]
    assert lifts <= by_label["  clearance"][1] and (lifts >= 1 or lifted == 0)
    incs = sum(1 for f in result.files if f.suffix == ".inc")  # one per object written
    assert by_label["emit"][1:3] == [incs, incs] == [3 if springs else 2] * 2


# --- the demo and the README's gallery (issue 12) ----------------------------------------------

ROOT = Path(__file__).resolve().parent.parent


def test_the_demo_is_a_placement_named_alike_everywhere():
    """`./run demo`, docs/pictures.py and the README's opening picture are one scene, and that
    scene places a deformable model on terrain."""
    import importlib.util

    from scenec.imagecmp import read_pixels
    from scenec.lang.resolve import load_scene

    run = (ROOT / "run").read_text()
    demo = re.search(r'^  demo\)\n    setup\n    "\$VENV/bin/scenec" render (\S+) "\$@"$', run, re.M)[1]
    spec = importlib.util.spec_from_file_location("pictures", ROOT / "docs" / "pictures.py")
    pictures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pictures)
    assert pictures.DEMO == demo
    name = Path(demo).stem
    assert f"./run demo    compile and render the demo scene ({demo}" in run
    readme = (ROOT / "README.md").read_text()
    assert re.search(r"!\[[^]]*\]\(([^)]*)\)", readme)[1] == "docs/demo.png"  # it opens with it
    assert f"render {demo} -> build/{name}/{name}.png" in readme
    scene = load_scene(ROOT / demo)
    assert scene.placements and scene.solids
    assert read_pixels(ROOT / "docs" / "demo.png").shape == (scene.height, scene.width, 3)


def test_the_gallery_has_every_example_scene_at_640x480():
    from scenec.imagecmp import read_pixels

    readme = (ROOT / "README.md").read_text()
    names = sorted(p.stem for p in (ROOT / "scenes").glob("*.place"))
    assert sorted(p.stem for p in (ROOT / "docs" / "gallery").glob("*.png")) == names
    for name in names:
        png = ROOT / "docs" / "gallery" / f"{name}.png"
        assert read_pixels(png).shape == (480, 640, 3), name
        assert png.stat().st_size < 150_000, name
        assert f"(docs/gallery/{name}.png)" in readme or f'src="docs/gallery/{name}.png"' in readme
