"""scenec.emit._text: compiled `%.9g` / `%d` rows against Python's own formatting (every test
runs twice: the compiled layout, and the small-array path that lets Python's `%` lay it out)."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.emit import _text
from scenec.emit._text import float_rows, int_rows


@pytest.fixture(autouse=True, params=["compiled", "small"])
def path(request, monkeypatch):
    """SMALL 0: every array goes to the compiled layout; huge: every array to Python's `%`
    (SERVED_SMALL too: the ahead-of-time build's threshold)."""
    for name in ("SMALL", "SERVED_SMALL"):
        monkeypatch.setattr(_text, name, 0 if request.param == "compiled" else 1 << 62)
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


def python_rows(array: np.ndarray, fmt: str) -> str:
    """The reference: Python's `%` over every number, rows joined as the mesh2 writer does."""
    return ",\n".join("  <" + ",".join(fmt % x for x in row) + ">" for row in array.tolist())


EDGE = [0.0, -0.0, 1.0, -1.0, 0.1, 1e-4, 9.99999999e-5, 1e-5, 123456789.0, 123456789.5,
        999999999.5, 999999999.4, 1e9, 1e-9, 5e-324, 2.5e-310, 1e308, -1.7976931348623157e308,
        0.5, 0.125, 1.25e-7, 0.000123456785, 100000000.0, 12345.6789, 2.0**-30, 3.0**40,
        1e22, 1e23, 1e-22, 1e-23, 6.123233995736766e-17, 0.30000000000000004]


def test_edge_values_match_python():
    values = np.array(EDGE + [-x for x in EDGE] + [0.0] * (-len(EDGE) * 2 % 3)).reshape(-1, 3)
    assert float_rows(values) == python_rows(values, "%.9g")


@pytest.mark.parametrize("scale", [1e-12, 1e-3, 1.0, 1e4, 1e12])
def test_random_values_match_python(rng, scale):
    values = rng.normal(size=(3000, 3)) * scale * 10.0 ** rng.integers(-3, 4, size=(3000, 3))
    assert float_rows(values) == python_rows(values, "%.9g")


def test_near_ties_match_python(rng):
    # nine significant digits and a five in the tenth: the values closest to rounding ties
    digits = rng.integers(10**8, 10**9, size=6000) * 10 + 5
    values = (digits * 10.0 ** rng.integers(-20, 10, size=6000).astype(float)).reshape(-1, 3)
    assert float_rows(values) == python_rows(values, "%.9g")


def test_float32_rounded_values_match_python(rng):
    values = rng.normal(size=(3000, 3)).astype(np.float32).astype(np.float64)
    assert float_rows(values) == python_rows(values, "%.9g")


def test_int_rows_match_python(rng):
    faces = rng.integers(-(10**12), 10**12, size=(500, 3))
    faces[0] = [0, 9, 10]
    assert int_rows(faces) == python_rows(faces, "%d")
    assert int_rows(np.zeros((0, 3), dtype=np.int64)) == ""


def test_non_finite_is_refused():
    with pytest.raises(ValueError, match="finite"):
        float_rows(np.array([[0.0, np.nan, 1.0]]))


@pytest.mark.parametrize("rows", [1, 36, 37, 38, 1000])
def test_rows_in_pieces_are_the_whole_text(rng, rows, monkeypatch):
    """Rows (what a compile writes, a piece at a time) joined: the text of all rows at once
    as Python's `%` writes it, for pieces of 37 rows (one, several, a ragged last one), with
    the per-block `prepare` (normals made unit) and mesh2's texture tags."""
    monkeypatch.setattr(_text, "PIECE_ROWS", 37)
    normals = rng.normal(size=(rows, 3)) * 10.0 ** rng.integers(-3, 3, size=(rows, 1))
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    pieces = list(_text.Rows(_text.float_rows_bytes, normals,
                             prepare=lambda a: a / np.linalg.norm(a, axis=1, keepdims=True)))
    assert len(pieces) == 2 * -(-rows // 37) - 1  # the pieces and the `,\n` between them
    assert b"".join(pieces).decode() == python_rows(unit, "%.9g")
    faces = rng.integers(0, 10**6, size=(rows, 3))
    tags = rng.integers(-1, 3, size=rows)
    tagged = bytes(_text.Rows(_text.int_rows_tagged_bytes, faces, tags=tags)).decode()
    expected = ",\n".join("  <" + ",".join(str(x) for x in row) + ">" + (f",{t}" if t >= 0 else "")
                          for row, t in zip(faces.tolist(), tags.tolist(), strict=True))
    assert tagged == expected
