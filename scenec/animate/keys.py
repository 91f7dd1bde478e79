"""Time in the language: the `animate` block and keyed `place` settings.

A keyed item `span 0 0.4 at 0, 0.6 1 at 23` gives a setting's numbers at frames. Between keys
each number follows scipy's PchipInterpolator (a monotone cubic: C1, no overshoot, so a span
keyed inside [0, 1] stays inside it and a height keyed positive stays positive); before the
first key and after the last it holds. With two keys PCHIP is the straight line between them:
a model keyed from one span to another slides at a constant speed.
"""

from __future__ import annotations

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
# The `place` keys that may be keyed: numbers whose change is smooth; and in its blocks.
KEYABLE = ("width", "height", "span", "clearance", "spacing")
NESTED = {"springs": ("stiffness", "bending", "threshold"), "refine": ("tolerance",)}
_CAN = (", ".join(f"`{k}`" for k in KEYABLE) + "; in `springs { }` "
        + ", ".join(f"`{k}`" for k in NESTED["springs"]) + "; in `refine { }` `tolerance`")


def read_animate(st: Statement, out: Collector) -> ir.Animation | None:
    reject_keys(st.items, "animate", out)
    v = schema.read_block("animate", st.items, ANIMATE, out, st.loc)
    if v["frames"] is None or v["fps"] is None:
        return None
    return ir.Animation(int(v["frames"]), float(v["fps"]), st.loc)


def reject_keys(items: tuple[Item, ...], what: str, out: Collector) -> None:
    """A located error for every keyed item in `items` (and blocks inside them): only the
    KEYABLE keys of `place` take values at frames."""
    for item in items:
        if item.keys:
            out.error(item.keys[0].frame.loc, f"`{item.key}` in {what} cannot take values at "
                      "frames", "keyed values (`... at FRAME, ...`) are for the `place` keys "
                      + _CAN)
        if item.block:
            reject_keys(item.block, f"`{item.key}`", out)


@dataclass(frozen=True)
class Track:
    """One keyed setting: its numbers at key frames. `unit` is "world" or "px" for `width`; a
    key of a block is named BLOCK.KEY (`springs.stiffness`)."""

    key: str
    frames: tuple[int, ...]
    values: tuple[tuple[float, ...], ...]  # per key frame, the setting's numbers
    unit: str | None
    loc: Loc

    def numbers(self, frames: np.ndarray) -> np.ndarray:
        """(len(frames), n) float: the numbers at `frames`, held outside the keys."""
        return interpolate(self.frames, self.values, frames)

    def setting(self, frame: int):
        """The setting's value at `frame`, in PlaceSettings' form."""
        x = tuple(float(c) for c in self.numbers(np.array([frame]))[0])
        if self.key == "width":
            return (self.unit, x[0])
        return x if self.key == "span" else x[0]


def interpolate(frames, values, at) -> np.ndarray:
    """(len(at), n) float: PCHIP through (frames[i], values[i]) at `at`, clamped to the ends."""
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64).reshape(len(f), -1)
    t = np.clip(np.asarray(at, dtype=np.float64), f[0], f[-1])
    if len(f) == 1:
        return np.repeat(v, len(t), axis=0)
    from scipy.interpolate import PchipInterpolator  # here: scipy.interpolate takes ~0.5 s to import

    return np.asarray(PchipInterpolator(f, v, axis=0)(t)).reshape(len(t), -1)


def keyed_placement(st: Statement, placement: ir.Placement | None,
                    animation: ir.Animation | None, out: Collector) -> ir.Placement | None:
    """The placement with a Track per keyed setting of `st` (its static settings are frame 0's,
    as the first key's values hold before it). Keys outside 0 .. N-1, not increasing, of a key
    that cannot be keyed or of mixed units are located errors."""
    from ..place.settings import PLACE, REFINE, SPRINGS

    schemas = {"springs": SPRINGS, "refine": REFINE}
    tracks = []
    for item in st.items:
        if item.block and item.key in NESTED:
            for sub in item.block:
                if sub.block:
                    reject_keys(sub.block, f"`{sub.key}`", out)
                if sub.keys:
                    track = _track(sub, schemas[item.key].get(sub.key), animation, out, item.key)
                    if track is not None:
                        tracks.append(track)
        elif item.block:
            reject_keys(item.block, f"`{item.key}`", out)
        if not item.keys:
            continue
        track = _track(item, PLACE.get(item.key), animation, out)
        if track is not None:
            tracks.append(track)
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
    return replace(placement, keyed=tuple(tracks))


def _track(item: Item, key: Key | None, animation: ir.Animation | None,
           out: Collector, block: str | None = None) -> Track | None:
    at = item.keys[0].frame.loc
    if item.key not in (NESTED[block] if block else KEYABLE):
        if key is not None:  # an unknown key is reported by read_block
            where = f" in `{block}`" if block else ""
            out.error(at, f"`{item.key}`{where} cannot take values at frames", "the keys that can: " + _CAN)
        return None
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
        if item.key == "width":
            units.add(value[0])
            value = (value[1],)
        elif item.key != "span":
            value = (value,)
        frames.append(int(f))
        values.append(tuple(float(c) for c in value))
    if len(units) > 1:
        out.error(at, "`width` keys mix world units and pixels", "key every width in one unit")
        ok = False
    if not ok:
        return None
    name = f"{block}.{item.key}" if block else item.key
    return Track(name, tuple(frames), tuple(values), units.pop() if units else None, item.loc)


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
    """What makes placement's mesh at `frame`: its settings there and, with a gait, the
    distance it has travelled (animate/gait.py)."""
    from .gait import distance

    settings = placement.settings
    if placement.keyed:
        settings = _settings_at(settings, placement.keyed, frame)
    return settings, (distance(placement, frame) if placement.model.gait is not None else None)
