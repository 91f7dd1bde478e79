"""The fast slice of the fuzz harness (issue 13): bad input never crashes, hangs or eats memory.

Each case runs through `scenec.cli.main` in one guarded worker process (runner.py) and must end
with exit 0 or 1, no traceback, every error line located `file:line:col`, under 10 s and 1 GB,
and no library warning. `./run fuzz N` runs N cases and prints the table; the `slow` test here (SCENEC_SLOW=1)
runs more of them.
"""

from __future__ import annotations

import os
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.lark import from_lark

from scenec.lang.parse import _parser
from tests.fuzz.generate import (
    WORDS,
    absurd_cases,
    grammar_cases,
    mixed_cases,
    mutation_cases,
    special_cases,
    vocabulary,
)
from tests.fuzz.runner import Case, Outcome, failures, run_cases, table
from tests.helpers import run_cli


def _assert_clean(outcomes: list[Outcome]) -> None:
    bad = failures(outcomes)
    assert not bad, table(outcomes) + "\n" + "\n".join(bad)


def test_verdicts_catch_what_they_name():
    """The classifier itself: each failure class is recognised (so the slice can fail)."""
    case = Case("x", b"")
    assert Outcome(case, 70, "scenec: internal error: boom", 0.1, 10).verdicts() == ["exit70"]
    assert Outcome(case, 1, "scenec: error: no camera", 0.1, 10).verdicts() == ["unlocated"]
    assert Outcome(case, 1, "a.place:1:2: error: x\n  hint: y", 0.1, 10).verdicts() == []
    assert Outcome(case, 0, "", 11.0, 10).verdicts() == ["slow"]
    assert Outcome(case, 0, "", 1.0, 2000).verdicts() == ["memory"]
    assert "warning" in Outcome(case, 0, "x.py:3: RuntimeWarning: overflow", 1, 1).verdicts()
    assert "traceback" in Outcome(case, 70, "Traceback (most recent call last):", 1, 1).verdicts()


def test_fast_slice():
    """~500 cases: the special files, the issue's absurd values (compiled), and random
    schema-aware scenes and mutations of every example scene (checked, a few compiled)."""
    cases = mixed_cases(seed=13, n=500, compile_fraction=0.04)
    assert len(cases) == 500
    assert {c.name.split("-")[0] for c in cases} == {"special", "absurd", "grammar", "mutation"}
    outcomes = run_cases(cases)
    print(table(outcomes))
    _assert_clean(outcomes)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("SCENEC_SLOW"), reason="set SCENEC_SLOW=1 to run")
def test_big_slice():
    cases = list(grammar_cases(101, 1500)) + list(mutation_cases(102, 1500))
    cases += [Case(c.name, c.text, "compile") for c in list(grammar_cases(103, 200))]
    outcomes = run_cases(special_cases() + absurd_cases() + cases)
    print(table(outcomes))
    _assert_clean(outcomes)


def _terminals() -> dict:
    """Strategies for the grammar's regex terminals, drawn from the language's own words."""
    names = st.sampled_from(vocabulary()) | st.from_regex(r"\A[a-z_][a-z0-9_]{0,8}\Z")
    numbers = st.sampled_from(["0", "1", "-2.5", "1e309", "400.5", "0.001", "3", "64", "1e5"])
    return {
        "NAME": names,
        "WORD": st.sampled_from(WORDS),
        "SIGNED_NUMBER": numbers,
        "STRING": st.sampled_from(['"x.obj"', '""', '"pigment { rgb 1 }"']),
    }


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(text=from_lark(_parser(), explicit=_terminals()))
def test_grammar_sentences_check_cleanly(text, tmp_path_factory, capsys):
    """Sentences of place.lark itself (hypothesis' lark strategy): parse and check end in 0 or
    a located exit 1, never exit 70."""
    path = tmp_path_factory.mktemp("g") / "g.place"
    path.write_text(text)
    code, _, err = run_cli(capsys, "check", path)
    assert code in (0, 1), err
    for line in err.splitlines():
        if re.search(r"(^|: )error: ", line):
            assert re.match(r"\S+\.place:\d+:\d+: error: ", line), err
