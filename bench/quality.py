"""The placement-quality matrix of issue 9: terrains x cameras x models x volumes, each cell
compiled with default placement settings and its emitted mesh measured against the terrain by
`scenec.measure` (outside the pipeline). Prints one row per cell with a PASS/FAIL mark per column.

    .venv/bin/python bench/quality.py                      # the whole matrix (a few minutes)
    .venv/bin/python bench/quality.py --filter stairs_a    # cells whose name contains it
    .venv/bin/python bench/quality.py --json q.json --render sheets/   # + contact sheets

A cell's path is sketched by choosing 3D points on the terrain along the intended route and
projecting them through the scene's camera (`Camera.project`), so every path lies on its
terrain. Cameras look at the route's centre: `e15`, `e35`, `e60` from the front-left (35 degrees
round from -z toward -x, as the example scenes do), `side` from straight in front of the route's
side (-z), 50 degrees above it, so that stair risers are edge-on.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scenec.camera import Camera
from scenec.compile import compile_scene
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from scenec.measure import Terrain, measure, terrain

ROOT = Path(__file__).resolve().parent.parent
TUBE = ROOT / "tests" / "assets" / "tube.obj"
IMAGE = (320, 240)
ANGLE = 55.0

HEADER = """image  {{ width {w} height {h} }}
camera {{ location <{loc}>  look_at <{at}>  angle {angle} }}
light  {{ location <-12, 18, -10> }}
light  {{ location <9, 7, -11>  color <0.35, 0.35, 0.4>  shadowless }}
background <0.62, 0.72, 0.86>
"""
FLOOR = "solid floor { plane { size 40 }  pigment <0.85, 0.82, 0.76> }\n"

MODELS = {
    "tube": (f'model tube {{ mesh "{TUBE}"  pigment <0.25, 0.55, 0.2> }}\n', 6.0),
    "car": ("model car { car { length 2.5  width 1.1  height 0.9 }  pigment <0.8, 0.2, 0.15> }\n", 2.5),
    "rug": ("model rug { rug { length 3  width 1.2  thickness 0.06 }  pigment <0.3, 0.35, 0.7> }\n", 3.0),
}
CAMERAS = {"e15": (35.0, 15.0), "e35": (35.0, 35.0), "e60": (35.0, 60.0), "side": (0.0, 50.0)}


@dataclass(frozen=True)
class Ground:
    """A terrain of the matrix: its solids and where a route over it runs.

    route(terrains, length) -> (k, 3) points on the terrain, in order, about 1.2 x length long.
    """

    name: str
    solids: str
    route: Callable[[list[Terrain], float], np.ndarray]


def _drop(terrains: list[Terrain], xz: np.ndarray) -> np.ndarray:
    """(k, 3) first terrain points straight below (k, 2) xz positions, from y = 50."""
    origins = np.c_[xz[:, 0], np.full(len(xz), 50.0), xz[:, 1]]
    down = np.broadcast_to([0.0, -1.0, 0.0], origins.shape)
    best = np.full(len(xz), np.inf)
    for t in terrains:
        loc, ray, _ = t.rays.intersects_location(origins, down, multiple_hits=False)
        np.minimum.at(best, ray, 50.0 - loc[:, 1])
    if not np.isfinite(best).all():
        raise ValueError("a route point is over no terrain")
    origins[:, 1] -= best
    return origins


def _along_x(start: float, lo: float, hi: float, z: float = 0.0, points: int = 8):
    """A route straight along +x from `start` (clamped to [lo, hi]), 1.2 model lengths of
    horizontal run, shortened to fit."""
    def route(terrains: list[Terrain], length: float) -> np.ndarray:
        x0 = max(lo, start)
        x1 = min(hi, x0 + 1.2 * length + 0.3)
        x = np.linspace(x0, x1, points)
        return _drop(terrains, np.c_[x, np.full(points, z)])
    return route


def _centred_x(centre: float, lo: float, hi: float, points: int = 8):
    """A route along +x centred on a feature at x = centre."""
    def route(terrains: list[Terrain], length: float) -> np.ndarray:
        half = 0.6 * length + 0.3
        x = np.linspace(max(lo, centre - half), min(hi, centre + half), points)
        return _drop(terrains, np.c_[x, np.zeros(points)])
    return route


def _around_jar(y: float, points: int = 9):
    """A route around the jar's front (-z) side at height y: horizontal rays toward the axis."""
    def route(terrains: list[Terrain], length: float) -> np.ndarray:
        radius = 2.5  # the jar's radius near y = 1.4; 1.15 lengths of arc centred on -z
        half = min(0.5 * 1.15 * length / radius, 0.47 * math.pi)
        theta = 1.5 * math.pi + np.linspace(-half, half, points)
        direction = -np.c_[np.cos(theta), np.zeros(points), np.sin(theta)]
        origins = -8.0 * direction + [0.0, y, 0.0]
        jar = terrains[-1]
        loc, ray, _ = jar.rays.intersects_location(origins, direction, multiple_hits=False)
        out = np.empty((points, 3))
        out[ray] = loc
        return out
    return route


