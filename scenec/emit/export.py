"""`scenec export`: the placed meshes as GLB, OBJ (+ MTL) or PLY, by the targets' conventions.

scenec's scene coordinates are POV-Ray's: left-handed, y up, z into the screen. glTF is
right-handed with y up (+z towards the viewer), and OBJ and PLY files are read that way too
(Blender's importers turn them to its z up), so every vertex and normal is mirrored in z,
(x, y, z) -> (x, y, -z), and every face's winding reversed, which keeps normals outward
(`to_right_handed`). Blender then shows a scene point (x, y, z) at (x, z, y).

Coincident vertices are welded (`ops.weld`), so a closed model comes out watertight; a welded
corner carries one normal, the normalised mean of the normals that met there (a crease of the
model is then shaded smooth in the export: Blender's "Smooth by Angle" restores it). Each part
with a material of its own becomes its own named mesh `PLACEMENT.MATERIAL` with that material;
the rest is the mesh `PLACEMENT`, with the placement's pigment as its material. trimesh writes
the files: its glTF exporter (PBR base colour) and its OBJ exporter (an MTL with `Kd`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..geometry import ops
from ..geometry.mesh import Material, Mesh
from ..ir import Appearance

FORMATS = ("glb", "obj", "ply")


def to_right_handed(vertices: np.ndarray, faces: np.ndarray,
                    normals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3), normals (n, 3)) of a scene-coordinate mesh in a
    right-handed y-up frame: z negated, windings reversed (a mirror flips orientation)."""
    mirror = np.array([1.0, 1.0, -1.0])
    return vertices * mirror, faces[:, ::-1].copy(), normals * mirror


def welded(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
           tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with vertices closer than tol x its bounding-box diagonal merged, unreferenced
    ones dropped; a merged vertex's normal is the normalised mean of its members'."""
    used = np.unique(faces)
    diagonal = float(np.linalg.norm(np.ptp(vertices[used], axis=0))) if used.size else 0.0
    index, first = ops.weld(vertices[used], tol * max(diagonal, 1e-300))
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = index
    summed = np.stack([np.bincount(index, normals[used, k], minlength=len(first))
                       for k in range(3)], axis=1)
    return vertices[used][first], remap[faces], ops.normalize(summed)


def _name(text: str) -> str:
    """A mesh or material name that every importer keeps: letters, digits, `_`, `.`, `-`."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", text) or "mesh"


def _pieces(name: str, mesh: Mesh, appearance: Appearance) -> list[tuple[str, Material, Mesh]]:
    """(mesh name, material, sub-mesh) per part: the faces without a material first, under
    the placement's own name and pigment, then one per material in the mesh's order."""
    parts = mesh.face_parts()
    own = Material(name, tuple(float(c) for c in appearance.pigment))
    out = []
    for part in [-1, *range(len(mesh.materials))]:
        select = np.flatnonzero(parts == part)
        if not select.size:
            continue
        material = own if part < 0 else mesh.materials[part]
        label = name if part < 0 else f"{name}.{_name(material.name)}"
        out.append((label, material, Mesh(mesh.vertices, mesh.faces[select], mesh.normals)))
    return out


def _trimesh(piece: Mesh, material: Material, label: str):
    import trimesh
    from trimesh.visual.material import PBRMaterial

    vertices, faces, normals = welded(*to_right_handed(piece.vertices, piece.faces,
                                                       piece.normals))
    rgba = [*material.color, 1.0 - material.transmit]
    visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
        name=_name(material.name),
        baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.6,
        alphaMode="BLEND" if material.transmit > 0 else None))
    return trimesh.Trimesh(vertices, faces, vertex_normals=normals, visual=visual, process=False)


def export_files(placed: list, outdir: Path, fmt: str) -> dict[Path, bytes]:
    """Every file of `scenec export`, by path: one PLACEMENT.FMT per placement (OBJ: and its
    PLACEMENT.mtl), as bytes, for the caller to write atomically."""
    import trimesh

    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; use one of {', '.join(FORMATS)}")
    files: dict[Path, bytes] = {}
    for p in placed:
        name = _name(p.placement.name)
        pieces = [(label, _trimesh(piece, material, label))
                  for label, material, piece in _pieces(name, p.mesh, p.placement.appearance)]
        if fmt == "ply":  # one mesh, no materials: PLY has no standard for them
            mesh = trimesh.util.concatenate([m for _, m in pieces])
            files[outdir / f"{name}.ply"] = _ply(mesh)
            continue
        scene = trimesh.Scene()
        for label, mesh in pieces:
            scene.add_geometry(mesh, geom_name=label, node_name=label)
        if fmt == "glb":
            files[outdir / f"{name}.glb"] = scene.export(file_type="glb")
        else:
            text, extra = trimesh.exchange.obj.export_obj(
                scene, include_normals=True, include_color=True, include_texture=True,
                return_texture=True, mtl_name=f"{name}.mtl", header=None)
            files[outdir / f"{name}.obj"] = text.encode("utf-8")
            for extra_name, data in sorted(extra.items()):
                files[outdir / extra_name] = data
    return files


def _ply(mesh) -> bytes:
    import trimesh

    plain = trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_normals=mesh.vertex_normals,
                            process=False)
    return plain.export(file_type="ply")
