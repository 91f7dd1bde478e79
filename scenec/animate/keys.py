"""Time in the language: the `animate` block and keyed settings.

A keyed item `span 0 0.4 at 0, 0.6 1 at 23` gives a setting's numbers at frames. Between keys
each number follows PCHIP (spline.interp.pchip, the floats of scipy's PchipInterpolator: a
monotone cubic, C1, no overshoot, so a span keyed inside [0, 1] stays inside it and a height
keyed positive stays positive); before the first key and after the last it holds. With two
keys PCHIP is the straight line between them: a model keyed from one span to another slides at
a constant speed. A vector (`location <x, y, z>`) is interpolated component by component, the
same way. A whole-number key (`samples`, `copies` ...) is interpolated as a number and rounded
to the nearest whole number (halves up).

Every number key of `place` and of its `springs { }` and `refine { }` blocks may be keyed,
and the numbers of `camera` and `light`. A keyed camera only moves the view: the paths were
sketched on the image of the camera at frame 0, so placement uses that one (Scene.sketch_camera
returns it); the frames' cameras and lights are written per frame (animate/compile.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import ir
from ..keys import REQUIRED, Key
from ..lang import schema
from ..lang.errors import Collector, Loc
from ..lang.parse import Item, Statement

MAX_FRAMES = 10_000
ANIMATE = {
    "frames": Key("int", REQUIRED, 1, MAX_FRAMES, "number of frames, numbered 0 .. N-1"),
    "fps": Key("float", 12.0, 0.1, 240.0, "frames per second of the GIF and MP4"),
}
# The keys that may be keyed, by block: every number key (whole numbers are rounded per frame).
# Choices and flags (`volume`, `solid`, `orthographic`, `shadowless` ...) hold for the whole
# animation, as do the shapes, transforms, appearance and gaits of solids and models.
KEYABLE = ("width", "height", "samples", "degree", "lattice", "span", "clearance", "copies",
           "spacing")
NESTED = {"springs": ("stiffness", "bending", "neighborhood", "threshold", "steps"),
          "refine": ("tolerance",)}
VIEW = {"camera": ("location", "look_at", "angle", "sky"), "light": ("location", "color")}


def _listed(keys) -> str:
    return ", ".join(f"`{k}`" for k in keys)


_CAN = (f"in `place`: {_listed(KEYABLE)}; in `springs {{ }}`: {_listed(NESTED['springs'])}; in "
        f"`refine {{ }}`: `tolerance`; in `camera`: {_listed(VIEW['camera'])}; in `light`: "
        f"{_listed(VIEW['light'])}")


def nearest(x: float) -> int:
    """The whole number nearest x, halves up (a keyed count's value at a frame)."""
    return int(math.floor(x + 0.5))


def read_animate(st: Statement, out: Collector) -> ir.Animation | None:
    reject_keys(st.items, "animate", out)
    v = schema.read_block("animate", st.items, ANIMATE, out, st.loc)
    if v["frames"] is None or v["fps"] is None:
        return None
    return ir.Animation(int(v["frames"]), float(v["fps"]), st.loc)


def reject_keys(items: tuple[Item, ...], what: str, out: Collector) -> None:
    """A located error for every keyed item in `items` (and blocks inside them): keys that
    cannot take values at frames."""
    for item in items:
        if item.keys:
            _cannot(item, what, out)
        if item.block:
            reject_keys(item.block, f"`{item.key}`", out)


def _cannot(item: Item, what: str, out: Collector) -> None:
    out.error(item.keys[0].frame.loc, f"`{item.key}` in {what} cannot take values at frames",
              "only numbers change from frame to frame (choices, flags, shapes, transforms and "
              "appearance hold for the whole animation); the keys that can: " + _CAN)


_KINDS = {"width": "length", "span": "floats"}  # a Track's kind when none is given


@dataclass(frozen=True)
class Track:
    """One keyed setting: its numbers at key frames. `unit` is "world" or "px" for `width`; a
    key of a block is named BLOCK.KEY (`springs.stiffness`). `kind` is the key's value kind
    (keys.Key.kind): "int" and "ints" are rounded to whole numbers at every frame."""

    key: str
    frames: tuple[int, ...]
    values: tuple[tuple[float, ...], ...]  # per key frame, the setting's numbers
    unit: str | None
    loc: Loc
    kind: str = ""

    def numbers(self, frames: np.ndarray) -> np.ndarray:
        """(len(frames), n) float: the numbers at `frames`, held outside the keys."""
        return interpolate(self.frames, self.values, frames)

    def setting(self, frame: int):
        """The setting's value at `frame`, in PlaceSettings' (or Camera's, Light's) form."""
        return self.settings(np.array([frame]))[0]

    def settings(self, frames: np.ndarray) -> list:
        """The setting's value at each of `frames` (one interpolation for them all)."""
        kind = self.kind or _KINDS.get(self.key.rpartition(".")[2], "float")
        rows = self.numbers(frames)
        if kind == "length":
            return [(self.unit, float(x[0])) for x in rows]
        if kind == "int":
            return [nearest(x[0]) for x in rows]
        if kind == "ints":
            return [tuple(nearest(c) for c in x) for x in rows]
        if kind in ("floats", "vec3"):
            return [tuple(float(c) for c in x) for x in rows]
        return [float(x[0]) for x in rows]


def interpolate(frames, values, at) -> np.ndarray:
    """(len(at), n) float: PCHIP through (frames[i], values[i]) at `at`, clamped to the ends."""
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).reshape(len(f), -1)
    t = np.clip(np.asarray(at, dtype=np.float64), f[0], f[-1])
    if len(f) == 1:
        return np.repeat(v, len(t), axis=0)
    from ..spline.interp import pchip  # scipy's PchipInterpolator, without scipy.interpolate

    return pchip(f, v, t)


