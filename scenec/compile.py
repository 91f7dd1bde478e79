"""The pipeline driver: a resolved scene → POV-Ray files (DESIGN.md's pipeline, in order)."""

from __future__ import annotations

import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .emit.files import write_set
from .emit.pov import EmitObject, scene_files, scene_pov_and_sources
from .ir import Scene
from .progress import Progress, as_progress


@dataclass
class CompileResult:
    pov: Path
    files: list[Path]
    report: dict = field(default_factory=dict)
    placed: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    sources: object = None  # emit.pov_scene.SourceMap: which .place line made each .pov line


def emit_objects(scene: Scene, scene_file: str, placed: list) -> list[EmitObject]:
    """The solids, then the placed models, as objects to write."""
    objects = [EmitObject(s.name, s.mesh, s.appearance, f"solid `{s.name}` from {scene_file}:{s.loc.line}")
               for s in scene.solids]
    objects += [EmitObject(p.placement.name, p.mesh, p.placement.appearance,
                           f"place `{p.placement.model.name}` along `{p.placement.path.name}` "
                           f"from {scene_file}:{p.placement.loc.line}") for p in placed]
    return objects


def check_emittable(scene: Scene, placed: list) -> None:
    """Nothing non-finite or empty is written: every object's vertices and normals are finite
    and it keeps at least one triangle POV-Ray can draw, else a located error naming it."""
    from .emit.pov import drawable_faces
    from .lang.errors import Collector

    out = Collector()
    items = [(f"solid `{s.name}`", s.mesh, s.loc) for s in scene.solids]
    items += [(f"placement `{p.placement.name}`", p.mesh, p.placement.loc) for p in placed]
    for what, mesh, loc in items:
        if not (np.isfinite(mesh.vertices).all() and np.isfinite(mesh.normals).all()):
            out.error(loc, f"{what} came out with coordinates that are not finite numbers",
                      "its sizes are too large or too small for the deformation; check "
                      "`height`, `width` and the model's size")
        elif not (np.linalg.norm(mesh.normals, axis=1) > 0).all():
            out.error(loc, f"{what} has vertex normals of zero length",
                      "the deformation collapses there; check `height` and the path")
        elif not drawable_faces(mesh).any():
            out.error(loc, f"{what} has no triangle POV-Ray can draw (all are degenerate in "
                      "single precision)", "check its sizes and `scale`")
    out.raise_if_any()


def ffd_npz(placed) -> bytes:
    """The placement's FFD and placed mesh as an .npz (see README: `--export-ffd`)."""
    buffer = io.BytesIO()
    v = placed.volume
    np.savez(buffer, lattice=v.lattice, knots_u=v.knots[0], knots_v=v.knots[1], knots_w=v.knots[2],
             degrees=np.array(v.degrees), uvw=placed.uvw, vertices=placed.mesh.vertices,
             faces=placed.mesh.faces, normals=placed.mesh.normals)
    return buffer.getvalue()


def compile_scene(scene: Scene, outdir: Path, scene_file: str,
                  progress: Progress | Callable[[str], None] | None = None,
                  export_ffd: bool = False) -> CompileResult:
    """Build every object and write the scene's files atomically (all or none); an animated
    scene writes its frames too (animate/compile.py).
    progress: a Progress (scenec/progress.py), a callable taking a message, or None."""
    if scene.animation is not None:
        from .animate.compile import compile_animation

        return compile_animation(scene, outdir, scene_file, progress)
    progress = as_progress(progress)
    start = time.perf_counter()
    placed, warnings = [], []
    if scene.placements:
        from .place.stage import run_placements

        placed, warnings = run_placements(scene, progress)
    clock = time.perf_counter()
    check_emittable(scene, placed)
    objects = emit_objects(scene, scene_file, placed)
    with progress.task("emit", total=len(objects), unit="file") as task:
        files: dict[Path, str | bytes | tuple] = dict(scene_files(scene, objects, outdir, scene_file,
                                                          tick=task.advance))
    report = {
        "scene": scene_file, "seconds": round(time.perf_counter() - start, 4),
        "placements": {p.placement.name: p.report for p in placed},
    }
    files[outdir / "report.json"] = json.dumps(report, indent=2, sort_keys=True) + "\n"
    if export_ffd:
        for p in placed:
            files[outdir / f"{p.placement.name}.ffd.npz"] = ffd_npz(p)
    progress.timing("emit (mesh2 text)", round(time.perf_counter() - clock, 4))
    clock = time.perf_counter()
    write_set(outdir, files)
    progress.timing("write files", round(time.perf_counter() - clock, 4))
    pov = outdir / f"{scene.name}.pov"
    sources = scene_pov_and_sources(scene, objects, scene_file)[1]
    return CompileResult(pov, sorted(files), report, placed, warnings, sources)
