"""The per-frame compile: every frame's placements, each distinct one computed and written once.

A placement changes between frames when it is keyed, or when it rests on an earlier `solid yes`
placement that changes. Unchanged placements and the solids are placed and written once, as in
a still compile (`OBJECT.inc`). A changing placement gets one `OBJECT.fNNN.inc` per distinct
mesh (frames whose settings are equal share the computation and the file, named for the first
of them) and an `OBJECT.inc` that picks the frame's file with POV-Ray's `#switch` on
`frame_number`. `NAME.pov` is the still scene's, unchanged, and `NAME.ini` holds the frame range,
so `povray NAME.ini` renders the animation by hand (frame_number 0 .. N-1, clock 0 .. 1).
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import replace
from pathlib import Path

from .. import __version__
from ..compile import CompileResult, Progress, check_emittable, emit_objects
from ..emit.files import write_set
from ..emit.pov import EmitObject, mesh2_include_bytes, scene_files
from ..ir import Scene
from ..lang.errors import Collector
from ..progress import as_progress
from .keys import at_frame, settings_at


def frame_digits(frames: int) -> int:
    return max(3, len(str(frames - 1)))


def frame_inc_name(name: str, frame: int, frames: int) -> str:
    return f"{name}.f{frame:0{frame_digits(frames)}d}.inc"


def changing(scene: Scene) -> list[bool]:
    """Per placement: does it change between frames (keyed, a copy that comes and goes, or on
    a changing `solid yes`)?"""
    out, below = [], False
    for p in scene.placements:
        moves = bool(p.keyed) or bool(p.present) or below
        out.append(moves)
        below = below or (moves and p.settings.solid)
    return out


def frame_key(scene: Scene, index: int, frame: int) -> str:
    """What placement `index` depends on at `frame`: its settings and those of the placements
    before it (they may be terrain under it). Equal keys give equal meshes."""
    return repr([settings_at(p, frame) for p in scene.placements[:index + 1]])


def place_frames(scene: Scene, progress: Progress | None = None, warm_start: bool = True):
    """(static, frames, warnings): `static[i]` is placement i's Placed when it does not change,
    else None; `frames[i][k]` is its Placed at frame k (the same object for equal frame keys),
    None where it is not there (a copy of a keyed `copies` past that frame's count).
    warm_start: springs start each frame from the previous frame's rest state (False: from the
    taut string, as a still does; bench/animate.py compares the two)."""
    from ..place.stage import place_one, row_terrain
    from ..raycast import Raycaster

    n = scene.animation.frames
    moves = changing(scene)
    out = Collector()
    bar = as_progress(progress).task("place frames", total=n, unit="frame")
    base = Raycaster([solid.mesh for solid in scene.solids])
    static: list = [None] * len(scene.placements)
    frames: list[list] = [[] for _ in scene.placements]
    done: dict[str, object] = {}
    framed: list = []  # (frame, warning) of the changing placements
    # each changing placement's springs start from the previous frame's rest state (warm start:
    # a frame follows from the one before, and settles in fewer passes)
    warm: list[dict] = [{} for _ in scene.placements]
    # contact surfaces and volumes that frames and copies share (stage._surface_key: a keyed
    # span moves the model through one volume; springs' warm starts make each frame its own)
    surfaces: dict = {}
    start = time.perf_counter()
    for k in range(n):
        raycaster = base
        rows: dict = {}
        for i, placement in enumerate(scene.placements):
            route = row_terrain(placement, raycaster, rows)
            if not moves[i]:
                if static[i] is None:
                    static[i] = place_one(scene.sketch_camera(placement.path), raycaster, placement, out,
                                          route_raycaster=route)
                placed = static[i]
            elif not placement.present_at(k):
                frames[i].append(None)
                continue
            else:
                key = frame_key(scene, i, k)
                if key not in done:
                    here = Collector()
                    done[key] = place_one(scene.sketch_camera(placement.path), raycaster,
                                         at_frame(placement, k), here,
                                         warm=warm[i] if warm_start else None, route_raycaster=route,
                                         shared=surfaces)
                    framed += [(k, w) for w in here.warnings]
                placed = done[key]
                frames[i].append(placed)
            if placement.settings.solid:
                raycaster = raycaster.with_mesh(placed.mesh)
        bar.advance(1, stage=f"{len(done)} distinct")
        if progress and not isinstance(progress, Progress):  # a plain callable: lines
            elapsed = time.perf_counter() - start
            eta = elapsed / (k + 1) * (n - k - 1)
            progress(f"scenec: placed frame {k + 1}/{n} ({len(done)} distinct), ETA {eta:.0f} s")
    bar.close()
    return static, frames, out.warnings + per_frame_warnings(framed)


def per_frame_warnings(framed: list) -> list:
    """One warning per kind and place over the frames: those whose texts differ only in their
    numbers are one, printed with the frames it holds for and the first such frame's text."""
    groups: dict[tuple, list] = {}
    for k, w in framed:
        groups.setdefault((w.loc, re.sub(r"[-+]?\d[\d.]*", "#", w.message)), []).append((k, w))
    merged = []
    for items in groups.values():
        frames = sorted({k for k, _ in items})
        k, first = items[0]
        which = f"frame {k}" if len(frames) == 1 else f"frames {frame_ranges(frames)} (figures of frame {k})"
        merged.append(replace(first, message=f"{which}: {first.message}"))
    return merged


