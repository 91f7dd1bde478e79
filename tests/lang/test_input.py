"""Files that are not plain UTF-8 scenes, plausibility warnings and named limits (issue 13)."""

from __future__ import annotations

import re

import pytest

from scenec.lang import limits
from scenec.lang.errors import SceneError
from scenec.lang.parse import MAX_NESTING, decode, parse_text, statement_spans
from tests.helpers import run_cli

GOOD = b"camera { location <0, 2, -5> }\nlight { location <1, 5, -5> }\n"


def _check(tmp_path, capsys, data: bytes, *args: str) -> tuple[int, str]:
    path = tmp_path / "s.place"
    path.write_bytes(data)
    code, _, err = run_cli(capsys, "check", path, *args)
    return code, err


def test_bom_and_crlf_are_accepted(tmp_path, capsys):
    assert _check(tmp_path, capsys, b"\xef\xbb\xbf" + GOOD)[0] == 0
    assert _check(tmp_path, capsys, GOOD.replace(b"\n", b"\r\n"))[0] == 0


def test_invalid_utf8_is_located_at_the_byte(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, GOOD + b"light { location <1, \xe9 2, 3> }\n")
    assert code == 1
    assert err.splitlines()[0].endswith("s.place:3:22: error: byte 0xE9 is not UTF-8 text")


def test_utf16_is_named(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, GOOD.decode().encode("utf-16"))
    assert code == 1 and "s.place:1:1: error: the file is UTF-16 text" in err


def test_decode_keeps_positions():
    assert decode(b"\xef\xbb\xbfab\ncd", "f") == "ab\ncd"
    with pytest.raises(SceneError) as exc:
        decode(b"ab\ncd\xff", "f")
    loc = exc.value.diagnostics[0].loc
    assert (loc.line, loc.col) == (2, 3)


def test_deep_nesting_is_an_error_not_a_crash():
    text = "place a along b { " + "springs { " * (MAX_NESTING + 5) + "}" * (MAX_NESTING + 5) + " }"
    with pytest.raises(SceneError) as exc:
        parse_text(text, "f")
    assert f"nested more than {MAX_NESTING} deep" in exc.value.diagnostics[0].message
    # the place block is depth 1, so the first too deep is the (MAX_NESTING - 1)th springs block
    assert exc.value.diagnostics[0].loc.col == len("place a along b { ") + 10 * (MAX_NESTING - 1) + 9


def test_statement_spans_split_at_statements_outside_blocks():
    text = 'camera { location <0, 0, 0> } /* solid x */ background <1, 1, 1>\nplace a along b { solid yes }'
    spans = [text[a:b].strip() for a, b in statement_spans(text)]
    assert spans == ["camera { location <0, 0, 0> }", "background <1, 1, 1>",
                     "place a along b { solid yes }"]


def test_twenty_errors_at_most(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, b"light { ] }\n" * 50)
    assert code == 1
    assert len(re.findall(r"^\S*s\.place:\d+:9: error: unexpected character", err, re.M)) == 20
    assert "stopped after 20 errors" in err


@pytest.mark.parametrize(("line", "warning"), [
    (b"camera { location <0, 2, -5> angle 1.2 }", ("s.place:1:30: warning: camera `angle 1.2` is a "
     "very narrow view; angles are in degrees")),
    (b"camera { location <0, 2, -5> }\nlight { location <1, 5, -5> color <255, 255, 255> }",
     "s.place:2:35: warning: light colour <255, 255, 255> looks like 0-255 values"),
])
def test_plausibility_warnings(tmp_path, capsys, line, warning):
    code, err = _check(tmp_path, capsys, line + b"\nlight { location <1, 1, 1> }\n")
    assert code == 0 and warning in err, err


def test_radians_hint_gives_degrees(tmp_path, capsys):
    _, err = _check(tmp_path, capsys, b"camera { location <0, 2, -5> angle 1 }\n" + GOOD[31:])
    assert "`angle 57.3`" in err


def test_memory_budget_refuses_with_the_estimate(tmp_path, capsys):
    scene = GOOD + b"solid big { plane { divisions 2000 } }\n"
    code, err = _check(tmp_path, capsys, scene, "--memory", "512M")
    assert code == 1
    need = limits.BYTES_PER_SOLID_TRIANGLE * 2 * 2000**2
    assert f"needs about {limits.gigabytes(need)}" in err and "budget is 512 MB" in err
    assert re.match(r"\S+s\.place:3:13: error: ", err)
    assert _check(tmp_path, capsys, scene.replace(b"2000", b"100"), "--memory", "512M")[0] == 0
    # the hint names a budget that admits the scene (it said `--memory 8G` whatever was needed)
    flag = re.search(r"`--memory (\d+G)`", err).group(1)
    assert limits.parse_memory(flag) >= need and limits.parse_memory(flag) - need < 1 << 30
    assert _check(tmp_path, capsys, scene, "--memory", flag)[0] == 0


@pytest.mark.parametrize(("text", "bytes_"), [("4G", 4 << 30), ("512M", 512 << 20), ("1.5g", 3 << 29),
                                              ("1000", 1000), ("2GB", 2 << 30)])
def test_parse_memory(text, bytes_):
    assert limits.parse_memory(text) == bytes_


def test_bad_memory_is_a_usage_error(tmp_path, capsys):
    assert _check(tmp_path, capsys, GOOD, "--memory", "lots")[0] == 2