GROUNDS = [
    Ground("stairs_a", FLOOR + "solid stairs { stairs { steps 6  rise 0.4  depth 1.0  width 3 }  "
           "pigment <0.72, 0.55, 0.38> }\n", _along_x(-1.2, -3.0, 5.85)),
    Ground("stairs_b", FLOOR + "solid stairs { stairs { steps 12  rise 0.3  depth 0.5  width 3 }  "
           "pigment <0.72, 0.55, 0.38> }\n", _along_x(-1.0, -3.0, 5.9)),
    Ground("cliff", FLOOR + "solid block { box { corner1 <-7, 0, -2>  corner2 <1, 1, 2> }  "
           "pigment <0.6, 0.55, 0.5> }\n", _centred_x(1.0, -6.5, 8.0)),
    Ground("bump", FLOOR + "solid bump { cylinder { base <2, 0, -2>  cap <2, 0, 2>  radius 0.45  "
           "segments 96 }  pigment <0.5, 0.45, 0.4> }\n", _centred_x(2.0, -6.0, 10.0)),
    Ground("sphere", FLOOR + "solid ball { sphere { center <2, 0.2, 0>  radius 1.5  segments 96 }  "
           "pigment <0.55, 0.5, 0.6> }\n", _centred_x(2.0, -6.0, 10.0)),
    Ground("heightfield", "solid hills { heightfield { size <18, 12>  resolution 96  amplitude 0.9  "
           "seed 7 }  pigment <0.45, 0.6, 0.35> }\n", _centred_x(0.0, -8.0, 8.0)),
    Ground("jar", FLOOR + "solid jar { jar { profile <0, 0> <2.1, 0> <2.55, 1.2> <2.4, 2.4> "
           "<1.6, 3.0> <1.6, 3.3>  segments 128 }  pigment <0.75, 0.4, 0.3> }\n", _around_jar(1.4)),
    Ground("gap", FLOOR + "solid left { box { corner1 <-7, 0, -2>  corner2 <1.5, 0.8, 2> }  "
           "pigment <0.6, 0.55, 0.5> }\nsolid right { box { corner1 <2.5, 0, -2>  corner2 <10, 0.8, 2> }  "
           "pigment <0.6, 0.55, 0.5> }\n", _centred_x(2.0, -6.0, 9.0)),
]


@dataclass
class Cell:
    """One matrix cell: a scene text to compile and how to measure its last placement."""

    name: str
    ground: Ground
    camera: str
    model: str
    volume: str
    extra: str = ""          # more statements before the measured placement (stacking)
    place_keys: str = ""     # keys of the measured placement (default settings: none)
    result: dict = field(default_factory=dict)