def frame_ranges(frames: list[int]) -> str:
    """[0, 1, 2, 5, 7, 8] -> "0-2, 5, 7-8"."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def dispatcher_inc(name: str, ident: str, files: list[str | None], frames: int, origin: str) -> str:
    """`OBJECT.inc` of a changing placement (or `NAME.view.inc`): one `#include` per run of
    frames that share a file; frames whose file is None include nothing (a copy not there)."""
    lines = [f"// scenec {__version__}: {origin}, {frames} frames",
             "// Generated: picks this frame's file by POV-Ray's frame_number (0 when not animating).",
             f"#ifndef (scenec_inc_{ident[len('scenec_'):]}_frames)",
             f"#declare scenec_inc_{ident[len('scenec_'):]}_frames = 1;",
             "#switch (frame_number)"]
    k = 0
    while k < frames:
        j = k
        while j + 1 < frames and files[j + 1] == files[k]:
            j += 1
        case = f"#case ({k})" if j == k else f"#range ({k}, {j})"
        lines.append(f'  {case} #include "{files[k]}" #break' if files[k] is not None
                     else f"  {case} #break  // `{name}` is not there")
        k = j + 1
    lines += [(f'  #else #error concat("scenec: `{name}` has frames 0 to {frames - 1}, not ", '
              'str(frame_number, 0, 0))'), "#end", "#end", ""]
    return "\n".join(lines)


def scene_ini(scene: Scene, scene_file: str) -> str:
    """`NAME.ini`: `povray NAME.ini` renders frames 0 .. N-1 to NAME0.png ... (clock 0 .. 1),
    with the settings `scenec render` uses (one thread and no jitter keep frames deterministic)."""
    a = scene.animation
    return "\n".join([
        (f"; scenec {__version__}: animation of `{scene.name}` from {scene_file}, {a.frames} frames "
        f"at {a.fps:g} fps"),
        "; render it by hand with `povray " + f"{scene.name}.ini`",
        f"Input_File_Name={scene.name}.pov",
        f"Width={scene.width}", f"Height={scene.height}",
        "Initial_Frame=0", f"Final_Frame={a.frames - 1}",
        "Initial_Clock=0", "Final_Clock=1", "Cyclic_Animation=off",
        "Output_File_Type=N", "Display=off", "Work_Threads=1",
        "Antialias=on", "Antialias_Threshold=0.1", "Sampling_Method=2", "Antialias_Depth=2",
        "Jitter=off", ""])


def compile_animation(scene: Scene, outdir: Path, scene_file: str,
                      progress: Progress | None = None) -> CompileResult:
    """Place every frame and write the animation's files atomically (all or none)."""
    start = time.perf_counter()
    n = scene.animation.frames
    static, frames, warnings = place_frames(scene, progress)
    # each object's .pov line and texture; a copy not there at frame 0 lends its first frame's
    frame0 = [static[i] if static[i] is not None else next(p for p in frames[i] if p is not None)
              for i in range(len(scene.placements))]
    objects = emit_objects(scene, scene_file, frame0)
    files: dict[Path, str | bytes | tuple] = {}
    frame_reports: dict[str, dict] = {}
    for i, placement in enumerate(scene.placements):
        if static[i] is not None:
            continue
        obj = objects[len(scene.solids) + i]
        names: list[str | None] = []
        written: dict[int, str] = {}  # id of a Placed -> its file
        reports: dict[str, dict] = {}
        for k, placed in enumerate(frames[i]):
            if placed is None:
                names.append(None)
                continue
            if id(placed) not in written:
                check_emittable(scene, [placed])
                name = frame_inc_name(placement.name, k, n)
                written[id(placed)] = name
                files[outdir / name] = mesh2_include_bytes(
                    replace(obj, mesh=placed.mesh, origin=f"{obj.origin}, frame {k}"), scene_file)
                reports[name] = {"frames": [], "span": placed.report["span"],
                                 "warnings": placed.report["warnings"]}
            names.append(written[id(placed)])
            reports[written[id(placed)]]["frames"].append(k)
        frame_reports[placement.name] = reports
        files[outdir / f"{placement.name}.inc"] = dispatcher_inc(
            placement.name, _ident(obj), names, n, obj.origin)
    check_emittable(scene, [p for p in static if p is not None])
    view, view_report = _view_files(scene, outdir, scene_file, files)
    optional = frozenset(p.name for p in scene.placements if p.present)
    changing_names = frozenset(p.name for i, p in enumerate(scene.placements) if static[i] is None)
    still = scene_files(scene, objects, outdir, scene_file, skip=changing_names, view=view,
                        optional=optional)
    for path, data in still.items():
        files.setdefault(path, data)
    files[outdir / f"{scene.name}.ini"] = scene_ini(scene, scene_file)
    animation = {"frames": n, "fps": scene.animation.fps, "changing": frame_reports}
    if view_report:
        animation["view"] = view_report
    report = {
        "scene": scene_file, "seconds": round(time.perf_counter() - start, 4),
        "animation": animation,
        "placements": {p.placement.name: p.report for p in static if p is not None},
    }
    files[outdir / "report.json"] = json.dumps(report, indent=2, sort_keys=True) + "\n"
    write_set(outdir, files)
    return CompileResult(outdir / f"{scene.name}.pov", sorted(files), report, frame0, warnings)


