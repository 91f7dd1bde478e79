"""The .pov scene's blocks name the .place lines they came from, and POV-Ray's own messages
(errors and warnings, in the .pov or in an included file) come back at those lines."""

from __future__ import annotations

import re
import shutil

import pytest

from scenec.compile import compile_scene
from scenec.lang.errors import SceneError
from scenec.lang.resolve import load_scene
from scenec.render import PovrayError, render

SCENE = """\
image  { width 80 height 60 }
camera { location <0, 2, -5>  look_at <0, 0.5, 0>  angle 50 }
light  { location <-5, 8, -5> }
background <0.2, 0.3, 0.4>
solid floor { plane { size 10 } pigment <0.8, 0.8, 0.8> }
pov "#declare Mine = texture { pigment { color rgb <1, 0, 0> } }"
    "// looks like a marker: s.place:1"
    "global_settings { max_trace_level 6 }"
solid ball { sphere { center <0, 1, 0>  radius 0.5 }  texture "Mine" }
pov_include "extra.inc"
"""
EXTRA = b"// extra\nsphere { <1, 0.3, 0>, 0.3 pigment { color rgb 1 } }\n"


def _compile(tmp_path, text=SCENE, extra=EXTRA):
    path = tmp_path / "s.place"
    path.write_text(text)
    (tmp_path / "extra.inc").write_bytes(extra)
    scene = load_scene(path)
    return scene, compile_scene(scene, tmp_path / "out", "s.place")


def test_every_block_follows_a_comment_naming_its_line(tmp_path):
    scene, result = _compile(tmp_path)
    lines = result.pov.read_text().splitlines()
    source = SCENE.splitlines()
    words = {"camera": "camera", "light": "light", "background": "background",
             "solid `floor`": "solid floor", "solid `ball`'s texture": "solid ball",
             "solid `ball`": "solid ball", "`pov` text": "pov", "file `extra.inc`": "pov_include"}
    seen = set()
    for block in result.sources.blocks:
        marker = re.fullmatch(r"// s\.place:(\d+)", lines[block.first - 1])
        assert marker, (block, lines[block.first - 1])
        line = int(marker[1])
        assert line == block.loc.line
        assert source[line - 1].startswith(words[block.what]), (block.what, source[line - 1])
        seen.add(block.what)
    assert seen == set(words)
    # the .pov's lines of the `pov` statement are its strings, each mapped to its own string
    (raw,) = [b for b in result.sources.blocks if b.what == "`pov` text"]
    for i, string_loc in enumerate(scene.raw[0].line_locs):
        generated = raw.first + 1 + i
        assert result.sources.locate("s.pov", generated)[1] == string_loc
        assert f'"{lines[generated - 1]}"' in source[string_loc.line - 1]
    # the template's own lines belong to no block
    assert result.sources.locate("s.pov", lines.index("global_settings {") + 1) is None


def test_pov_include_is_copied_into_the_output_folder(tmp_path):
    _, result = _compile(tmp_path)
    assert (tmp_path / "out" / "extra.inc").read_bytes() == EXTRA
    assert '#include "extra.inc"' in result.pov.read_text().splitlines()


@pytest.mark.povray
def test_the_output_folder_renders_on_its_own(tmp_path):
    """Nothing outside the folder is needed: it renders after being moved, the scene gone."""
    _, result = _compile(tmp_path)
    moved = shutil.copytree(tmp_path / "out", tmp_path / "elsewhere", symlinks=False)
    (tmp_path / "s.place").unlink()
    (tmp_path / "extra.inc").unlink()
    assert render(moved / "s.pov", tmp_path / "x.png", 40, 30).png.exists()


@pytest.mark.povray
def test_an_error_in_pov_text_is_reported_at_its_string(tmp_path):
    text = SCENE.replace('"global_settings { max_trace_level 6 }"',
                         '"global_settings { max_trace_levle 6 }"')
    _, result = _compile(tmp_path, text)
    with pytest.raises(SceneError) as caught:
        render(result.pov, tmp_path / "x.png", 40, 30, sources=result.sources)
    (d, *_) = caught.value.diagnostics
    assert (d.loc.line, d.loc.col) == (8, 5)  # the third string of the `pov` statement
    assert d.message.startswith("povray: Parse Error:") and "max_trace_levle" in d.message
    note = re.fullmatch(r"generated (\S+):(\d+)", d.note)
    assert note and "max_trace_levle" in result.pov.read_text().splitlines()[int(note[2]) - 1]
    assert not (tmp_path / "x.png").exists()
    formatted = caught.value.format()
    assert '    "global_settings { max_trace_levle 6 }"' in formatted  # the line and a caret
    assert "\n        ^~~~" in formatted