def cells() -> list[Cell]:
    """The matrix: every terrain with the tube from every camera in both volumes, the car and
    the rug from e35 in both volumes; plus a thin snake stacked on a rug's edge (`solid yes`)."""
    out = []
    for g in GROUNDS:
        for cam in CAMERAS:
            for vol in ("offset", "extrude"):
                out.append(Cell(f"{g.name}/{cam}/tube/{vol}", g, cam, "tube", vol))
        for model in ("car", "rug"):
            for vol in ("offset", "extrude"):
                out.append(Cell(f"{g.name}/e35/{model}/{vol}", g, "e35", model, vol))
    flat = Ground("rug_edge", FLOOR, _along_x(-1.5, -3.0, 4.0))
    for vol in ("offset", "extrude"):
        out.append(Cell(f"rug_edge/e35/snake/{vol}", flat, "e35", "snake", vol))
    return out


def _camera(points: np.ndarray, azimuth: float, elevation: float) -> tuple[Camera, np.ndarray]:
    """A camera looking at the route's centre from (azimuth, elevation), far enough back that
    the route fills the middle of the image; and the route's pixels (k, 2)."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    a, e = math.radians(azimuth), math.radians(elevation)
    toward = np.array([-math.sin(a) * math.cos(e), math.sin(e), -math.cos(a) * math.cos(e)])
    distance = 1.1 * float(np.ptp(points, axis=0).max()) + 3.0
    for _ in range(12):
        cam = Camera(tuple(centre + distance * toward), tuple(centre), ANGLE, *IMAGE)
        pixels, depth = cam.project(points)
        frac = pixels / IMAGE
        if (depth > 0).all() and np.all((frac > 0.04) & (frac < 0.96)):
            return cam, pixels
        distance *= 1.15
    raise ValueError("no camera distance frames the route")


def _resolve(text: str, folder: Path):
    path = folder / "cell.place"
    path.write_text(text)
    return resolve(SceneFile(path, parse_text(text, str(path)), (path,)))


def _vec(v) -> str:
    return ", ".join(f"{float(c):.4f}" for c in v)


def scene_text(cell: Cell, folder: Path) -> tuple[str, dict]:
    """The cell's scene file and facts about it (camera, route) for the report."""
    probe = _resolve(HEADER.format(w=IMAGE[0], h=IMAGE[1], loc="0, 5, -10", at="0, 0, 0",
                                   angle=ANGLE) + cell.ground.solids, folder)
    terrains = [terrain(s.mesh.vertices, s.mesh.faces) for s in probe.solids]
    text, length = _model_text(cell.model)
    route = cell.ground.route(terrains, length)
    if cell.ground.name == "rug_edge":  # the snake runs along the rug's +z edge
        route = route + [0.0, 0.06, 0.6]
    cam, pixels = _camera(route, *CAMERAS[cell.camera])
    head = HEADER.format(w=IMAGE[0], h=IMAGE[1], loc=_vec(cam.location), at=_vec(cam.look_at), angle=ANGLE)
    fractions = " ".join(f"<{x / IMAGE[0]:.4f}, {y / IMAGE[1]:.4f}>" for x, y in pixels)
    body = head + cell.ground.solids + text
    if cell.model == "snake":
        body += _rug_under(cam, route)
    body += f"path route {{ fractions {fractions} }}\n"
    body += f"place {cell.model} along route {{ volume {cell.volume} {cell.place_keys} }}\n"
    return body, {"route_length": float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())}


def _model_text(model: str) -> tuple[str, float]:
    if model == "snake":
        return "model snake { snake { length 3  radius 0.06 }  pigment <0.25, 0.55, 0.2> }\n", 3.0
    return MODELS[model]


def _rug_under(cam: Camera, snake_route: np.ndarray) -> str:
    """A rug laid flat (solid yes) whose +z edge runs under the snake's route."""
    line = snake_route - [0.0, 0.06, 0.6]
    start, end = line[0], line[0] + [4.0, 0.0, 0.0]
    pixels, _ = cam.project(np.stack([start, end]))
    fractions = " ".join(f"<{x / IMAGE[0]:.4f}, {y / IMAGE[1]:.4f}>" for x, y in pixels)
    return ("model rug { rug { length 3.6  width 1.2  thickness 0.06 }  pigment <0.3, 0.35, 0.7> }\n"
            f"path under {{ fractions {fractions} }}\n"
            "place rug along under { solid yes }\n")


