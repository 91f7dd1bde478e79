"""A keyed camera or light moves what POV-Ray renders, never the placed meshes: the paths are
sketched on the camera's image at frame 0, so every frame places through that camera.
Checked against still scenes written by hand (frame k's camera and lights as literals, the path
sketched in a second camera fixed at frame 0's values) and POV-Ray's own renders."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.animate.frames import render_frames
from scenec.compile import compile_scene
from scenec.imagecmp import read_pixels
from scenec.lang.resolve import load_scene
from scenec.render import render
from tests.helpers import run_cli

SCENE = """\
image   {{ width 160 height 120 }}
{cameras}
light   {{ location <-10, 14, -8>  {color} }}
{animate}
solid floor  {{ plane {{ size 80 }}  pigment <0.85, 0.82, 0.76> }}
solid stairs {{ stairs {{ steps 5  width 2.4  depth 0.55  rise 0.3 }}  translate <-0.2, 0, 0> }}
model snake  {{ snake {{ length 2.4  radius 0.11 }}  pigment <0.25, 0.55, 0.2> }}
path climb {{ {sketched} fractions <0.12, 0.88> <0.3, 0.8> <0.42, 0.66> <0.5, 0.56> <0.58, 0.43> }}
place snake along climb {{ samples 64 9  lattice 32 4 2  span 0.02 0.6 }}
"""
FIXED = "look_at <0.9, 0.55, 0.2>  angle 55"
KEYED_CAMERA = f"camera {{ location <-4.2, 3.4, -5.2> at 0, <-1.2, 4.6, -6.0> at 2  {FIXED} }}"
KEYED_COLOR = "color <1, 1, 1> at 0, <1, 0.5, 0.3> at 2"
FRAMES = 3


def _frame_values(k: int):
    """Frame k's camera location and light colour by hand: two keys, a straight line."""
    t = k / 2.0
    location = (-4.2 + 3.0 * t, 3.4 + 1.2 * t, -5.2 - 0.8 * t)
    return location, (1.0, 1.0 - 0.5 * t, 1.0 - 0.7 * t)


def _vec(v) -> str:
    return "<" + ", ".join(repr(float(c)) for c in v) + ">"


def _write(folder, name, **parts):
    path = folder / f"{name}.place"
    path.write_text(SCENE.format(**{"sketched": "", "animate": "", **parts}))
    return path


def _still(folder, k: int):
    """Frame k as a still: the view's camera and colour at frame k written out; the path
    sketched in `camera sketch`, frame 0's camera (the one the animation places through)."""
    location, color = _frame_values(k)
    cameras = (f"camera view {{ location {_vec(location)}  {FIXED} }}\n"
               f"camera sketch {{ location <-4.2, 3.4, -5.2>  {FIXED} }}")
    return _write(folder, f"still{k}", cameras=cameras, color=f"color {_vec(color)}",
                  sketched="camera sketch")


def _body(data: bytes) -> bytes:
    """A generated .inc less its header comments (they name the scene file and line)."""
    lines = data.split(b"\n")
    return b"\n".join(line for line in lines if not line.startswith(b"//"))


@pytest.fixture(scope="module")
def animated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("view")
    path = _write(tmp, "view", cameras=KEYED_CAMERA, color=KEYED_COLOR,
                  animate=f"animate {{ frames {FRAMES} }}")
    result = compile_scene(load_scene(path), tmp / "out", path.name)
    return tmp, path, result


def test_a_keyed_view_leaves_the_placed_meshes_as_frame_0_places_them(animated):
    tmp, _, result = animated
    out = tmp / "out"
    names = sorted(p.name for p in out.iterdir())
    # the placement does not change: one include, no per-frame meshes; the view is per frame
    assert "snake_along_climb.inc" in names
    assert not [n for n in names if n.startswith("snake_along_climb.f")]
    assert [n for n in names if n.startswith("view.view.f")] == [
        f"view.view.f{k:03d}.inc" for k in range(FRAMES)]
    assert result.report["animation"]["changing"] == {}
    # and its bytes are those of a still scene placed through frame 0's camera, whichever
    # camera renders that still (here frame 2's)
    still = _still(tmp, 2)
    compile_scene(load_scene(still), tmp / "still2", still.name)
    for name in ("snake_along_climb.inc", "floor.inc", "stairs.inc"):
        assert _body((out / name).read_bytes()) == _body((tmp / "still2" / name).read_bytes())


