"""The per-frame compile against independent references: frame k of an animation is the
still scene compiled with frame k's values written out by hand (closed-form interpolation);
unchanged objects are placed and written once; POV-Ray picks each frame's mesh itself."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from scenec.animate import compile as anim_compile
from scenec.compile import compile_scene
from scenec.imagecmp import compare, read_pixels
from scenec.lang.resolve import load_scene

SCENE = """\
image   {{ width 160 height 120 }}
camera  {{ location <-4.2, 3.4, -5.2>  look_at <0.9, 0.55, 0.2>  angle 55 }}
light   {{ location <-10, 14, -8> }}
{animate}
solid floor  {{ plane {{ size 80 }}  pigment <0.85, 0.82, 0.76> }}
solid stairs {{ stairs {{ steps 5  width 2.4  depth 0.55  rise 0.3 }}  translate <-0.2, 0, 0> }}
model snake  {{ snake {{ length 2.4  radius 0.11 }}  pigment <0.25, 0.55, 0.2> }}
model mat    {{ rug {{ }} }}
path climb {{ fractions <0.12, 0.88> <0.3, 0.8> <0.42, 0.66> <0.5, 0.56> <0.58, 0.43> <0.63, 0.36> }}
path flat  {{ fractions <0.7, 0.9> <0.95, 0.85> }}
place snake along climb {{ samples 64 9  lattice 32 4 2  {snake} }}
place mat along flat {{ samples 32 9 }}
"""
KEYED = "span 0.02 0.5 at 0, 0.5 0.98 at 3  height 0.2 at 0, 0.3 at 3"
FRAMES = 4


def _write(tmp_path, name, animate, snake):
    path = tmp_path / f"{name}.place"
    path.write_text(SCENE.format(animate=animate, snake=snake))
    return path


def _expected(k: int) -> tuple[float, float, float]:
    """Frame k's span and height by hand: two keys, so a straight line from frame 0 to 3."""
    t = k / 3.0
    return 0.02 + 0.48 * t, 0.5 + 0.48 * t, 0.2 + 0.1 * t


def _still(tmp_path, k: int):
    u0, u1, h = _expected(k)
    path = _write(tmp_path, f"still{k}", "", f"span {u0!r} {u1!r}  height {h!r}")
    return path, compile_scene(load_scene(path), tmp_path / f"still{k}", path.name)


def _vertices(inc: str) -> np.ndarray:
    block = re.search(r"vertex_vectors \{\s*\d+,(.*?)\}", inc, re.S)[1]
    return np.array(re.findall(r"-?[\d.e+-]+", block), dtype=float).reshape(-1, 3)


@pytest.fixture(scope="module")
def animated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("anim")
    path = _write(tmp, "anim", f"animate {{ frames {FRAMES} fps 4 }}", KEYED)
    scene = load_scene(path)
    result = compile_scene(scene, tmp / "out", path.name)
    again = compile_scene(load_scene(path), tmp / "again", path.name)
    return tmp, path, scene, result, again


def test_frame_k_equals_a_still_compile_with_frame_k_values(animated, tmp_path):
    tmp, _, scene, _, _ = animated
    static, frames, _ = anim_compile.place_frames(scene)
    for k in (1, 3):
        _, still = _still(tmp_path, k)
        want = still.placed[0]
        got = frames[0][k]
        assert got.span == pytest.approx(_expected(k)[:2], abs=1e-12)
        np.testing.assert_array_equal(got.mesh.faces, want.mesh.faces)
        np.testing.assert_allclose(got.mesh.vertices, want.mesh.vertices, atol=1e-9)
        # and as written: the frame's include holds the still include's numbers
        inc = (tmp / "out" / f"snake_along_climb.f00{k}.inc").read_text()
        still_inc = (tmp_path / f"still{k}" / "snake_along_climb.inc").read_text()
        np.testing.assert_allclose(_vertices(inc), _vertices(still_inc), atol=1e-6)
    assert static[0] is None and static[1] is not None  # the keyed snake moves; the mat does not


