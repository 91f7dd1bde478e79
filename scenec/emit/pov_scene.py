"""The scene file `NAME.pov` from templates/scene.pov, and the map from its lines back to the
`.place` statements that produced them.

Every block (the camera, each light, the background, each `#include`, each `pov` text, each
object) is preceded by a comment `// FILE.place:LINE` naming its statement, so a reader of the
.pov sees where each part came from; `SourceMap` holds the same facts for scenec itself, so a
POV-Ray message at `NAME.pov` line N (or in an included file) is reported at the `.place` line
(render.py). The line numbers are counted while the text is assembled, never read back from it,
so user text that looks like such a comment cannot confuse the map.
"""

from __future__ import annotations

import os
import posixpath
import re
from dataclasses import dataclass
from importlib import resources

from .. import __version__
from ..ir import Scene
from ..lang.errors import Loc


@dataclass(frozen=True)
class SourceBlock:
    """Lines `first`..`last` (1-based, inclusive) of a generated file came from `loc`.

    `raw`: the text is the user's own POV-Ray SDL (`pov`, `pov_include`, a `texture "..."`), so
    an error in it is the scene's to fix. `line_locs`: for `pov` text, the string each line after
    the marker comment came from."""

    first: int
    last: int
    loc: Loc
    what: str
    raw: bool = False
    line_locs: tuple[Loc, ...] = ()
    open_braces: int = 0  # the user's text leaves this many blocks open
    file: str = ""  # the file an `#include` block includes

    def loc_of(self, line: int) -> Loc:
        """The .place location of generated line `line` (inside this block)."""
        i = line - self.first - 1  # the block's first line is its marker comment
        return self.line_locs[i] if 0 <= i < len(self.line_locs) else self.loc


@dataclass(frozen=True)
class SourceMap:
    """Where the lines of a compiled scene's files came from: `pov` is the .pov's file name;
    `blocks` in the order of their lines."""

    pov: str
    blocks: tuple[SourceBlock, ...] = ()

    @property
    def files(self) -> dict[str, SourceBlock]:
        """Every file the .pov includes, by name, with its `#include` block."""
        return {b.file: b for b in self.blocks if b.file}

    def locate(self, file: str, line: int) -> tuple[SourceBlock, Loc] | None:
        """(block, .place location) of line `line` of `file` (a name POV-Ray printed), or None
        where the line is the template's own text or the file is not one scenec wrote."""
        name = posixpath.basename(file.replace("\\", "/"))
        if name == self.pov:
            for block in self.blocks:
                if block.first <= line <= block.last:
                    return block, block.loc_of(line)
            return None
        block = self.files.get(name)
        return None if block is None else (block, block.loc)

    def culprit(self, block: SourceBlock) -> SourceBlock | None:
        """The user's text before `block` that leaves a `{` open: POV-Ray reports the missing
        `}` only where the next text fails to fit, in whatever comes after it."""
        before = [b for b in self.blocks if b.raw and b.open_braces > 0 and b.last < block.first]
        return before[-1] if before else None


@dataclass(frozen=True)
class _Chunk:
    text: str
    loc: Loc | None
    what: str
    raw: bool = False
    line_locs: tuple[Loc, ...] = ()
    open_braces: int = 0
    file: str = ""


def source_name(loc: Loc, scene: Scene, scene_file: str) -> str:
    """`loc`'s file as the generated files name it: relative to the scene file's folder as
    `scene_file` names it, so the bytes do not depend on how the scene's path was typed."""
    rel = os.path.relpath(loc.file, os.path.dirname(str(scene.source)) or ".")
    return posixpath.normpath(posixpath.join(posixpath.dirname(scene_file),
                                             rel.replace(os.sep, "/")))


def _template() -> str:
    return resources.files("scenec").joinpath("templates", "scene.pov").read_text()


def assemble(template: str, parts: dict[str, list[_Chunk]], scene: Scene, scene_file: str
             ) -> tuple[str, list[SourceBlock]]:
    """Fill the template's `$name` fields with their chunks, each with a marker comment before
    it, counting lines as they are written: (text, the blocks with their line ranges)."""
    out: list[str] = []
    blocks: list[SourceBlock] = []
    line = 1
    for i, piece in enumerate(re.split(r"\$(\w+)", template)):
        if i % 2 == 0:
            out.append(piece)
            line += piece.count("\n")
            continue
        texts = []
        for chunk in parts[piece]:
            text = chunk.text
            if chunk.loc is not None:
                text = f"// {source_name(chunk.loc, scene, scene_file)}:{chunk.loc.line}\n{text}"
                n = text.count("\n") + 1
                blocks.append(SourceBlock(line, line + n - 1, chunk.loc, chunk.what, chunk.raw,
                                          chunk.line_locs, chunk.open_braces, chunk.file))
            line += text.count("\n") + 1
            texts.append(text)
        if texts:
            line -= 1  # the last chunk's line goes on in the template's text
        out.append("\n".join(texts))
    return "".join(out), blocks


