"""Scene IR → POV-Ray text: one `mesh2` include per object and a `.pov` scene from templates/.

Scene coordinates are POV-Ray's already, so geometry is written as it is; the camera block
comes from `pov_camera`, the one place that knows POV-Ray's camera conventions.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..geometry.mesh import Material, Mesh
from ..ir import Appearance, Light, Scene
from ..jit import njit, prange
from ._text import SERVED_SMALL, SMALL, Rows, float_rows_bytes, int_rows_bytes, int_rows_tagged_bytes
from .pov_scene import scene_pov_text


@dataclass(frozen=True)
class EmitObject:
    """One object to write: `name` is the scene's name; `origin` says where it came from."""

    name: str
    mesh: Mesh
    appearance: Appearance
    origin: str  # e.g. "solid `stairs` from scenes/stairs.place:8"


def _num(x: float) -> str:
    return format(x, ".9g")


def vec(v) -> str:
    return "<" + ", ".join(_num(float(c)) for c in v) + ">"


def identifier(name: str) -> str:
    """The POV-Ray identifier declared for an object (prefixed: never a POV-Ray keyword)."""
    return "scenec_" + re.sub(r"[^A-Za-z0-9_]", "_", name)


def _rows(array: np.ndarray, fmt: str) -> memoryview:
    """Rows of a 2D array as `,\\n  <...>` ASCII bytes, numbers as `fmt` (`%.9g` or `%d`) writes
    them; compiled (emit._text), the same bytes as Python's `%` over the flattened array."""
    if fmt == "%.9g":
        return float_rows_bytes(array)
    if fmt == "%d":
        return int_rows_bytes(array)
    raise ValueError(f"unsupported row format {fmt!r}")


def drop_degenerate_faces(mesh: Mesh) -> np.ndarray:
    """(k, 3) int faces of `mesh` that are not degenerate as POV-Ray will see them."""
    return mesh.faces[drawable_faces(mesh)]


def drawable_faces(mesh: Mesh) -> np.ndarray:
    """(m,) bool: the faces of `mesh` that are not degenerate as POV-Ray will see them.

    POV-Ray stores vertices in single precision, so areas are measured on float32-rounded
    positions; a face with a repeated index or (near) zero area is dropped. Compiled passes
    (_rounded_extent, _keep_mask; faces in parallel), the same arithmetic as the numpy
    expression they replaced (np.cross of the float32-rounded edges, the norm's sum in axis
    order), without its (m, 3) temporaries or a rounded copy of the vertices."""
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    served = _rounded_extent.serves(v) and _keep_mask.serves(v, f, 0.0)
    if f.size <= (SERVED_SMALL if served else SMALL):  # as the writer's rows: numpy for a small
        return _keep_mask_numpy(v, f)  # mesh, not a first kernel call (which starts numba)
    extent = _rounded_extent(v) if len(v) else 0.0
    return _keep_mask(v, f, 1e-12 * extent * extent)


