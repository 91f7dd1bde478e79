"""`gait { ... }` in a `model`: its own periodic motion in its flat frame, before the FFD (paper
§4.3's two-level locomotion), driven by the distance the placement has travelled.

The body follows the FFD as its span moves along u; the gait poses the model in its own frame
for the distance it has come from the path's start, in the model's own length units:
d = u0 * L / (u1 - u0) for a span [u0, u1] and a model L long (the sum of such steps over the
frames when the span's length changes). So a foot in stance keeps its (u, v, w) while the body
moves on, and stays where it stands on the terrain; the snake's wave keeps its place on the
path while the body slides through it. Copies further along the path are further in their cycle.

Three kinds: the built-in `ant` (legs stepping in a tripod, tetrapod or wave pattern), the
built-in `snake` (lateral undulation), and a mesh sequence `mesh "walk_%02d.obj"` (the file
for the distance, cycled every `cycle`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import ir
from ..geometry import gaits, shapes
from ..geometry.load import load_mesh
from ..geometry.mesh import Mesh
from ..geometry.ops import flat_mesh
from ..geometry.transform import transform_mesh
from ..keys import REQUIRED, Key
from ..lang import schema
from ..lang.errors import Collector, Loc
from ..lang.parse import Item

_PHASE = Key("float", 0.0, 0.0, 1.0, doc="where in its cycle the model is at the path's start, "
             "a fraction of a cycle")
ANT_GAIT = {
    "stride": Key("float", None, 1e-6, 1e6, doc="distance the body moves per leg cycle, in the "
                  "model's units (default 0.3 x its length); each foot's stroke is duty x stride"),
    "lift": Key("float", None, 0.0, 1e6, doc="how high a foot rises at mid-swing, model units "
                "(default 0.05 x the length)"),
    "pattern": Key("enum", "tripod", choices=tuple(gaits.PATTERNS),
                   doc="which legs step together: tripod (3 and 3), tetrapod (pairs a third of "
                   "a cycle apart), wave (one leg at a time, hind to front)"),
    "duty": Key("float", None, 0.05, 0.95, doc="fraction of a cycle each foot is on the ground "
                "(default: tripod 0.5, tetrapod 2/3, wave 5/6)"),
    "phase": _PHASE,
}
SNAKE_GAIT = {
    "wavelength": Key("float", None, 1e-6, 1e6, doc="length of one wave of the body's track, "
                      "model units (default half the snake's length)"),
    "amplitude": Key("float", None, 0.0, 1e6, doc="sideways reach of the wave from the path, "
                     "model units (default wavelength / 12)"),
    "phase": _PHASE,
}
SEQUENCE_GAIT = {
    "cycle": Key("float", REQUIRED, 1e-6, 1e6, doc="distance over which the mesh sequence plays "
                 "once, in the meshes' units"),
    "phase": _PHASE,
}
GAITS = {"ant": ANT_GAIT, "snake": SNAKE_GAIT, "mesh": SEQUENCE_GAIT}
ENVELOPE_SAMPLES = 48  # poses per cycle whose bounds make the box mapped onto the FFD
MAX_SEQUENCE = 1000


@dataclass(frozen=True, eq=False)
class Gait:
    """A model's motion: `pose(d, smooth)` is its mesh in the model frame after travelling d
    (model units). `box` (lo, hi) bounds every pose: it, not a pose's own bounds, is mapped
    onto the FFD's parametric box, so a lifted foot or a swinging head does not rescale the
    body."""

    kind: str  # "ant", "snake" or "mesh"
    values: dict
    params: dict  # the shape's parameters (ant, snake)
    matrix: np.ndarray  # (4, 4) the model's transforms
    files: tuple[Path, ...] = ()
    ground: np.ndarray = field(default_factory=lambda: np.zeros(3))
    box: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0,) * 3, (0.0,) * 3)

    @property
    def period(self) -> float:
        """Model units per cycle."""
        v = self.values
        cycle = {"ant": "stride", "snake": "wavelength", "mesh": "cycle"}[self.kind]
        return v[cycle] * self.matrix[0, 0]

    def builder_mesh(self, distance: float, smooth: float) -> Mesh:
        """The pose in the shape's own frame, `distance` in its units."""
        v = self.values
        if self.kind == "mesh":
            return _load(self.files[self.sequence_index(distance)], smooth)
        if self.kind == "ant":
            offsets, duty = gaits.PATTERNS[v["pattern"]]
            phases = gaits.leg_phases(distance, v["stride"], v["phase"], offsets)
            feet = shapes.ant_legs(self.params)[2] + gaits.foot_offsets(
                phases, v["stride"], v["duty"], v["lift"])
            mesh = shapes.ant_mesh(self.params, feet)
            mesh = mesh.with_geometry(mesh.vertices + self.ground, mesh.faces, mesh.normals)
        else:
            mesh = gaits.undulate(rest_snake(self.params), distance,
                                  self.params["length"], v["wavelength"], v["amplitude"], v["phase"])
        return flat_mesh(mesh) if smooth <= 0 else mesh

    def sequence_index(self, distance: float) -> int:
        """Which file of a mesh sequence shows at `distance` (its units): floor(n frac(d /
        cycle + phase))."""
        n = len(self.files)
        return min(int(np.floor(n * np.mod(distance / self.values["cycle"] + self.values["phase"],
                                            1.0))), n - 1)

    def pose(self, distance: float, smooth: float) -> Mesh:
        """The model's mesh after `distance` model units along +x (its transforms applied)."""
        with np.errstate(all="ignore"):
            return transform_mesh(self.builder_mesh(distance / self.matrix[0, 0], smooth),
                                  self.matrix)


