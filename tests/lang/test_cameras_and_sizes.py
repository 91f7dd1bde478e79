"""Named cameras, the camera a path was sketched in, render sizes that keep the scene's own
`image` size for placement, and `pov` statements, as the resolver reads them (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.lang.errors import SceneError
from scenec.lang.parse import parse_text
from scenec.lang.resolve import OverrideError, Overrides, load_scene, render_size
from tests.helpers import run_cli

SCENE = """\
image  { width 320 height 240 }
camera front { location <0, 2, -5>  look_at <0, 0.5, 0>  angle 50 }
camera top   { location <0, 9, 0>  sky <0, 0, 1>  angle 40  orthographic }
light  { location <-5, 8, -5> }
solid floor { plane { size 10 } }
path a { pixels <10, 200> <300, 180> }
path b { camera top  fractions <0.1, 0.5> <0.9, 0.5> }
pov "fog { distance 9 color rgb 0.5 }"
    "#declare scenec_user = \\"a \\\\ b\\";"
"""


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "s.place"
    path.write_text(SCENE)
    return path


def test_paths_name_their_camera_and_the_first_renders(scene_file):
    scene = load_scene(scene_file)
    paths = {p.name: p for p in scene.paths}
    assert [c.name for c in scene.cameras] == ["front", "top"]
    assert scene.camera_name == "front" and scene.camera.location == (0.0, 2.0, -5.0)
    assert paths["a"].camera == "front" and paths["b"].camera == "top"
    assert scene.sketch_camera(paths["b"]).orthographic
    assert scene.sketch_camera(paths["a"]) is scene.camera
    other = load_scene(scene_file, Overrides(camera="top"))
    assert other.camera_name == "top" and other.camera.orthographic
    # the sketch cameras do not change with the rendering camera
    assert other.sketch_camera({p.name: p for p in other.paths}["a"]).location == (0.0, 2.0, -5.0)


def test_an_unnamed_camera_is_default(tmp_path):
    path = tmp_path / "s.place"
    path.write_text("camera { location <0, 2, -5> }\ncamera side { location <5, 2, 0> }\n"
                    "path p { camera side  pixels <1, 1> <30, 40> }\n")
    scene = load_scene(path, Overrides(camera="default"))
    assert scene.camera_name == "default" and scene.paths[0].camera == "side"


def test_unknown_render_camera_is_a_usage_error(scene_file, capsys):
    with pytest.raises(OverrideError, match="no camera named `topp`"):
        load_scene(scene_file, Overrides(camera="topp"))
    code, _, err = run_cli(capsys, "check", scene_file, "--camera", "topp")
    assert code == 2, err
    assert "scenec: error: --camera topp: the scene has no camera named `topp`" in err
    assert "hint: did you mean `top`?" in err and f"`front` ({scene_file}:2:1)" in err


@pytest.mark.parametrize(("image", "asked", "size"), [
    ((320, 240), (800, None), (800, 600)),
    ((320, 240), (None, 120), (160, 120)),
    ((320, 240), (1280, 960), (1280, 960)),
    ((320, 240), (801, None), (801, 601)),  # rounded
    ((640, 480), (801, 601), (801, 601)),  # the rounded aspect
    ((200, 100), (None, None), (200, 100)),
])
def test_render_size_keeps_the_aspect_ratio(image, asked, size):
    assert render_size(image, *asked) == size


@pytest.mark.parametrize(("image", "asked", "message"), [
    ((320, 240), (800, 800), "does not keep the scene's aspect ratio 4:3"),
    ((1, 100), (16384, None), "over the limit"),
    ((640, 480), (801, 600), "aspect ratio 4:3"),
])
def test_render_size_refuses_another_aspect(image, asked, message):
    with pytest.raises(OverrideError, match=message):
        render_size(image, *asked)


def test_another_aspect_on_the_command_line_exits_2(scene_file, capsys):
    code, _, err = run_cli(capsys, "check", scene_file, "--width", "800", "--height", "800")
    assert code == 2, err
    assert "aspect ratio 4:3 (its image is 320x240)" in err and "--width 800 makes 800x600" in err


def test_paths_stay_in_the_image_size_at_any_render_size(scene_file):
    """`pixels` and `fractions` are in the `image` size; the render size scales the picture."""
    base = load_scene(scene_file)
    for size in ((160, 120), (1280, 960), (None, 480)):
        scene = load_scene(scene_file, Overrides(*size))
        assert scene.image_size == (320, 240)
        for p, q in zip(base.paths, scene.paths, strict=True):
            np.testing.assert_array_equal(p.pixels, q.pixels)
        assert [c.camera for c in scene.cameras] == [c.camera for c in base.cameras]
    assert load_scene(scene_file, Overrides(None, 480)).width == 640
    np.testing.assert_array_equal(base.paths[1].pixels, [[32, 120], [288, 120]])


def test_a_point_outside_the_image_is_an_error_at_any_render_size(tmp_path):
    path = tmp_path / "s.place"
    path.write_text("image { width 320 height 240 }\ncamera { location <0, 2, -5> }\n"
                    "path p { pixels <10, 10> <400, 100> }\n")
    with pytest.raises(SceneError, match="point 2 of path `p` is outside the 320x240 image"):
        load_scene(path, Overrides(1280, 960))


def test_pov_text_is_kept_verbatim_with_its_lines(scene_file):
    scene = load_scene(scene_file)
    (raw,) = scene.raw
    assert raw.text == 'fog { distance 9 color rgb 0.5 }\n#declare scenec_user = "a \\ b";'
    assert [(loc.line, loc.col) for loc in raw.line_locs] == [(8, 5), (9, 5)]


def test_keys_spelled_like_statements_parse_after_a_vector():
    """After a vector the parser also accepts a new statement (background's vector ends one):
    `solid` and `camera` there are still keys, and statements after `background` still parse."""
    (st,) = parse_text("place a along b { pigment <1, 0, 0> solid yes }")
    assert [i.key for i in st.items] == ["pigment", "solid"]
    (st,) = parse_text("path p { pixels <1, 2> <3, 4> camera top }")
    assert [i.key for i in st.items] == ["pixels", "camera", "top"]
    kinds = [s.kind for s in parse_text("background <1, 1, 1> solid a { box { } }\n"
                                        "background <1, 1, 1> camera top { }\n"
                                        "background <1, 1, 1> pov \"x\" pov_include \"y.inc\"")]
    assert kinds == ["background", "solid", "background", "camera", "background", "pov",
                     "pov_include"]


def test_statement_locations_after_a_syntax_error(tmp_path, capsys):
    """Statements parsed again after an error keep their own lines (they were shifted twice)."""
    path = tmp_path / "s.place"
    path.write_text("camera { location <0, 2, -5> }\nlight { location <1, 1 1> }\n\n\n"
                    "solid s { box { } }\nlight { }\n")
    code, _, err = run_cli(capsys, "check", path)
    assert code == 1
    assert f"{path}:2:" in err and f"{path}:6:1: error: light needs `location`" in err