def test_unchanged_objects_are_written_once(animated, tmp_path):
    tmp, _, _, result, _ = animated
    names = sorted(p.name for p in (tmp / "out").iterdir())
    assert names == ["anim.ini", "anim.pov", "floor.inc", "mat_along_flat.inc", "report.json",
                     "snake_along_climb.f000.inc", "snake_along_climb.f001.inc",
                     "snake_along_climb.f002.inc", "snake_along_climb.f003.inc",
                     "snake_along_climb.inc", "stairs.inc"]
    # the unchanged ones are byte for byte what a still compile of frame 0 writes, past the
    # two header lines that name the scene file
    _still(tmp_path, 0)
    for name in ("floor.inc", "stairs.inc", "mat_along_flat.inc"):
        ours = (tmp / "out" / name).read_bytes().split(b"\n", 2)
        still = (tmp_path / "still0" / name).read_bytes().split(b"\n", 2)
        assert ours[2] == still[2] and len(ours[2]) > 1000, name
    dispatcher = (tmp / "out" / "snake_along_climb.inc").read_text()
    assert dispatcher.count("#include") == FRAMES and "#switch (frame_number)" in dispatcher


def test_held_frames_share_one_computation_and_file(tmp_path, monkeypatch):
    from scenec.place import stage

    calls = []
    real = stage.place_one
    monkeypatch.setattr(stage, "place_one", lambda *a, **kw: calls.append(a[2].name) or real(*a, **kw))
    path = _write(tmp_path, "hold", "animate { frames 4 }", "span 0.02 0.5 at 0, 0.3 0.8 at 1")
    compile_scene(load_scene(path), tmp_path / "out", path.name)
    assert sorted(calls) == ["mat_along_flat", "snake_along_climb", "snake_along_climb"]
    incs = sorted(p.name for p in (tmp_path / "out").glob("snake_along_climb.f*.inc"))
    assert incs == ["snake_along_climb.f000.inc", "snake_along_climb.f001.inc"]
    dispatcher = (tmp_path / "out" / "snake_along_climb.inc").read_text()
    assert '#range (1, 3) #include "snake_along_climb.f001.inc"' in dispatcher


def test_recompiling_gives_identical_bytes(animated):
    tmp, _, _, result, again = animated
    names = sorted(p.name for p in result.files if p.suffix in (".pov", ".inc", ".ini"))
    assert names == sorted(p.name for p in again.files if p.suffix in (".pov", ".inc", ".ini"))
    for name in names:
        assert (tmp / "out" / name).read_bytes() == (tmp / "again" / name).read_bytes(), name


@pytest.mark.povray
def test_povray_renders_the_ini_by_hand_and_each_frame_matches_its_still(animated, tmp_path):
    from scenec.animate.frames import render_frame
    from scenec.render import render

    tmp, _, _, _, _ = animated
    out = tmp_path / "byhand"
    shutil.copytree(tmp / "out", out)
    proc = subprocess.run(["povray", "anim.ini", "+W40", "+H30"], cwd=out, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    by_hand = [out / f"anim{k}.png" for k in range(FRAMES)]
    assert all(p.exists() for p in by_hand)
    assert not np.array_equal(read_pixels(by_hand[0]), read_pixels(by_hand[3]))  # it moves
    for k in (0, 3):
        ours = render_frame(out / "anim.pov", tmp_path / f"f{k}.png", k, FRAMES, 40, 30)
        assert ours == ()
        assert np.array_equal(read_pixels(tmp_path / f"f{k}.png"), read_pixels(by_hand[k]))
        _still(tmp_path, k)
        still = render(tmp_path / f"still{k}" / f"still{k}.pov", tmp_path / f"s{k}.png", 40, 30).png
        outcome = compare(tmp_path / f"f{k}.png", still)
        assert outcome.ok, outcome.reason