def rest_snake(params: dict) -> Mesh:
    """The built-in snake of `params` at rest, built once per parameters: the envelope's 48
    poses, every frame's pose and the bend check all start from it (2.5 ms a build). Each call
    gets its own writable copies (the faces pass through to the placement's kernels, whose
    ahead-of-time variants take writable arrays)."""
    rest = _rest_snake(tuple(sorted(params.items())))
    return rest.with_geometry(rest.vertices.copy(), rest.faces.copy(), rest.normals.copy())


@lru_cache(maxsize=16)
def _rest_snake(params: tuple) -> Mesh:
    mesh = shapes.SHAPES["snake"].make(dict(params))
    for array in (mesh.vertices, mesh.faces, mesh.normals):  # shared: nobody may change it
        array.flags.writeable = False
    return mesh


@lru_cache(maxsize=256)
def _load(path: Path, smooth: float) -> Mesh:
    return load_mesh(path, smooth)


# ---- reading the block ------------------------------------------------------------------------

_FORMAT = re.compile(r"%(0?)(\d*)d")


def sequence_files(pattern: Path) -> list[Path]:
    """The files of a mesh sequence `walk_%02d.obj`: numbered consecutively from 0 or 1.
    ValueError (the message for the scene's author) when none matches or one is missing."""
    name = pattern.name
    found = list(_FORMAT.finditer(name))
    if len(found) != 1 or name.count("%") != 1:
        raise ValueError(f"`{name}` must hold one number format, `%d` or e.g. `%02d`")
    f = found[0]
    width = int(f.group(2) or 0)
    head, tail = name[:f.start()], name[f.end():]
    shape = re.compile(re.escape(head) + r"(\d+)" + re.escape(tail) + r"\Z")
    folder = pattern.parent
    numbers = sorted(int(m.group(1)) for p in (folder.iterdir() if folder.is_dir() else ())
                     if (m := shape.match(p.name)) and len(m.group(1)) >= width)
    if not numbers:
        raise ValueError(f"no file matches `{name}`")
    first = numbers[0]
    if first not in (0, 1):
        raise ValueError(f"the sequence starts at {head}{first:0{width}d}{tail}; number it from "
                         "0 or 1")
    want = range(first, numbers[-1] + 1)
    missing = sorted(set(want) - set(numbers))
    if missing:
        raise ValueError(f"`{head}{missing[0]:0{width}d}{tail}` of the sequence is missing "
                         f"(found {len(numbers)} of {first} .. {numbers[-1]})")
    if len(numbers) > MAX_SEQUENCE:
        raise ValueError(f"the sequence has {len(numbers)} files; the limit is {MAX_SEQUENCE}")
    return [folder / f"{head}{k:0{width}d}{tail}" for k in want]