def run_cell(cell: Cell, folder: Path) -> dict:
    """Compile the cell in-process and measure its last placement; the dict of metrics."""
    folder.mkdir(parents=True, exist_ok=True)
    text, facts = scene_text(cell, folder)
    scene = _resolve(text, folder)
    start = time.perf_counter()
    result = compile_scene(scene, folder / "out", "cell.place", export_ffd=True)
    seconds = time.perf_counter() - start
    placed = result.placed[-1]
    model = placed.placement.model.mesh
    terrains = [terrain(s.mesh.vertices, s.mesh.faces) for s in scene.solids]
    terrains += [terrain(p.mesh.vertices, p.mesh.faces) for p in result.placed[:-1]
                 if p.placement.settings.solid]
    ffd = dict(np.load(folder / "out" / f"{placed.placement.name}.ffd.npz"))
    extent = np.ptp(model.vertices, axis=0)
    height = float(placed.report["height"])
    metrics = measure(model.vertices, model.faces, placed.mesh.vertices, placed.mesh.faces, terrains,
                      height, 0.5 * float(extent[2]), ffd, tube=cell.model in ("tube", "snake"))
    metrics.update(facts, seconds=seconds, triangles=int(len(model.faces)),
                   warnings=len(result.warnings), pov=str(result.pov))
    return metrics


def warm_up(folder: Path) -> None:
    """Compile one small cell untimed, so numba's first compiles do not count as seconds."""
    run_cell(Cell("warm", GROUNDS[0], "e35", "car", "offset"), folder)


# (column, header, format, target test or None); a target returns True (pass), False or None (n/a)
COLUMNS = [
    ("penetration", "pen%", "{:6.2f}", lambda r: r["penetration"] <= 1.0),
    ("area_inside", "in%", "{:6.3f}", lambda r: r["area_inside"] <= 0.1),
    ("rest_median", "rest50", "{:6.2f}", lambda r: None if not r["rest_points"] else r["rest_median"] <= 2.0),
    ("rest_p95", "rest95", "{:6.1f}", lambda r: None if not r["rest_points"] else r["rest_p95"] <= 10.0),
    ("radius_mean", "rad", "{:6.1f}", lambda r: None if "radius_mean" not in r else r["radius_mean"] <= 3.0),
    ("radius_max", "radmx", "{:6.0f}", lambda r: None if "radius_max" not in r else r["radius_max"] <= 15.0),
    ("length", "len%", "{:+6.1f}", lambda r: abs(r["length"]) <= 5.0),
    ("stretch_p5", "st5", "{:5.2f}", None),
    ("stretch_p95", "st95", "{:5.2f}", None),
    ("folded_vertices", "foldV", "{:5d}", lambda r: r["folded_vertices"] == 0),
    ("folded_cells", "foldC", "{:5d}", None),
    ("piercing", "pierce", "{:6d}", lambda r: None if r["piercing_model"] else r["piercing"] == 0),
    ("seconds", "sec", "{:5.2f}", lambda r: None if r["triangles"] < 2000 else r["seconds"] <= 1.0),
]
TARGETS = ("targets: pen <= 1% of h, in <= 0.1% of skin area, rest50 <= 2% and rest95 <= 10% of h, "
           "rad mean <= 3% and max <= 15%, |len| <= 5%, 0 folded vertices, 0 piercing edges "
           "(model without any), <= 1 s for a 3k-triangle model; `*` marks a miss, `-` n/a")


def marks(r: dict) -> dict[str, bool | None]:
    """Per column: True pass, False fail, None no target (or not applicable)."""
    return {key: (test(r) if test and key in r else None) for key, _, _, test in COLUMNS}


