"""The pipeline driver: a resolved scene → POV-Ray files (DESIGN.md's pipeline, in order)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .emit.files import write_all
from .emit.pov import EmitObject, scene_files
from .ir import Scene

Progress = Callable[[str], None]


@dataclass
class CompileResult:
    pov: Path
    files: list[Path]
    report: dict = field(default_factory=dict)


def emit_objects(scene: Scene, scene_file: str) -> list[EmitObject]:
    """The solids of the scene as objects to write."""
    return [EmitObject(s.name, s.mesh, s.appearance, f"solid `{s.name}` from {scene_file}:{s.loc.line}")
            for s in scene.solids]


def compile_scene(scene: Scene, outdir: Path, scene_file: str,
                  progress: Progress | None = None) -> CompileResult:
    """Build every object and write the scene's files atomically (all or none)."""
    objects = emit_objects(scene, scene_file)
    files = scene_files(scene, objects, outdir, scene_file)
    write_all(files)
    pov = outdir / f"{scene.name}.pov"
    return CompileResult(pov, sorted(files))