def read_gait(item: Item, kind: str, params: dict | None, matrix: np.ndarray,
              files: list[Path], smooth: float, out: Collector) -> Gait | None:
    """The model's `gait { ... }` block for a shape of `kind` (its checked `params`), or None
    with located errors: keys of another kind's gait, a stride the legs cannot reach, a wave
    that folds the body, transforms that turn the model's +x."""
    if item.block is None:
        out.error(item.loc, "`gait` takes a block", "write `gait { stride 0.3 }`")
        return None
    keys = GAITS.get(kind)
    if keys is None:
        what = "a single mesh" if kind == "one mesh" else f"`{kind}`"
        out.error(item.loc, f"{what} has no gait", "a `gait` is for the built-in `ant` and "
                  "`snake` and for mesh sequences (`mesh \"walk_%02d.obj\"`)")
        return None
    n_errors = len(out.errors)
    for sub in item.block:
        other = [k for k, table in GAITS.items() if k != kind and sub.key in table]
        if sub.key not in keys and other:
            out.error(sub.loc, f"`{sub.key}` is a key of the {_kind_name(other[0])}'s gait",
                      f"the {_kind_name(kind)}'s gait takes " + ", ".join(f"`{k}`" for k in keys))
    values = schema.read_block("gait", tuple(i for i in item.block if i.key in keys or not any(
        i.key in t for t in GAITS.values())), keys, out, item.loc)
    if len(out.errors) > n_errors or params is None and kind != "mesh":
        return None
    lin = matrix[:3, :3]
    if not (lin[0, 0] > 0 and np.allclose(lin[1:, 0], 0.0) and np.allclose(lin[0, 1:], 0.0)):
        out.error(item.loc, "a model with a `gait` walks along its own +x, but its transforms "
                  "turn x", "rotate it only about x, and scale it; turn it in the scene with the "
                  "path instead")
        return None
    at = {i.key: i.loc for i in item.block}
    if kind == "ant":
        s = params["length"]
        values["stride"] = values["stride"] or 0.3 * s
        values["lift"] = 0.05 * s if values["lift"] is None else values["lift"]
        values["duty"] = values["duty"] or gaits.PATTERNS[values["pattern"]][1]
        if not _ant_fits(values, params, at, item.loc, out):
            return None
    elif kind == "snake":
        values["wavelength"] = values["wavelength"] or 0.5 * params["length"]
        if values["amplitude"] is None:
            values["amplitude"] = values["wavelength"] / 12.0
        bend = gaits.largest_bend(rest_snake(params), values["wavelength"], values["amplitude"])
        if bend > 0.5:
            most = 0.5 / bend * values["amplitude"]
            out.error(at.get("amplitude", at.get("wavelength", item.loc)),
                      f"the wave bends the snake so tightly that the inner side of a bend is "
                      f"squeezed by {100 * bend:.0f}% (at most 50%)",
                      f"lower `amplitude` to at most {most:.3g}, or lengthen `wavelength`")
            return None
    gait = Gait(kind, values, dict(params or {}), np.asarray(matrix, dtype=np.float64), tuple(files))
    if kind == "ant":
        gait = replace(gait, ground=shapes.ground_offset(shapes.ant_mesh(params)))
    return replace(gait, box=_envelope(gait, smooth))


def _kind_name(kind: str) -> str:
    return "mesh sequence" if kind == "mesh" else kind


def _farthest(params: dict, stride: float, duty: float, lift: float) -> float:
    """The largest hip-to-foot distance over one cycle as a fraction of the leg's reach."""
    hips, reach = shapes.ant_reach(params)
    feet = shapes.ant_legs(params)[2]
    farthest = 0.0
    for phase in np.linspace(0.0, 1.0, 97):  # a small loop over samples of one cycle (6 legs each)
        moved = feet + gaits.foot_offsets(np.full(6, phase), stride, duty, lift)
        farthest = max(farthest, float((np.linalg.norm(moved - hips, axis=1) / reach).max()))
    return farthest


