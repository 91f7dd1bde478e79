"""Mesh files (OBJ, PLY, STL, OFF, GLB, ...) through trimesh, as scenec `Mesh` values."""

from __future__ import annotations

import re
from pathlib import Path
from struct import error as struct_error

import numpy as np

from ..jit import njit
from . import ops
from .mesh import Material, Mesh

SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_mesh(path: Path, smooth: float = 30.0) -> Mesh:
    """Read a triangle mesh; every reason it cannot be used becomes a ValueError message.

    Normals come from the geometry by crease angle (`ops.crease_normals`, `smooth` degrees;
    0 or less: flat faces), not from the file. Each material of the file (an OBJ's MTL, a
    GLB's materials) becomes one part (`Mesh.parts`); faces without one take the object's
    pigment. An OBJ of plain `v` / `f` lines is read by read_plain_obj (numpy, no per-line
    Python: trimesh's parser spent 19 s on 4M triangles), with the vertices and faces trimesh
    gives; anything else goes through trimesh.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError("no such file" if not path.exists() else "not a file")
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"unsupported format `{path.suffix}`; use one of {', '.join(SUFFIXES)}")
    sniff_mesh_file(path)
    plain = read_plain_obj(path.read_bytes()) if path.suffix.lower() == ".obj" else None
    if plain is not None:
        (vertices, faces), parts, materials = plain, None, ()
    else:
        vertices, faces, parts, materials = _trimesh_pieces(path)
    if not np.isfinite(vertices).all():
        raise ValueError("the file has vertex coordinates that are not finite numbers (nan or inf)")
    if not any((np.linalg.norm(ops.face_cross(vertices, faces[i : i + 65536]), axis=1) > 0).any()
               for i in range(0, len(faces), 65536)):  # stops at the first block with an area
        raise ValueError(f"all {len(faces)} triangles are degenerate (zero area)")
    # np.zeros: calloc's untouched pages (the normals are replaced below; zeros_like wrote them)
    mesh = Mesh(vertices, faces, np.zeros(vertices.shape), parts, materials)
    return ops.flat_mesh(mesh) if smooth <= 0 else ops.crease_normals(mesh, smooth)


def _trimesh_pieces(path: Path):
    """(vertices (n, 3) float64, faces (m, 3) int64, parts (m,) int64 or None, materials) of
    every piece of the file through trimesh, unprocessed, concatenated."""
    import trimesh  # imported here: it is slow to import and only mesh scenes need it

    try:
        with np.errstate(all="ignore"):
            scene = trimesh.load_scene(path, process=False)
            pieces = [g for g in scene.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    except Exception as exc:  # trimesh raises many types for bad files
        raise ValueError(_in_words(path, exc)) from None
    if not pieces:
        raise ValueError("the file holds no triangles")
    materials: list[Material] = []
    chunks, parts, offset = [], [], 0
    for piece in pieces:
        faces = np.asarray(piece.faces, dtype=np.int64)
        vertices = np.asarray(piece.vertices, dtype=np.float64)
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise ValueError("a face refers to a vertex the file does not have")
        material = _material(piece)
        if material is not None and material not in materials:
            materials.append(material)
        part = materials.index(material) if material is not None else -1
        chunks.append((vertices, faces + offset))
        parts.append(np.full(len(faces), part, dtype=np.int64))
        offset += len(vertices)
    vertices = np.concatenate([c[0] for c in chunks])
    faces = np.concatenate([c[1] for c in chunks])
    return vertices, faces, (np.concatenate(parts) if materials else None), tuple(materials)


@njit(cache=True)
def _face_ints(text, n_lines):
    """(faces (n_lines, 3) int64, ok) of lines `f i j k` (one space or more between, positive
    decimal integers, a newline or the end after each line); ok False for anything else (the
    caller then hands the file to the general path). One pass, exact: integers need no rounding."""
    out = np.empty((n_lines, 3), np.int64)
    n, i, row = text.size, 0, 0
    while i < n:
        if row >= n_lines or text[i] != 102 or i + 1 >= n or text[i + 1] != 32:  # "f "
            return out, False
        i += 1
        col = 0
        while i < n and text[i] != 10:
            c = text[i]
            if c == 32:
                i += 1
                continue
            if c < 48 or c > 57 or col >= 3:
                return out, False
            value, digits = 0, 0
            while i < n and 48 <= text[i] <= 57:
                value = value * 10 + (text[i] - 48)
                digits += 1
                i += 1
            if digits > 18 or (i < n and text[i] != 32 and text[i] != 10):
                return out, False
            out[row, col] = value
            col += 1
        if col != 3:
            return out, False
        row += 1
        i += 1  # the newline
    return out, row == n_lines


#: Exact powers of ten: 10^0 .. 10^22 are doubles, so one product or quotient with a mantissa
#: below 2^53 is the correctly rounded value of the decimal (Clinger's fast path).
_P10 = np.array([10.0**k for k in range(23)])
#: read_plain_obj hands the whole file to the numpy reader when more numbers than this share
#: (or _SLOW_MIN, whichever is more) fall off the fast path (17-digit files).
_SLOW_SHARE = 0.01
_SLOW_MIN = 1000


@njit(cache=True)
def _count_lines(text):
    """(v lines, f lines, ok): ok False when a line is anything but `v ...`, `f ...`, a `#`
    comment or empty, or the text holds a tab or CR anywhere (as the numpy reader refuses)."""
    n, i, n_v, n_f = text.size, 0, 0, 0
    while i < n:
        c = text[i]
        if c == 118 or c == 102:  # v, f
            if i + 1 >= n or text[i + 1] != 32:
                return n_v, n_f, False
            if c == 118:
                n_v += 1
            else:
                n_f += 1
        elif c != 35 and c != 10:  # '#', an empty line
            return n_v, n_f, False
        while i < n and text[i] != 10:
            if text[i] == 9 or text[i] == 13:
                return n_v, n_f, False
            i += 1
        i += 1
    return n_v, n_f, True


@njit(cache=True, inline="always")
def _digits(text, i, mant, digits, exp10, seen, lost, fraction):
    """_number's run of digits from text[i]: (end, mantissa, its digits, exponent, any digit
    seen, a nonzero digit lost). The first 18 significant digits go into the mantissa (below
    10^18, it fits int64); each kept digit after the point lowers the exponent by one, and each
    digit past the 18th before it raises it by one."""
    n = text.size
    while i < n and 48 <= text[i] <= 57:
        seen = True
        d = text[i] - 48
        if digits < 18:
            if mant or d:
                mant = mant * 10 + d
                digits += 1
            if fraction:
                exp10 -= 1
        else:
            if not fraction:
                exp10 += 1
            lost = lost or d != 0
        i += 1
    return i, mant, digits, exp10, seen, lost


@njit(cache=True, inline="always")
def _number(text, i, p10):
    """(value, end, state) of the decimal at text[i:], `[+-]digits[.digits][(e|E)[+-]digits]`
    (digits on one side of the point at least) ending at a space, newline or the text's end.
    state 0: value is exact (a mantissa below 2^53 and |exponent| <= 22: one IEEE product or
    quotient, correctly rounded like strtod); 1: a valid number off the fast path (the caller
    parses it); 2: not of this form."""
    n = text.size
    neg = False
    if i < n and (text[i] == 43 or text[i] == 45):
        neg = text[i] == 45
        i += 1
    i, mant, digits, exp10, seen, lost = _digits(text, i, 0, 0, 0, False, False, False)
    if i < n and text[i] == 46:  # '.'
        i, mant, digits, exp10, seen, lost = _digits(text, i + 1, mant, digits, exp10, seen, lost,
                                                     True)
    if not seen:
        return 0.0, i, 2
    if i < n and (text[i] == 101 or text[i] == 69):  # e, E
        i += 1
        e_neg = False
        if i < n and (text[i] == 43 or text[i] == 45):
            e_neg = text[i] == 45
            i += 1
        e, e_seen = 0, False
        while i < n and 48 <= text[i] <= 57:
            e_seen = True
            if e < 100000:
                e = e * 10 + (text[i] - 48)
            i += 1
        if not e_seen:
            return 0.0, i, 2
        exp10 += -e if e_neg else e
    if i < n and text[i] != 32 and text[i] != 10:
        return 0.0, i, 2
    if mant == 0 and not lost:
        return -0.0 if neg else 0.0, i, 0
    if lost or mant >= 2**53 or exp10 < -22 or exp10 > 22:
        return 0.0, i, 1
    value = mant * p10[exp10] if exp10 >= 0 else mant / p10[-exp10]
    return -value if neg else value, i, 0


@njit(cache=True)
def _plain_obj(text, n_v, n_f, p10):
    """(vertices (n_v, 3), faces (n_f, 3) 1-based, slow (k, 3): [start, stop, flat index] of
    the numbers off _number's fast path, ok) of text that _count_lines passed; ok False for a
    line past the plain form (three numbers after `v`, three positive integers of at most 18
    digits after `f`, separated by spaces)."""
    vertices = np.empty((n_v, 3))
    faces = np.empty((n_f, 3), np.int64)
    slow = np.empty((16, 3), np.int64)
    n_slow, n, i, row_v, row_f = 0, text.size, 0, 0, 0
    while i < n:
        c = text[i]
        if c != 118 and c != 102:
            while i < n and text[i] != 10:
                i += 1
            i += 1
            continue
        i += 1
        col = 0
        while i < n and text[i] != 10:
            if text[i] == 32:
                i += 1
                continue
            if col >= 3:
                return vertices, faces, slow[:n_slow], False
            if c == 118:
                start = i
                value, i, state = _number(text, i, p10)
                if state == 2:
                    return vertices, faces, slow[:n_slow], False
                if state == 1:
                    if n_slow == slow.shape[0]:
                        slow = np.concatenate((slow, np.empty_like(slow)))
                    slow[n_slow, 0], slow[n_slow, 1] = start, i
                    slow[n_slow, 2] = 3 * row_v + col
                    n_slow += 1
                vertices[row_v, col] = value
            else:
                value, digits = 0, 0
                while i < n and 48 <= text[i] <= 57:
                    value = value * 10 + (text[i] - 48)
                    digits += 1
                    i += 1
                if digits == 0 or digits > 18 or (i < n and text[i] != 32 and text[i] != 10):
                    return vertices, faces, slow[:n_slow], False
                faces[row_f, col] = value
            col += 1
        if col != 3:
            return vertices, faces, slow[:n_slow], False
        if c == 118:
            row_v += 1
        else:
            row_f += 1
        i += 1
    return vertices, faces, slow[:n_slow], True


def _compiled_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces 1-based) of a plain OBJ by two compiled passes over its bytes, or None
    where the file leaves the strict form the passes read (the numpy reader then decides).
    Numbers off the exact fast path (over 15-16 significant digits, exponents past 22) are
    parsed by Python's float, correctly rounded as numpy's parser is, unless there are many."""
    text = np.frombuffer(data, dtype=np.uint8)
    n_v, n_f, ok = _count_lines(text)
    if not ok or not n_v or not n_f:
        return None
    vertices, faces, slow, ok = _plain_obj(text, n_v, n_f, _P10)
    if not ok or len(slow) > max(_SLOW_MIN, _SLOW_SHARE * 3 * n_v):
        return None
    flat = vertices.reshape(-1)
    for start, stop, index in slow.tolist():  # rare: at most 1% of the numbers
        flat[index] = float(data[start:stop])
    return vertices, faces


def read_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (n, 3) float64, faces (m, 3) int64) of an OBJ file whose lines are all `v x y z`,
    `f i j k` (1-based, positive), `#` comments or blank; None for anything else, which the
    caller hands to trimesh. The result is what trimesh.load_scene(..., process=False) gives:
    numbers correctly rounded as numpy's fromstring (trimesh's parser) rounds them,
    unreferenced vertices dropped and the rest renumbered in file order. Two compiled passes
    over the bytes read the usual files (_compiled_plain_obj); the rest (numbers such as `nan`,
    `1e400`, many 17-digit ones) go through _numpy_plain_obj, vectorised over lines."""
    if not data:
        return None
    blocks = _compiled_plain_obj(data)
    if blocks is None:
        blocks = _numpy_plain_obj(data)
    if blocks is None:
        return None
    vertices, faces = blocks
    if faces.min() < 1 or faces.max() > len(vertices):
        return None
    faces -= 1
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    if not used.all():  # trimesh keeps only referenced vertices, in file order
        renumber = np.cumsum(used) - 1
        vertices, faces = vertices[used], renumber[faces]
    return vertices, faces


def _numpy_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces 1-based) of a plain OBJ through numpy's number parser (fromstring),
    vectorised over lines: the only Python loop runs over runs of consecutive lines of one kind
    (two in a typical file); None past the plain form."""
    if b"\r" in data or b"\t" in data:
        return None
    arr = np.frombuffer(data + b"\n\n", dtype=np.uint8)
    ends = np.flatnonzero(arr == 10)
    starts = np.concatenate([[0], ends[:-1] + 1])
    keep = starts < len(data)
    starts, ends = starts[keep], ends[keep]
    first, second = arr[starts], arr[starts + 1]
    kind = np.full(len(starts), -1, dtype=np.int8)
    kind[(first == ord("v")) & (second == ord(" "))] = 0
    kind[(first == ord("f")) & (second == ord(" "))] = 1
    kind[(first == ord("#")) | (first == 10)] = 2
    if (kind < 0).any():
        return None
    blocks = []
    for k, letter, dtype in ((0, b"v", np.float64), (1, b"f", np.int64)):
        lines = np.flatnonzero(kind == k)
        if not lines.size:
            return None
        # runs of consecutive lines of this kind: one byte slice each
        cut = np.flatnonzero(np.diff(lines) != 1)
        run_first = lines[np.concatenate([[0], cut + 1])]
        run_last = lines[np.concatenate([cut, [lines.size - 1]])]
        chunk = b"".join([data[starts[a] : ends[b] + 1] for a, b in zip(run_first, run_last, strict=True)])
        text = np.frombuffer(chunk, dtype=np.uint8)
        if k == 1:  # faces: integers, parsed and checked in one compiled pass
            faces, ok = _face_ints(text, lines.size)
            if not ok:
                return None
            blocks.append(faces)
            continue
        # exactly three tokens per line: count token starts (a non-blank after a blank)
        blank = text <= 32  # space or newline (tabs and CR were sent to trimesh above)
        token = np.empty(text.size, dtype=bool)
        token[0] = not blank[0]
        np.greater(blank[:-1], blank[1:], out=token[1:])
        line_start = np.concatenate([[0], np.flatnonzero(text == 10)[:-1] + 1])
        # uint8 sums (16x faster than int64 from bool); a line of 260 tokens would wrap to 4,
        # but then the number count below is off
        if not (np.add.reduceat(token.view(np.uint8), line_start, dtype=np.uint8) == 4).all():
            return None
        del blank, token
        body = chunk.replace(letter, b" ")
        if k == 0:
            body = body.replace(b"+e", b"e").replace(b"-e", b"e")  # as trimesh does
        try:
            values = np.fromstring(body, dtype=dtype, sep=" ")
        except ValueError:
            return None
        if values.size != 3 * lines.size:
            return None
        blocks.append(values.reshape(-1, 3))
    return blocks[0], blocks[1]


