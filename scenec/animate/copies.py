"""`copies N spacing D`: N copies of a placement in a row along its path (the paper's row of
ants, §4.3), copy i with the span moved D along u from copy i-1's (default D: the span's
length, end to end). Each copy is a placement of its own, in order, so with `solid yes` a later
copy rests on the earlier ones; keyed spans move every copy together. Every copy's route is found
on the terrain under the row (the earlier copies left out, contact.drape's `route_raycaster`) and
then lifted onto them: the camera sees an earlier copy's top and near side where the path was
sketched on the ground, and a route through those hits puts a copy beside the one under it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import ir
from ..lang.errors import Collector
from .keys import Track


def expand_copies(placement: ir.Placement, animation: ir.Animation | None,
                  out: Collector) -> list[ir.Placement]:
    """The placement as its copies, named `NAME_c1` ... (itself when `copies` is 1). A keyed
    `copies` gives as many copies as its largest count; copy i is there at the frames whose
    count (rounded) exceeds i (Placement.present), and nowhere else."""
    s = placement.settings
    keyed_count = next((t for t in placement.keyed if t.key == "copies"), None)
    at = placement.setting_locs.get("copies", placement.loc)
    frames_all = np.arange(animation.frames) if animation is not None else np.array([0])
    counts = (np.array(keyed_count.settings(frames_all)) if keyed_count is not None
              else np.full(len(frames_all), s.copies or 1))
    n = int(counts.max())
    if n == 1:
        if s.spacing is not None:
            out.warn(placement.setting_locs.get("spacing", at), "`spacing` without `copies` "
                     "does nothing", "add `copies N`")
        return [replace(placement, keyed=_without(placement.keyed, "copies"))]
    track = next((t for t in placement.keyed if t.key == "span"), None)
    keyed_spacing = next((t for t in placement.keyed if t.key == "spacing"), None)
    if s.span is None and track is None:
        out.error(at, f"`copies {n}` needs the first copy's `span`",
                  "write e.g. `span 0 0.2` (the copies follow it along the path)")
        return []
    moving = animation is not None and (track is not None or keyed_spacing is not None
                                        or keyed_count is not None)
    frames = frames_all if moving else np.array([0])
    counts = counts if moving else counts[:1]
    spans = track.numbers(frames) if track else np.tile(np.array(s.span, dtype=np.float64), (len(frames), 1))
    if keyed_spacing is not None:
        spacing = keyed_spacing.numbers(frames)[:, 0]
    else:
        spacing = np.full(len(frames), s.spacing if s.spacing is not None
                          else float(np.min(spans[:, 1] - spans[:, 0])))
    last = spans + (counts[:, None] - 1) * spacing[:, None]  # the last copy there at each frame
    if last[:, 1].max() > 1.0 + 1e-12:
        k = int(np.argmax(last[:, 1]))
        when = f" at frame {int(frames[k])}" if moving else ""
        out.error(at, f"the last of {int(counts[k])} copies would end at u = {last[k, 1]:.4g}"
                  f"{when}, past the path's end (1)", "use fewer `copies`, a smaller `spacing` "
                  "or `span`, or sketch a longer path")
        return []
    others = _without(placement.keyed, "span", "spacing", "copies")
    copies = []
    for i in range(n):
        if keyed_spacing is not None:
            # copy i's span at every frame (a key per frame: PCHIP passes through them, so each
            # frame's span is exactly the first copy's plus i spacings then)
            here = spans + i * spacing[:, None]
            keyed = others + (Track("span", tuple(int(f) for f in frames),
                                    tuple((float(a), float(b)) for a, b in here), None,
                                    keyed_spacing.loc, "floats"),)
            span = (float(here[0, 0]), float(here[0, 1]))
        else:
            d = float(i * spacing[0])
            keyed = others + tuple(replace(t, values=tuple((a + d, b + d) for a, b in t.values))
                                   for t in placement.keyed if t.key == "span")
            span = None if s.span is None else (s.span[0] + d, s.span[1] + d)
        there = counts > i
        present = () if there.all() else tuple(bool(x) for x in there)
        copies.append(replace(placement, name=f"{placement.name}_c{i + 1}", keyed=keyed,
                              settings=replace(s, span=span, copies=n), row=placement.name,
                              present=present))
    return copies


def _without(tracks: tuple[Track, ...], *keys: str) -> tuple[Track, ...]:
    return tuple(t for t in tracks if t.key not in keys)
