"""Malformed scenes as data files: each `tests/lang/cases/*.place` starts with the diagnostics
it must produce (`// expect: FILE:LINE:COL: error: MESSAGE` and `// hint: TEXT` lines, matched as
prefixes in order); `// only: compile` marks errors found by the placement stage, which
`scenec check` does not run. Every case must exit 1, print no traceback and write no file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.helpers import files_under, run_cli

CASES = sorted((Path(__file__).parent / "cases").glob("*.place"))


def _expectations(case: Path) -> tuple[list[str], list[str]]:
    head = case.read_text().splitlines()
    expects = [m[1] for line in head if (m := re.match(r"// expect: (.*)", line))]
    hints = [m[1].strip() for line in head if (m := re.match(r"// hint: (.*)", line))]
    return expects, [h for h in hints if h]


def _runs(case: Path) -> list[str]:
    only = re.search(r"^// only: (\w+)", case.read_text(), re.M)
    return [only[1]] if only else ["check", "compile"]


RUNS = [(case, command) for case in CASES for command in _runs(case)]


@pytest.mark.parametrize(("case", "command"), RUNS, ids=[f"{c}-{k.stem}" for k, c in RUNS])
def test_error_case(case, command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(case.parent)
    out = tmp_path / "out"
    args = [command, case.name] + (["-o", out] if command == "compile" else [])
    code, stdout, stderr = run_cli(capsys, *args)
    assert code == 1, stderr
    assert "Traceback" not in stderr
    expects, hints = _expectations(case)
    assert expects, f"{case.name} declares no expected diagnostics"
    located = [line for line in stderr.splitlines() if re.match(r"\S+\.place:\d+:\d+: ", line)]
    for want in expects:
        assert any(line.startswith(want) for line in located), f"missing `{want}` in:\n{stderr}"
    for hint in hints:
        assert f"hint: {hint}" in stderr, stderr
    # every located error shows the line and a caret under the column it names
    lines = stderr.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"\S+\.place:(\d+):(\d+): error: ", line)
        if m:
            source = case.read_text().splitlines()[int(m[1]) - 1]
            assert lines[i + 1] == "    " + source.rstrip().expandtabs(1)
            assert lines[i + 2].index("^") == 4 + int(m[2]) - 1
    assert not out.exists() or files_under(out) == []