def missing_material_files(path: Path) -> list[str]:
    """The MTL files an OBJ names (`mtllib`) that are not beside it: trimesh then reads no
    materials, silently, so the resolver warns."""
    path = Path(path)
    if path.suffix.lower() != ".obj" or not path.is_file():
        return []
    data = path.read_bytes()
    if b"mtllib" not in data:  # one scan of the bytes; lines are split only when one is named
        return []
    names = []
    for match in re.finditer(rb"^mtllib(.*)$", data, re.MULTILINE):
        names += match.group(1).decode("utf-8", "replace").split()
    return [n for n in names if not (path.parent / n).is_file()]


def _material(piece) -> Material | None:
    """The piece's material through trimesh (an MTL's `Kd` and `d`, a GLB's base colour
    factor, to 1/255), or None where the file gives it none (also a glTF material with only an
    image texture and no colour factor: image textures are not read)."""
    visual = piece.visual
    material = getattr(visual, "material", None)
    if getattr(visual, "kind", None) != "texture" or material is None:
        return None
    if hasattr(material, "baseColorFactor") and material.baseColorFactor is None:
        return None
    rgba = np.asarray(material.main_color, dtype=np.float64).reshape(-1)[:4] / 255.0
    name = str(getattr(material, "name", None) or "material")
    return Material(name, tuple(round(float(c), 6) for c in rgba[:3]),
                    round(float(1.0 - rgba[3]), 6) if rgba.size == 4 else 0.0)


