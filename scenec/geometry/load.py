"""Mesh files (OBJ, PLY, STL, OFF, GLB, ...) through trimesh, as scenec `Mesh` values."""

from __future__ import annotations

from pathlib import Path
from struct import error as struct_error

import numpy as np

from .mesh import Mesh

SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_mesh(path: Path) -> Mesh:
    """Read a triangle mesh; every reason it cannot be used becomes a ValueError message."""
    import trimesh  # imported here: it is slow to import and only mesh scenes need it

    path = Path(path)
    if not path.is_file():
        raise ValueError("no such file" if not path.exists() else "not a file")
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"unsupported format `{path.suffix}`; use one of {', '.join(SUFFIXES)}")
    sniff_mesh_file(path)
    try:
        with np.errstate(all="ignore"):
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise ValueError(_in_words(path, exc)) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError("the file holds no triangles")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        raise ValueError("the file has vertex coordinates that are not finite numbers (nan or inf)")
    faces = np.asarray(loaded.faces, dtype=np.int64)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError("a face refers to a vertex the file does not have")
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    if not (np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0).any():
        raise ValueError(f"all {len(faces)} triangles are degenerate (zero area)")
    with np.errstate(all="ignore"):
        normals = np.array(loaded.vertex_normals, dtype=np.float64)  # a copy: repaired below
    length = np.linalg.norm(normals, axis=1)
    bad = ~np.isfinite(length) | (length == 0)  # vertices only degenerate faces touch
    normals[bad] = (0.0, 1.0, 0.0)
    return Mesh(vertices, faces, normals)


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