def _keep_mask_numpy(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """_rounded_extent and _keep_mask in numpy: the same operations in the same order on the
    float32-rounded corners, so the same (m,) bool."""
    r = v.astype(np.float32).astype(np.float64)
    extent = float(np.ptp(r, axis=0).max()) if len(r) else 0.0
    i, j, k = f[:, 0], f[:, 1], f[:, 2]
    u, w = r[j] - r[i], r[k] - r[i]
    cx = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    cy = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    cz = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    distinct = (i != j) & (j != k) & (i != k)
    return distinct & (np.sqrt(cx * cx + cy * cy + cz * cz) > 1e-12 * extent * extent)


@njit(cache=True)
def _rounded_extent(v):
    """np.ptp(v.astype(float32).astype(float64), axis=0).max() of (n, 3) v, n > 0."""
    extent = 0.0
    for k in range(3):
        lo = hi = np.float64(np.float32(v[0, k]))
        for i in range(1, v.shape[0]):
            x = np.float64(np.float32(v[i, k]))
            lo, hi = min(lo, x), max(hi, x)
        extent = max(extent, hi - lo)
    return extent


@njit(cache=True, parallel=True)
def _keep_mask(v, f, threshold):
    """keep (m,) bool: distinct indices and |(b - a) x (c - a)| > threshold, the corners
    rounded to float32 first (as POV-Ray stores them)."""
    keep = np.empty(f.shape[0], dtype=np.bool_)
    for q in prange(f.shape[0]):
        i, j, k = f[q, 0], f[q, 1], f[q, 2]
        if i == j or j == k or i == k:
            keep[q] = False
            continue
        ax, ay, az = np.float32(v[i, 0]), np.float32(v[i, 1]), np.float32(v[i, 2])
        ux = np.float64(np.float32(v[j, 0])) - np.float64(ax)
        uy = np.float64(np.float32(v[j, 1])) - np.float64(ay)
        uz = np.float64(np.float32(v[j, 2])) - np.float64(az)
        wx = np.float64(np.float32(v[k, 0])) - np.float64(ax)
        wy = np.float64(np.float32(v[k, 1])) - np.float64(ay)
        wz = np.float64(np.float32(v[k, 2])) - np.float64(az)
        cx = uy * wz - uz * wy
        cy = uz * wx - ux * wz
        cz = ux * wy - uy * wx
        keep[q] = np.sqrt(cx * cx + cy * cy + cz * cz) > threshold
    return keep


def mesh2_include_bytes(obj: EmitObject, scene_file: str) -> bytes:
    """The bytes of `NAME.inc` (UTF-8): mesh2_include_parts joined."""
    return b"".join(bytes(piece) if isinstance(piece, Rows) else piece
                    for piece in mesh2_include_parts(obj, scene_file))


def _unit_rows(normals: np.ndarray) -> np.ndarray:
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def mesh2_include_parts(obj: EmitObject, scene_file: str) -> tuple[bytes | Rows, ...]:
    """`NAME.inc` (UTF-8) as the pieces that make it, in order: a header, an include guard
    and one `#declare NAME = mesh2`. The number rows are Rows, laid out by the compiled
    formatter a piece at a time as emit/files.py writes them, so the file's text is never held
    whole in memory (4M triangles: ~600 MB less at the emit's peak); the checks (finite
    numbers, degenerate faces) run here, before anything is written."""
    mesh = obj.mesh
    if not (np.isfinite(mesh.vertices).all() and np.isfinite(mesh.normals).all()):
        raise ValueError(f"mesh of {obj.name} has non-finite vertices or normals")
    keep = drawable_faces(mesh)
    every = bool(keep.all())  # the usual case: no copy of the faces
    faces = mesh.faces if every else mesh.faces[keep]
    parts = None
    if mesh.materials:  # parts only where there are materials (no (m,) array of -1 otherwise)
        parts = mesh.face_parts() if every else mesh.face_parts()[keep]
    textured = parts is not None and bool((parts >= 0).any())
    ident = identifier(obj.name)
    guard = f"scenec_inc_{ident[len('scenec_'):]}"
    n, m = len(mesh.vertices), len(faces)
    head = (
        f"// scenec {__version__}: {obj.origin}\n"
        f"// {m} triangles, {n} vertices. Generated from {scene_file}; do not edit.\n"
        f"#ifndef ({guard})\n"
        f"#declare {guard} = 1;\n"
        "#local scenec_saved_version = version;\n"
        "#version 3.7;\n"
        f"#declare {ident} = mesh2 {{\n"
        f"  vertex_vectors {{\n  {n},\n"
    )
    vertex_rows = Rows(float_rows_bytes, mesh.vertices)
    normal_rows = Rows(float_rows_bytes, mesh.normals, prepare=_unit_rows)
    textures = b""
    if textured:  # the parts with a material of their own; the rest take the object's texture
        textures = (f"\n  }}\n  texture_list {{\n  {len(mesh.materials)},\n".encode()
                    + "\n".join(f"  {material_texture(mat, obj.appearance)}"
                                 for mat in mesh.materials).encode("utf-8"))
        face_rows = Rows(int_rows_tagged_bytes, faces, tags=parts)
    else:
        face_rows = Rows(int_rows_bytes, faces)
    return (
        head.encode("utf-8"), vertex_rows,
        f"\n  }}\n  normal_vectors {{\n  {n},\n".encode(), normal_rows, textures,
        f"\n  }}\n  face_indices {{\n  {m},\n".encode(), face_rows,
        b"\n  }\n}\n#version scenec_saved_version;\n#end\n",
    )


def material_texture(material: Material, appearance: Appearance) -> str:
    """A part's texture: its material's colour (and transmit) with the object's finish."""
    transmit = f" transmit {_num(material.transmit)}" if material.transmit > 0 else ""
    return (f"texture {{ pigment {{ color rgb {vec(material.color)}{transmit} }}"
            f"{_finish_text(appearance)} }} // {_comment(material.name)}")


def _comment(text: str) -> str:
    """A material's name, safe on one `//` line of POV-Ray text."""
    return re.sub(r"[^\x20-\x7e]", "?", text)[:80]


def _finish_text(appearance: Appearance) -> str:
    if not appearance.finish:
        return ""
    return " finish { " + " ".join(f"{k} {_num(v)}" for k, v in appearance.finish) + " }"


def mesh2_include(obj: EmitObject, scene_file: str) -> str:
    """mesh2_include_bytes as text."""
    return mesh2_include_bytes(obj, scene_file).decode("utf-8")


def texture_text(appearance: Appearance) -> str:
    if appearance.texture is not None:
        return f"texture {{ {appearance.texture} }}"
    return f"texture {{ pigment {{ color rgb {vec(appearance.pigment)} }}{_finish_text(appearance)} }}"


def light_text(light: Light) -> str:
    shadowless = " shadowless" if light.shadowless else ""
    return f"light_source {{ {vec(light.location)} color rgb {vec(light.color)}{shadowless} }}"


def object_text(obj: EmitObject) -> str:
    """The .pov line that places an object: its declared mesh2 with its texture."""
    return f"object {{ {identifier(obj.name)} {texture_text(obj.appearance)} }}"


def scene_pov_and_sources(scene: Scene, objects: list[EmitObject], scene_file: str, **frames):
    """(the text of `NAME.pov`, its pov_scene.SourceMap): camera, lights, background,
    includes, the scene's `pov` text, objects, each block after a `// FILE.place:LINE` comment.
    frames: an animation's `view` file and `optional` objects (pov_scene.scene_pov_text)."""
    return scene_pov_text(scene, objects, scene_file, **frames)


def scene_pov(scene: Scene, objects: list[EmitObject], scene_file: str, **frames) -> str:
    """The text of `NAME.pov` (see scene_pov_and_sources)."""
    return scene_pov_and_sources(scene, objects, scene_file, **frames)[0]


def scene_files(scene: Scene, objects: list[EmitObject], outdir: Path, scene_file: str,
                tick: Callable[[int], None] | None = None, skip: frozenset[str] = frozenset(),
                **frames) -> dict[Path, str | bytes | tuple]:
    """Every file of a compiled scene, by path: the .inc files as their pieces
    (mesh2_include_parts: bytes-like, written in order), the .pov as text
    (written by the caller, atomically), and each `pov_include` file's bytes, copied so the
    output folder is complete on its own. tick(1) after each object's file, for progress.
    skip: objects whose `.inc` the caller writes (an animation's changing placements);
    frames: as scene_pov's."""
    files: dict[Path, str | bytes | tuple] = {}
    for o in objects:
        if o.name not in skip:
            files[outdir / f"{o.name}.inc"] = mesh2_include_parts(o, scene_file)
        if tick:
            tick(1)
    files |= {outdir / raw.include: raw.data for raw in scene.raw if raw.include}
    files[outdir / f"{scene.name}.pov"] = scene_pov(scene, objects, scene_file, **frames)
    return files