_MAGIC = {b"\x89PNG": "a PNG image", b"\xff\xd8\xff": "a JPEG image", b"GIF8": "a GIF image",
          b"%PDF": "a PDF document", b"PK\x03\x04": "a zip archive", b"\x7fELF": "a program"}


def sniff_mesh_file(path: Path) -> None:
    """Reject, in words, files that cannot be the mesh their suffix says: another kind of file,
    binary data in a text format, a binary STL shorter than its triangle count."""
    head = path.read_bytes()[:4096] if path.stat().st_size < (1 << 16) else _head(path)
    for magic, what in _MAGIC.items():
        if head.startswith(magic):
            raise ValueError(f"the file is {what}, not a mesh (`{path.suffix}`)")
    suffix = path.suffix.lower()
    if suffix in (".obj", ".off", ".gltf") and b"\x00" in head:
        raise ValueError(f"the file holds binary data; a {suffix[1:].upper()} file is text")
    if suffix == ".stl" and not head.lstrip().startswith(b"solid") and len(head) >= 84:
        count = int.from_bytes(head[80:84], "little")
        size = path.stat().st_size
        if size < 84 + 50 * count:
            raise ValueError(f"the binary STL is cut short: its header says {count:,} triangles, "
                             f"the file has room for {max(0, size - 84) // 50:,}")


def _head(path: Path) -> bytes:
    with open(path, "rb") as f:
        return f.read(4096)


def _in_words(path: Path, exc: Exception) -> str:
    """trimesh's exception as a sentence about the file."""
    name = type(exc).__name__
    if isinstance(exc, KeyError) and path.suffix.lower() == ".ply":
        return f"the PLY header is malformed (unknown type or property {exc})"
    if isinstance(exc, IndexError):
        return "a face refers to a vertex the file does not have"
    if isinstance(exc, (UnicodeError, ModuleNotFoundError)):
        return "the file is not text in any encoding trimesh reads"
    if isinstance(exc, ValueError | TypeError | struct_error):
        return f"the {path.suffix.lower()[1:].upper()} data is malformed ({exc})"
    return f"trimesh could not read it ({name}: {exc})"