@pytest.mark.povray
def test_an_error_in_an_included_file_is_reported_at_its_pov_include(tmp_path):
    _, result = _compile(tmp_path, extra=EXTRA.replace(b"pigment", b"pigmnet"))
    with pytest.raises(SceneError) as caught:
        render(result.pov, tmp_path / "x.png", 40, 30, sources=result.sources)
    (d, *_) = caught.value.diagnostics
    assert (d.loc.line, d.loc.col) == (10, 1) and "pigmnet" in d.message
    assert re.fullmatch(r"in \S+extra\.inc:2, scenec's copy of the file `extra\.inc`", d.note)


@pytest.mark.povray
def test_povray_warnings_come_back_located(tmp_path):
    text = SCENE.replace('"// looks like a marker: s.place:1"', '"#undef Nothing_declared"')
    _, result = _compile(tmp_path, text)
    rendered = render(result.pov, tmp_path / "x.png", 40, 30, sources=result.sources)
    (warning,) = [w for w in rendered.warnings if "undef" in w]
    assert warning.startswith(f"{tmp_path / 's.place'}:7:5: warning: povray: Parse Warning: "
                              "Attempt to undef")


@pytest.mark.povray
def test_without_a_source_map_a_failure_is_povrays(tmp_path):
    text = SCENE.replace('"global_settings { max_trace_level 6 }"', '"global_settings { oops }"')
    _, result = _compile(tmp_path, text)
    with pytest.raises(PovrayError, match=r"s\.pov:\d+: povray: Parse Error"):
        render(result.pov, tmp_path / "x.png", 40, 30)


def test_raw_textures_are_located_at_their_strings(tmp_path):
    """A placement's texture is its own `texture` string, else its model's."""
    path = tmp_path / "t.place"
    path.write_text('camera { location <0, 2, -5> }\n'
                    'model m { snake { } texture "pigment { rgb 1 }" }\n'
                    'path p { pixels <1, 1> <50, 60> }\npath q { pixels <1, 1> <50, 60> }\n'
                    'place m along p { }\nplace m along q { texture "pigment { rgb 0 }" }\n')
    locs = load_scene(path).texture_locs
    assert {k: (v.line, v.col) for k, v in locs.items()} == {
        "m": (2, 29), "m_along_p": (2, 29), "m_along_q": (6, 27)}


@pytest.mark.povray
def test_radiosity_fog_and_area_lights_pass_through_without_warnings(tmp_path):
    """What issue 12 asked to reach: a second global_settings (POV-Ray merges it with the
    template's), radiosity, fog and an area light, parsed by POV-Ray with no warning."""
    text = SCENE.split("pov ")[0] + (
        'pov "global_settings { radiosity { count 20 recursion_limit 1 } }"\n'
        'pov "fog { distance 20 color rgb <0.7, 0.7, 0.8> }"\n'
        'pov "light_source { <2, 6, -3> color rgb 1 area_light <1, 0, 0>, <0, 0, 1>, 3, 3"\n'
        '    "  adaptive 1 circular orient }"\n')
    _, result = _compile(tmp_path, text)
    pov = result.pov.read_text()
    assert "radiosity { count 20" in pov and "area_light <1, 0, 0>" in pov
    rendered = render(result.pov, tmp_path / "x.png", 24, 18, sources=result.sources)
    assert rendered.warnings == ()


def test_open_braces_ignore_strings_and_comments():
    from scenec.lang.resolve import open_braces

    assert open_braces('sphere { 0, 1 } #debug "{{" // {\n/* { */') == 0
    assert open_braces("light_source { <0, 1, 0> color rgb 1") == 1
    assert open_braces("}") == -1


@pytest.mark.povray
def test_an_unclosed_brace_in_pov_text_is_blamed_not_the_text_after_it(tmp_path):
    """POV-Ray notices the missing `}` only in the object line scenec wrote after it: the
    error goes to the `pov` text that left the block open (warned about when compiling)."""
    text = SCENE.replace('"global_settings { max_trace_level 6 }"', '"sphere { 0, 1 pigment { rgb 1 }"')
    scene, result = _compile(tmp_path, text)
    assert any("has 1 more `{` than `}`" in w.message for w in scene.warnings)
    with pytest.raises(SceneError) as caught:
        render(result.pov, tmp_path / "x.png", 40, 30, sources=result.sources)
    (d, *_) = caught.value.diagnostics
    assert (d.loc.line, d.loc.col) == (6, 1) and "leaves 1 `{` open" in d.hint
    assert d.note.startswith("POV-Ray stopped at generated")
