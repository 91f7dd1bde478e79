"""The grammar's LALR tables cached by lark (scenec.lang.parse._parser): a parser loaded from the
cache parses every example scene to the same tree as one built from place.lark, and a stale or
broken cache file is rebuilt."""

from __future__ import annotations

from pathlib import Path

import pytest
from lark import Lark

from scenec.lang import parse

SCENES = sorted((Path(__file__).resolve().parents[2] / "scenes").glob("*.place"))


@pytest.fixture
def cache_file(tmp_path, monkeypatch):
    path = tmp_path / "place.lark.cache"
    monkeypatch.setattr(parse, "_parser_cache", lambda: str(path))
    parse._parser.cache_clear()
    yield path
    monkeypatch.undo()
    parse._parser.cache_clear()


def _fresh() -> Lark:
    return Lark(parse.grammar_text(), parser="lalr", propagate_positions=True,
                maybe_placeholders=False)


def test_a_cached_parser_parses_as_a_fresh_one(cache_file, monkeypatch):
    parse._parser()
    assert cache_file.stat().st_size > 0
    parse._parser.cache_clear()

    def no_build(self):
        raise AssertionError("built the LALR tables although the cache holds them")

    monkeypatch.setattr(Lark, "_build_parser", no_build)
    cached = parse._parser()
    monkeypatch.undo()
    assert cached.grammar is not None  # tests/fuzz generates sentences from it
    texts = [scene.read_text() for scene in SCENES]
    with_cached = [parse.parse_recovering(text) for text in texts]
    fresh = _fresh()
    monkeypatch.setattr(parse, "_parser", lambda: fresh)
    assert [parse.parse_recovering(text) for text in texts] == with_cached
    assert all(statements and not errors for statements, errors, _ in with_cached)


def test_a_broken_cache_file_is_rebuilt(cache_file):
    cache_file.write_bytes(b"not a lark cache\n\x80\x04garbage")
    text = "camera { location <0, 1, -5> look_at <0, 0, 0> }"
    assert parse._parser().parse(text) == _fresh().parse(text)
    assert len(cache_file.read_bytes()) > 1000  # rewritten with the tables
