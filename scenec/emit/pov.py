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
from numba import njit

from .. import __version__
from ..geometry.mesh import Material, Mesh
from ..ir import Appearance, Light, Scene
from ._text import float_rows_bytes, int_rows_bytes, int_rows_tagged_bytes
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
    positions; a face with a repeated index or (near) zero area is dropped. One compiled pass
    (_keep_mask), the same arithmetic as the numpy expression it replaced (np.cross of the
    float32-rounded edges, the norm's sum in axis order), without its (m, 3) temporaries."""
    f = mesh.faces
    v = mesh.vertices.astype(np.float32).astype(np.float64)
    extent = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    return _keep_mask(v, f, 1e-12 * extent * extent)


@njit(cache=True)
def _keep_mask(v, f, threshold):
    """keep (m,) bool: distinct indices and |(b - a) x (c - a)| > threshold (v: rounded)."""
    keep = np.empty(f.shape[0], dtype=np.bool_)
    for q in range(f.shape[0]):
        i, j, k = f[q, 0], f[q, 1], f[q, 2]
        if i == j or j == k or i == k:
            keep[q] = False
            continue
        ux, uy, uz = v[j, 0] - v[i, 0], v[j, 1] - v[i, 1], v[j, 2] - v[i, 2]
        wx, wy, wz = v[k, 0] - v[i, 0], v[k, 1] - v[i, 1], v[k, 2] - v[i, 2]
        cx = uy * wz - uz * wy
        cy = uz * wx - ux * wz
        cz = ux * wy - uy * wx
        keep[q] = np.sqrt(cx * cx + cy * cy + cz * cz) > threshold
    return keep


def mesh2_include_bytes(obj: EmitObject, scene_file: str) -> bytes:
    """The bytes of `NAME.inc` (UTF-8): a header, an include guard and one `#declare NAME =
    mesh2`. The number rows come from the compiled formatter as bytes and are joined once, with
    no text round trip (1M triangles: ~0.2 s less than building a str and encoding it)."""
    mesh = obj.mesh
    if not (np.isfinite(mesh.vertices).all() and np.isfinite(mesh.normals).all()):
        raise ValueError(f"mesh of {obj.name} has non-finite vertices or normals")
    keep = drawable_faces(mesh)
    faces = mesh.faces[keep]
    parts = mesh.face_parts()[keep]
    textured = bool(mesh.materials) and bool((parts >= 0).any())
    ident = identifier(obj.name)
    guard = f"scenec_inc_{ident[len('scenec_'):]}"
    normals = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True)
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
    textures, face_rows = b"", _rows(faces, "%d")
    if textured:  # the parts with a material of their own; the rest take the object's texture
        textures = (f"\n  }}\n  texture_list {{\n  {len(mesh.materials)},\n".encode()
                    + "\n".join(f"  {material_texture(mat, obj.appearance)}"
                                 for mat in mesh.materials).encode("utf-8"))
        face_rows = int_rows_tagged_bytes(faces, parts)
    return b"".join([
        head.encode("utf-8"), _rows(mesh.vertices, "%.9g"),
        f"\n  }}\n  normal_vectors {{\n  {n},\n".encode(), _rows(normals, "%.9g"), textures,
        f"\n  }}\n  face_indices {{\n  {m},\n".encode(), face_rows,
        b"\n  }\n}\n#version scenec_saved_version;\n#end\n",
    ])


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


def scene_pov_and_sources(scene: Scene, objects: list[EmitObject], scene_file: str):
    """(the text of `NAME.pov`, its pov_scene.SourceMap): camera, lights, background,
    includes, the scene's `pov` text, objects, each block after a `// FILE.place:LINE` comment."""
    return scene_pov_text(scene, objects, scene_file)


def scene_pov(scene: Scene, objects: list[EmitObject], scene_file: str) -> str:
    """The text of `NAME.pov` (see scene_pov_and_sources)."""
    return scene_pov_and_sources(scene, objects, scene_file)[0]


def scene_files(scene: Scene, objects: list[EmitObject], outdir: Path, scene_file: str,
                tick: Callable[[int], None] | None = None) -> dict[Path, str | bytes]:
    """Every file of a compiled scene, by path: the .inc files as bytes, the .pov as text
    (written by the caller, atomically), and each `pov_include` file's bytes, copied so the
    output folder is complete on its own. tick(1) after each object's file, for progress."""
    files: dict[Path, str | bytes] = {}
    for o in objects:
        files[outdir / f"{o.name}.inc"] = mesh2_include_bytes(o, scene_file)
        if tick:
            tick(1)
    files |= {outdir / raw.include: raw.data for raw in scene.raw if raw.include}
    files[outdir / f"{scene.name}.pov"] = scene_pov(scene, objects, scene_file)
    return files
