"""Mesh files (OBJ, PLY, STL, OFF, GLB, ...) through trimesh, as scenec `Mesh` values."""

from __future__ import annotations

from pathlib import Path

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
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise ValueError(f"{type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError("the file holds no triangles")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        raise ValueError("the file has non-finite vertex coordinates")
    normals = np.asarray(loaded.vertex_normals, dtype=np.float64)
    return Mesh(vertices, np.asarray(loaded.faces, dtype=np.int64), normals)
