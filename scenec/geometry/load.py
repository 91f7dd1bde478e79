"""Mesh files (OBJ, PLY, STL, OFF, GLB, ...) through trimesh, as scenec `Mesh` values."""

from __future__ import annotations

from pathlib import Path
from struct import error as struct_error

import numpy as np

from . import ops
from .mesh import Material, Mesh

SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_mesh(path: Path, smooth: float = 30.0) -> Mesh:
    """Read a triangle mesh; every reason it cannot be used becomes a ValueError message.

    Normals come from the geometry by crease angle (`ops.crease_normals`, `smooth` degrees;
    0 or less: flat faces), not from the file. Each material of the file (an OBJ's MTL, a
    GLB's materials) becomes one part (`Mesh.parts`); faces without one take the object's
    pigment.
    """
    import trimesh  # imported here: it is slow to import and only mesh scenes need it

    path = Path(path)
    if not path.is_file():
        raise ValueError("no such file" if not path.exists() else "not a file")
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"unsupported format `{path.suffix}`; use one of {', '.join(SUFFIXES)}")
    sniff_mesh_file(path)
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
    if not np.isfinite(vertices).all():
        raise ValueError("the file has vertex coordinates that are not finite numbers (nan or inf)")
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    if not (np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0).any():
        raise ValueError(f"all {len(faces)} triangles are degenerate (zero area)")
    mesh = Mesh(vertices, faces, np.zeros_like(vertices),
                np.concatenate(parts) if materials else None, tuple(materials))
    return ops.flat_mesh(mesh) if smooth <= 0 else ops.crease_normals(mesh, smooth)


def missing_material_files(path: Path) -> list[str]:
    """The MTL files an OBJ names (`mtllib`) that are not beside it: trimesh then reads no
    materials, silently, so the resolver warns."""
    path = Path(path)
    if path.suffix.lower() != ".obj" or not path.is_file():
        return []
    names = []
    with open(path, "rb") as f:
        for line in f:
            if line.startswith(b"mtllib"):
                names += line[6:].decode("utf-8", "replace").split()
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