def scene_pov_text(scene: Scene, objects: list, scene_file: str, view: str | None = None,
                   optional: frozenset[str] = frozenset()) -> tuple[str, SourceMap]:
    """The .pov's text and its SourceMap. `objects` are emit.pov.EmitObjects; emit.pov owns
    the formats of a light, a vector and an object line. view: the file that declares the
    camera and lights instead (an animation's `NAME.view.inc`, when they are keyed);
    optional: objects that some frames lack (their lines are `#ifdef`'d on the mesh)."""
    from .pov import identifier, light_text, object_text, vec  # pov imports this module
    from .pov_camera import pov_camera

    origin = {s.name: (s.loc, f"solid `{s.name}`") for s in scene.solids}
    origin |= {p.name: (p.loc, f"placement `{p.name}`") for p in scene.placements}

    def include(o) -> _Chunk:
        loc, what = origin.get(o.name, (None, f"object `{o.name}`"))
        return _Chunk(f'#include "{o.name}.inc"', loc, what, file=f"{o.name}.inc")

    def placed(o) -> _Chunk:
        loc, what = origin.get(o.name, (None, f"object `{o.name}`"))
        text = object_text(o)
        if o.name in optional:  # a copy that comes and goes: its frames without it declare nothing
            text = f"#ifdef ({identifier(o.name)}) {text} #end"
        if o.appearance.texture is None:
            return _Chunk(text, loc, what)
        return _Chunk(text, loc, f"{what}'s texture", True, _texture_at(scene, o.name))

    camera_what = f"camera `{scene.camera_name}`" if len(scene.cameras) > 1 else "camera"

    w, h = scene.image_size
    header = (f"scenec {__version__}: scene `{scene.name}` from {scene_file}, image {w}x{h}, "
              f"camera `{scene.camera_name}`")
    parts = {
        "header": [_Chunk(header, None, "")],
        "camera": [_Chunk(pov_camera(scene.camera).rstrip("\n"), scene.camera_loc, camera_what)
                   if view is None else _Chunk(f'#include "{view}"', scene.camera_loc,
                                               f"{camera_what} and lights", file=view)],
        "lights": [] if view is not None else [_Chunk(light_text(light), light.loc, "light")
                                               for light in scene.lights],
        "background": [_Chunk(f"background {{ color rgb {vec(scene.background)} }}",
                              scene.background_loc, "background")],
        "includes": [include(o) for o in objects],
        "raw": [_raw_chunk(raw) for raw in scene.raw],
        "objects": [placed(o) for o in objects],
    }
    text, blocks = assemble(_template(), parts, scene, scene_file)
    return text, SourceMap(f"{scene.name}.pov", tuple(blocks))


def _texture_at(scene: Scene, name: str) -> tuple[Loc, ...]:
    """The object line's .place location when its texture is the user's text: that string."""
    loc = scene.texture_locs.get(name)
    return () if loc is None else (loc,)


def _raw_chunk(raw) -> _Chunk:
    if raw.include:
        return _Chunk(f'#include "{raw.include}"', raw.loc, f"file `{raw.written}`", True,
                      open_braces=raw.open_braces, file=raw.include)
    return _Chunk(raw.text, raw.loc, "`pov` text", True, raw.line_locs, raw.open_braces)


def view_include(scene: Scene, camera, lights, scene_file: str, origin: str) -> str:
    """One frame's `NAME.view.fNNN.inc`: the rendering camera and the lights at that frame,
    each after the `// FILE.place:LINE` comment of its statement, as the still .pov has them."""
    from .pov import light_text  # pov imports this module
    from .pov_camera import pov_camera

    def marked(loc, text: str) -> str:
        return text if loc is None else f"// {source_name(loc, scene, scene_file)}:{loc.line}\n{text}"

    blocks = [marked(scene.camera_loc, pov_camera(camera).rstrip("\n"))]
    blocks += [marked(light.loc, light_text(light)) for light in lights]
    return (f"// scenec {__version__}: {origin}\n"
            "// Generated: edit the scene file and recompile instead of editing this file.\n"
            + "\n".join(blocks) + "\n")