def test_the_view_files_hold_each_frames_camera_and_light(animated):
    tmp, _, _ = animated
    for k in range(FRAMES):
        text = (tmp / "out" / f"view.view.f{k:03d}.inc").read_text()
        location, color = _frame_values(k)
        got = [float(x) for x in text.split("location <")[1].split(">")[0].split(",")]
        np.testing.assert_allclose(got, location, atol=1e-8)
        rgb = [float(x) for x in text.split("color rgb <")[1].split(">")[0].split(",")]
        np.testing.assert_allclose(rgb, color, atol=1e-8)
    pov = (tmp / "out" / "view.pov").read_text()
    assert '#include "view.view.inc"' in pov and "camera {" not in pov and "light_source" not in pov


@pytest.mark.povray
def test_povray_renders_each_frame_from_its_own_camera(animated, tmp_path):
    tmp, _, result = animated
    out = tmp / "out"
    frames = render_frames(result.pov, out, "view", FRAMES, 4.0, 160, 120, report=result.report)
    pixels = [read_pixels(p) for p in frames.pngs]
    for k in range(FRAMES):
        still = _still(tmp_path, k)
        compiled = compile_scene(load_scene(still), tmp_path / f"s{k}", still.name)
        render(compiled.pov, tmp_path / f"s{k}.png", 160, 120)
        # the same pixels as the still scene with frame k's view written out by hand
        assert np.array_equal(pixels[k], read_pixels(tmp_path / f"s{k}.png")), k
    # the view really moves: most pixels differ between the first and last frames
    moved = np.abs(pixels[0].astype(float) - pixels[-1].astype(float)).max(axis=-1) > 0.05
    assert moved.mean() > 0.3
    # `scenec render` without --frames shows frame 0
    render(result.pov, tmp_path / "plain.png", 160, 120)
    assert np.array_equal(read_pixels(tmp_path / "plain.png"), pixels[0])


@pytest.mark.povray
def test_only_frames_whose_view_changed_render_again(tmp_path, capsys, rendered):

    def run(camera: str, color: str = ""):
        path = _write(tmp_path, "cached", cameras=f"camera {{ {camera}  {FIXED} }}", color=color,
                      animate="animate { frames 4 }")
        rendered.clear()
        code, _, err = run_cli(capsys, "render", path, "--frames", "--width", 48, "--outdir",
                               tmp_path / "b", "-q")
        assert code == 0, err
        return sorted(rendered)

    held = "location <-4.2, 3.4, -5.2> at 0, <-4.2, 3.4, -5.2> at 1"
    assert run(f"{held}, <-1.2, 4.6, -6.0> at 3") == [0, 1, 2, 3]
    assert run(f"{held}, <-1.2, 4.6, -6.0> at 3") == []  # nothing changed
    # the last key moves: frames 2 and 3 see another camera, 0 and 1 the same one
    assert run(f"{held}, <-2.0, 4.0, -6.0> at 3") == [2, 3]
    # a light keyed from frame 2 on: frames 0 and 1 hold its first key, as before
    assert run(f"{held}, <-2.0, 4.0, -6.0> at 3", "color <1, 1, 1> at 2, <1, 0.5, 0.5> at 3") == [3]


def test_each_frame_carries_its_own_view_file_to_the_cluster(animated):
    """What a Dask task carries (cluster.frame_inputs): the still files once, and per frame its
    own view file, counted in the frame's digest under the dispatcher's name."""
    from scenec.animate.cluster import frame_digest, frame_inputs, frame_picks

    tmp, _, result = animated
    out = tmp / "out"
    still, own = frame_inputs(out, result.report, FRAMES)
    picks = frame_picks(result.report)
    assert "view.view.inc" in still and not [n for n in still if n.startswith("view.view.f")]
    for k in range(FRAMES):
        name = f"view.view.f{k:03d}.inc"
        assert own[k] == {name: (out / name).read_bytes()} and picks[name] == "view.view.inc"
    # the digest follows the view's bytes: another camera at frame 2 is another frame
    digest = frame_digest(still, own[2], "view.pov", 2, FRAMES, 160, 120, True, picks)
    moved = {n: data.replace(b"location <", b"location <1", 1) for n, data in own[2].items()}
    assert frame_digest(still, moved, "view.pov", 2, FRAMES, 160, 120, True, picks) != digest
    assert frame_digest(still, dict(own[2]), "view.pov", 2, FRAMES, 160, 120, True, picks) == digest
