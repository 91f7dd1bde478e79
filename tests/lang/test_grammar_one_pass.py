"""The grammar parses a whole scene in one LALR pass: the error recovery (parse piece by piece)
is for files with syntax errors only. A `solid` after `background <...>` once lexed as NAME
there (LALR merged the end of background's vector with a key's), so every such file was parsed
three times over, silently."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenec.lang import parse

SCENES = sorted((Path(__file__).resolve().parents[2] / "scenes").glob("*.place"))


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_every_example_scene_parses_in_one_pass(scene):
    tree = parse._parser().parse(scene.read_text())  # raises on any syntax error
    assert tree.children


def test_statement_words_after_background_and_as_keys():
    text = ('background <0.1, 0.2, 0.3>\nsolid s { box { } }\nbackground <1, 1, 1>\n'
            'camera c { location <0, 1, -5> }\nbackground <1, 1, 1> pov "sphere { 0, 1 }"\n'
            'place m along p { width 0.5 solid yes }\npath p { camera c pixels <1, 2> <3, 4> }\n')
    kinds = [node.data for node in parse._parser().parse(text).children]
    assert kinds == ["background", "solid", "background", "camera", "background", "pov", "place",
                     "path"]
    statements = parse.parse_text(text, "t.place")
    assert statements[0].value.value == (0.1, 0.2, 0.3)  # still a vector value in the AST
    assert [s.kind for s in statements][:2] == ["background", "solid"]