REACH = 0.98  # a foot may be this far from its hip, as a fraction of thigh plus shin


def _ant_fits(values: dict, params: dict, at: dict, loc: Loc, out: Collector) -> bool:
    """Every foot within reach of its hip over the whole cycle, and a lift below the hips."""
    s = params["length"]
    if values["lift"] > 0.15 * s:
        out.error(at.get("lift", loc), f"`lift` {values['lift']:g} raises the feet above the "
                  f"ant's hips", f"use at most {0.15 * s:.3g} (0.15 x its length)")
        return False
    duty, lift = values["duty"], values["lift"]
    if _farthest(params, values["stride"], duty, lift) > REACH:
        low, high = 0.0, values["stride"]
        for _ in range(30):  # bisection on the stride: the reach grows with it
            mid = 0.5 * (low + high)
            low, high = (mid, high) if _farthest(params, mid, duty, lift) <= REACH else (low, mid)
        out.error(at.get("stride", loc), f"a stroke of duty x stride = {duty * values['stride']:.3g}"
                  " takes the feet out of the legs' reach",
                  f"with `duty {duty:.3g}` the stride can be at most {low:.3g}")
        return False
    return True


def _envelope(gait: Gait, smooth: float):
    """(lo, hi) of every pose: ENVELOPE_SAMPLES poses over one cycle (each sequence file)."""
    if gait.kind == "mesh":
        meshes = [transform_mesh(_load(f, smooth), gait.matrix) for f in gait.files]
    else:
        period = gait.period
        meshes = [gait.pose(d, smooth) for d in np.arange(ENVELOPE_SAMPLES) * period / ENVELOPE_SAMPLES]
    lo = np.min([m.bounds[0] for m in meshes], axis=0)
    hi = np.max([m.bounds[1] for m in meshes], axis=0)
    if gait.kind == "snake":  # the exact sideways bound: |z| <= amplitude + the body's half-width
        a = gait.values["amplitude"] * abs(gait.matrix[2, 2])
        rest_lo, rest_hi = transform_mesh(rest_snake(gait.params), gait.matrix).bounds
        lo[2], hi[2] = min(lo[2], rest_lo[2] - a), max(hi[2], rest_hi[2] + a)
    return tuple(float(c) for c in lo), tuple(float(c) for c in hi)


# ---- distance travelled and the pose at a frame -----------------------------------------------

SUBSTEPS = 32  # per frame, summing a span whose length changes


def distance(placement: ir.Placement, frame: int) -> float:
    """Model units from the path's start at `frame`: u0 * L / w for a span [u0, u0 + w], L the
    box's length; a keyed span whose length changes sums du0 * L / w over the frames."""
    box = placement.model.box
    length = box[1][0] - box[0][0]
    track = next((t for t in placement.keyed if t.key == "span"), None)
    if track is None:
        span = placement.settings.span
        return 0.0 if span is None else span[0] * length / (span[1] - span[0])
    t = np.linspace(0.0, frame, SUBSTEPS * frame + 1)
    spans = track.numbers(t)
    width = spans[:, 1] - spans[:, 0]
    if np.ptp(width) <= 1e-12 * width.max():
        return float(spans[-1, 0] * length / width[-1])
    mid = 0.5 * (width[1:] + width[:-1])
    return float(spans[0, 0] * length / width[0] + np.sum(np.diff(spans[:, 0]) * length / mid))


def pose_at(placement: ir.Placement, frame: int) -> ir.Placement:
    """The placement with its model posed for `frame` (itself when its model has no gait)."""
    gait = placement.model.gait
    if gait is None:
        return placement
    mesh = gait.pose(distance(placement, frame), placement.appearance.smooth)
    return replace(placement, model=replace(placement.model, mesh=mesh))