def keyed_placement(st: Statement, placement: ir.Placement | None,
                    animation: ir.Animation | None, out: Collector) -> ir.Placement | None:
    """The placement with a Track per keyed setting of `st` (its static settings are frame 0's,
    as the first key's values hold before it). Keys outside 0 .. N-1, not increasing, of a key
    that cannot be keyed or of mixed units are located errors, as are keyed counts that do not
    fit together at some frame (samples against the lattice and degree)."""
    from ..place.settings import PLACE, REFINE, SPRINGS

    schemas = {"springs": SPRINGS, "refine": REFINE}
    tracks = []
    for item in st.items:
        if item.block and item.key in NESTED:
            for sub in item.block:
                if sub.block:
                    reject_keys(sub.block, f"`{sub.key}`", out)
                if sub.keys:
                    key = schemas[item.key].get(sub.key)
                    tracks += _keyed(sub, key, NESTED[item.key], f"`{item.key}`", animation, out,
                                     item.key)
        elif item.block:
            reject_keys(item.block, f"`{item.key}`", out)
        if item.keys:
            key = PLACE.get(item.key) or schema.APPEARANCE.get(item.key)
            tracks += _keyed(item, key, KEYABLE, "place", animation, out)
    if placement is None or not tracks:
        return placement
    n = animation.frames
    for track in tracks:
        if track.key == "span":
            spans = track.numbers(np.arange(n))
            bad = np.flatnonzero(spans[:, 0] >= spans[:, 1])
            if bad.size:
                out.error(track.loc, f"`span` needs U0 < U1 at every frame; at frame {bad[0]} "
                          f"it is {spans[bad[0], 0]:.4g} {spans[bad[0], 1]:.4g}",
                          "keep the start of each key below its end, with room between them")
                return None
    keyed = replace(placement, keyed=tuple(tracks))
    return keyed if _counts_fit(st, keyed, n, out) else None


def _counts_fit(st: Statement, placement: ir.Placement, frames: int, out: Collector) -> bool:
    """Keyed samples, lattice, degree or a width in pixels checked at every frame as a still
    block's are (settings.check_counts); the first frame that fails is reported."""
    from ..place.settings import check_counts

    counted = ("samples", "lattice", "degree", "width")
    tracks = [t for t in placement.keyed if t.key in counted]
    if not tracks:
        return True
    s = placement.settings
    base = {k: getattr(s, k) for k in counted}
    per_track = [(t.key, t.settings(np.arange(frames))) for t in tracks]
    seen: set = set()
    for k in range(frames):
        values = {**base, **{key: got[k] for key, got in per_track}}
        if repr(values) in seen:
            continue
        seen.add(repr(values))
        here = Collector()
        check_counts(values, placement.setting_locs, st, here)
        if here.errors:
            for e in here.errors:
                out.error(e.loc, f"at frame {k}: {e.message}", e.hint)
            return False
    return True


def keyed_view(st: Statement, kind: str, keys: dict, animation: ir.Animation | None,
               out: Collector) -> tuple[Track, ...]:
    """The Tracks of a `camera` or `light` statement (VIEW's keys); the others, keyed, are
    located errors."""
    tracks: list[Track] = []
    for item in st.items:
        if item.block:
            reject_keys(item.block, f"`{item.key}`", out)
        if item.keys:
            tracks += _keyed(item, keys.get(item.key), VIEW[kind], f"`{kind}`", animation, out)
    return tuple(tracks)


def _keyed(item: Item, key: Key | None, allowed, what: str, animation: ir.Animation | None,
           out: Collector, block: str | None = None) -> list[Track]:
    """[the item's Track] when its key may be keyed and its keys are good, else [] (with
    located errors; an unknown key is reported by read_block)."""
    if item.key not in allowed:
        if key is not None:
            _cannot(item, what, out)
        return []
    track = _track(item, key, animation, out, block)
    return [] if track is None else [track]