def view_name(scene: Scene) -> str:
    return f"{scene.name}.view.inc"


def _view_files(scene: Scene, outdir: Path, scene_file: str, files: dict) -> tuple[str | None, dict]:
    """With a keyed rendering camera or light: `NAME.view.fNNN.inc` per distinct view (the
    camera and every light at that frame; frames that see the same share one, named for the
    first) and the dispatcher `NAME.view.inc`, into `files`. Returns (the dispatcher's name,
    report.json's `view`), or (None, {}) when the view holds still. Placement never reads
    these: the paths were sketched on the camera at frame 0 (keys.py)."""
    from ..emit.pov_scene import view_include
    from .keys import view_keyed, views

    if not view_keyed(scene):
        return None, {}
    n = scene.animation.frames
    dispatcher = view_name(scene)
    origin = f"camera `{scene.camera_name}` and lights of `{scene.name}` from {scene_file}"
    by_text: dict[str, str] = {}
    names: list[str] = []
    entries: dict[str, dict] = {}
    for k, (camera, lights) in enumerate(views(scene)):
        body = view_include(scene, camera, lights, scene_file, origin)
        if body not in by_text:
            name = frame_inc_name(f"{scene.name}.view", k, n)
            by_text[body] = name
            entries[name] = {"frames": []}
            files[outdir / name] = body.replace(f"{origin}\n", f"{origin}, frame {k}\n", 1)
        names.append(by_text[body])
        entries[by_text[body]]["frames"].append(k)
    files[outdir / dispatcher] = dispatcher_inc(f"{scene.name}.view", "scenec_view", names, n, origin)
    return dispatcher, {"dispatcher": dispatcher, "files": entries}


def _ident(obj: EmitObject) -> str:
    from ..emit.pov import identifier

    return identifier(obj.name)
