"""The import direction: scenec.spline knows nothing of the rest of scenec and does no I/O."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SPLINE = Path(__file__).resolve().parent.parent / "scenec" / "spline"
IO_MODULES = {"os", "pathlib", "io", "sys", "shutil", "glob", "tempfile", "subprocess", "socket",
              "pickle", "json", "csv", "logging", "urllib", "requests", "h5py"}
IO_CALLS = {"open", "print", "input"}


def _problems(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level > 1:  # from .. import x: the parent package, outside scenec.spline
                found.append(f"line {node.lineno}: relative import from {'.' * node.level}")
                continue
            names = [] if node.level == 1 else [node.module or ""]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            if node.func.id in IO_CALLS:
                found.append(f"line {node.lineno}: calls {node.func.id}()")
            continue
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if top == "scenec" and not (name == "scenec.spline" or name.startswith("scenec.spline.")):
                found.append(f"line {node.lineno}: imports {name}")
            if top in IO_MODULES:
                found.append(f"line {node.lineno}: imports I/O module {name}")
    return found


SOURCES = sorted(SPLINE.glob("*.py"))


def test_spline_package_found():
    assert {"basis.py", "trivariate.py", "compose.py"} <= {p.name for p in SOURCES}


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_spline_imports_nothing_of_scenec_and_does_no_io(path):
    assert _problems(path) == [], f"{path.name}: {_problems(path)}"


@pytest.mark.parametrize(
    ("source", "expected"),
    [("from .. import ir", "relative import"), ("import scenec.lang", "imports scenec.lang"),
     ("from scenec.geometry import mesh", "imports scenec.geometry"), ("import os", "I/O"),
     ("from pathlib import Path", "I/O"), ("x = open('f')", "open()"),
     ("from . import basis", None), ("from scenec.spline import knots", None)],
)
def test_checker_catches_violations(tmp_path, source, expected):
    path = tmp_path / "module.py"
    path.write_text(source + "\n")
    problems = _problems(path)
    if expected is None:
        assert problems == []
    else:
        assert any(expected in p for p in problems), problems