def _track(item: Item, key: Key, animation: ir.Animation | None,
           out: Collector, block: str | None = None) -> Track | None:
    at = item.keys[0].frame.loc
    if animation is None:
        out.error(at, f"`{item.key}` takes values at frames, but the scene has no `animate` block",
                  "add `animate { frames 24 }`")
        return None
    frames: list[int] = []
    values: list[tuple[float, ...]] = []
    units: set[str] = set()
    ok = True
    for i, kf in enumerate(item.keys):
        f = kf.frame.value
        if not float(f).is_integer() or not 0 <= f < animation.frames:
            out.error(kf.frame.loc, f"frame {f:g} is outside the animation's frames 0 .. "
                      f"{animation.frames - 1}", f"`animate` at line {animation.loc.line} has "
                      f"`frames {animation.frames}`; key whole frames in that range")
            ok = False
            continue
        if frames and f <= frames[-1]:
            out.error(kf.frame.loc, f"frame {f:g} comes after frame {frames[-1]} in `{item.key}`",
                      "write the keys in increasing frame order, each frame once")
            ok = False
            continue
        # the first key's values are checked by read_block (they are the item's values)
        value = schema.convert(item.key, key, Item(item.key, kf.loc, kf.values), Collector()
                               if i == 0 else out)
        if value is None:
            ok = False
            continue
        if key.kind == "length":
            units.add(value[0])
            value = (value[1],)
        elif not isinstance(value, tuple):
            value = (value,)
        frames.append(int(f))
        values.append(tuple(float(c) for c in value))
    if len(units) > 1:
        out.error(at, "`width` keys mix world units and pixels", "key every width in one unit")
        ok = False
    if not ok:
        return None
    name = f"{block}.{item.key}" if block else item.key
    return Track(name, tuple(frames), tuple(values), units.pop() if units else None, item.loc,
                 key.kind)


def _settings_at(settings, tracks: tuple[Track, ...], frame: int):
    """settings with the keyed values at `frame` (a block's key replaced in the block's dict)."""
    changes: dict = {}
    for t in tracks:
        if "." in t.key:
            block, key = t.key.split(".")
            inner = dict(changes.get(block) or getattr(settings, block) or {})
            inner[key] = t.setting(frame)
            changes[block] = inner
        else:
            changes[t.key] = t.setting(frame)
    return replace(settings, **changes)


def at_frame(placement: ir.Placement, frame: int) -> ir.Placement:
    """The placement with its keyed settings at `frame`, its model posed by its gait there."""
    from .gait import pose_at

    if not placement.keyed:
        return placement
    return pose_at(replace(placement, settings=_settings_at(placement.settings, placement.keyed, frame)),
                   frame)


def settings_at(placement: ir.Placement, frame: int):
    """What makes placement's mesh at `frame`: whether it is there (a row's keyed `copies`),
    its settings there and, with a gait, the distance it has travelled (animate/gait.py)."""
    from .gait import distance

    settings = placement.settings
    if placement.keyed:
        settings = _settings_at(settings, placement.keyed, frame)
    return (placement.present_at(frame), settings,
            distance(placement, frame) if placement.model.gait is not None else None)


# ---- the view: cameras and lights at a frame --------------------------------------------------

def camera_at(named: ir.SceneCamera, frame: int):
    """The camera of `named` at `frame` (its frame-0 camera when it is not keyed)."""
    if not named.keyed:
        return named.camera
    return replace(named.camera, **{t.key: t.setting(frame) for t in named.keyed})


def light_at(light: ir.Light, frame: int) -> ir.Light:
    if not light.keyed:
        return light
    return replace(light, **{t.key: t.setting(frame) for t in light.keyed})


def view_keyed(scene: ir.Scene) -> bool:
    """Does what POV-Ray sees from change between frames (the rendering camera or a light)?"""
    return scene.animation is not None and (bool(scene.render_camera.keyed)
                                            or any(light.keyed for light in scene.lights))


def view_at(scene: ir.Scene, frame: int):
    """(camera, lights) that render `frame`."""
    return (camera_at(scene.render_camera, frame),
            tuple(light_at(light, frame) for light in scene.lights))


def views(scene: ir.Scene) -> list[tuple]:
    """view_at for every frame, each track interpolated once for them all."""
    frames = np.arange(scene.animation.frames)

    def over(tracks, value) -> list:
        per = [(t.key, t.settings(frames)) for t in tracks]
        return [replace(value, **{key: got[k] for key, got in per}) if per else value
                for k in frames]

    named = scene.render_camera
    cameras = over(named.keyed, named.camera)
    lights = [over(light.keyed, light) for light in scene.lights]
    return [(cameras[k], tuple(per[k] for per in lights)) for k in frames]


def check_cameras(named: ir.SceneCamera, frames: int, out: Collector) -> None:
    """A keyed camera must be a camera at every frame (look_at away from location, sky not
    along the view): the first frame that is not is a located error."""
    if not named.keyed:
        return
    per = [(t, t.settings(np.arange(frames))) for t in named.keyed]
    for k in range(frames):
        try:
            replace(named.camera, **{t.key: got[k] for t, got in per})
        except ValueError as exc:
            out.error(per[0][0].loc, f"camera `{named.name}` at frame {k}: {exc}",
                      "key `location`, `look_at` and `sky` so that the camera looks somewhere "
                      "at every frame")
            return