def table(rows: list[tuple[str, dict]]) -> str:
    width = max([len(n) for n, _ in rows] + [10])
    lines = [f"{'cell':<{width}} " + " ".join(f"{h:>{len(fmt.format(0)) + 1}}" for _, h, fmt, _ in COLUMNS)
             + "  verdict  warnings"]
    for name, r in rows:
        if "error" in r:
            lines.append(f"{name:<{width}} ERROR {r['error']}")
            continue
        m = marks(r)
        cols = []
        for key, _, fmt, _ in COLUMNS:
            value = r.get(key)
            text = "-" if value is None else fmt.format(value)
            cols.append(text.rjust(len(fmt.format(0))) + ("*" if m[key] is False else " "))
        lines.append(f"{name:<{width}} " + " ".join(cols) + f"  {verdict(r)}  {r.get('warnings', 0)}")
    return "\n".join(lines)


def verdict(r: dict) -> str:
    """PASS; FAIL, with a located warning saying so; SILENT: a quality target missed (seconds
    aside: the machine's load decides those) and not one warning printed: what issue 9 forbids."""
    m = marks(r)
    if not any(v is False for v in m.values()):
        return "PASS"
    quality = any(v is False for k, v in m.items() if k != "seconds")
    return "SILENT" if quality and not r.get("warnings") else "FAIL"


def contact_sheets(rows: list[tuple[str, dict]], folder: Path) -> list[Path]:
    """Render every cell at 160 x 120 and tile each terrain's cells into one PNG (4 across),
    with a .txt next to it naming the tiles in reading order."""
    import OpenImageIO as oiio

    from scenec.render import render

    folder.mkdir(parents=True, exist_ok=True)
    groups: dict[str, list[tuple[str, np.ndarray]]] = {}
    for name, r in rows:
        if "pov" not in r:
            continue
        png = folder / "cells" / (name.replace("/", "_") + ".png")
        render(Path(r["pov"]), png, 160, 120)
        pixels = oiio.ImageBuf(str(png)).get_pixels(oiio.FLOAT)[:, :, :3]
        groups.setdefault(name.split("/")[0], []).append((name, pixels))
    out = []
    for ground, tiles in groups.items():
        across = 4
        down = -(-len(tiles) // across)
        sheet = np.ones((down * 122, across * 162, 3), np.float32)
        for i, (_, img) in enumerate(tiles):
            row, col = divmod(i, across)
            sheet[row * 122 + 1: row * 122 + 121, col * 162 + 1: col * 162 + 161] = img
        path = folder / f"{ground}.png"
        spec = oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, oiio.UINT8)
        image = oiio.ImageOutput.create(str(path))
        image.open(str(path), spec)
        image.write_image((np.clip(sheet, 0, 1) * 255 + 0.5).astype(np.uint8))
        image.close()
        (folder / f"{ground}.txt").write_text("\n".join(n for n, _ in tiles) + "\n")
        out.append(path)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--filter", default="", help="only cells whose name contains this")
    parser.add_argument("--json", type=Path, help="write every cell's metrics here")
    parser.add_argument("--render", type=Path, help="render every cell and write contact sheets here")
    args = parser.parse_args(argv)
    chosen = [c for c in cells() if args.filter in c.name]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        warm_up(Path(tmp) / "warm")
        for i, cell in enumerate(chosen):
            try:
                r = run_cell(cell, Path(tmp) / f"c{i}")
            except Exception as exc:  # a cell that cannot compile is a row, not the end of the run
                r = {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:120]}"}
            rows.append((cell.name, r))
            print(f"{cell.name}: {'error' if 'error' in r else 'done'}", file=sys.stderr, flush=True)
        print(TARGETS)
        print(table(rows))
        failing = sum(1 for _, r in rows if "error" in r or any(v is False for v in marks(r).values()))
        print(f"{len(rows) - failing} of {len(rows)} cells meet every target")
        silent = [n for n, r in rows if "error" not in r and verdict(r) == "SILENT"]
        named = (": " + ", ".join(silent)) if silent else ""
        print(f"{len(silent)} cells miss a target without a warning{named}")
        if args.render:
            for sheet in contact_sheets(rows, args.render):
                print(f"wrote {sheet}")
    if args.json:
        clean = {n: {k: v for k, v in r.items() if k != "pov"} for n, r in rows}
        args.json.write_text(json.dumps(clean, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
