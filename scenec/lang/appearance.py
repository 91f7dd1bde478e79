"""The appearance keys of a block (pigment, finish { }, texture): one reader, for solids, models
and placements alike."""

from __future__ import annotations

from .. import ir
from . import schema
from .errors import Collector
from .parse import Item


def appearance_of(values: dict, items: tuple[Item, ...], out: Collector,
                  base: ir.Appearance | None = None) -> ir.Appearance:
    """pigment, finish { }, texture and smooth of a block, over `base` (what is not given is
    kept)."""
    base = base or ir.Appearance()
    given_smooth = any(item.key == "smooth" for item in items)  # else the base's, not the default
    finish: dict[str, float] = {}
    given = False
    for item in items:
        if item.key != "finish":
            continue
        if item.block is None:
            out.error(item.loc, "`finish` takes a block", "write `finish { diffuse 0.7 specular 0.3 }`")
        elif given:
            out.error(item.loc, "`finish` is given twice")
        else:
            given = True
            finish = schema.read_block("finish", item.block, schema.FINISH, out, item.loc)
    return ir.Appearance(
        values.get("pigment") or base.pigment,
        tuple(sorted((k, v) for k, v in finish.items() if v is not None)) if given else base.finish,
        values.get("texture") or base.texture,
        values["smooth"] if given_smooth and values.get("smooth") is not None else base.smooth)
