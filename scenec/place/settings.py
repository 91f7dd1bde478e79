"""The keys of a `place` block and the checked Placement they become."""

from __future__ import annotations

from .. import ir
from ..lang import schema
from ..lang.errors import Collector
from ..lang.parse import Statement
from ..lang.schema import Key

PLACE = {
    "width": Key("length", None, 0.0, doc="half-width d across the path: world units at the hit "
                 "depth, or `N px` (default: half the model's width)"),
    "height": Key("float", None, 1e-9, doc="height h of the volume above the terrain, world "
                  "units (default: the model's height)"),
    "volume": Key("enum", "offset", choices=("offset", "extrude"),
                  doc="F1: extrude along the view direction (Eq. 5); F2: offset along normals (Eq. 6)"),
    "samples": Key("ints", (96, 9), 2, 4096, "rays along and across the path", count=2),
    "degree": Key("int", 3, 1, 5, "degree of the contact surface and lattice (order = degree + 1)"),
    "lattice": Key("ints", None, 2, 1024, "control points NU NV NW (default from samples)", count=3),
    "span": Key("floats", None, 0.0, 1.0, "where the model lies along the path, U0 U1 "
                "(default: its own length from the start)", count=2),
    "on_miss": Key("enum", "error", choices=("error", "floor", "extend"),
                   doc="rays that hit nothing: an error, the lowest hit's level, or the neighbours' depth"),
    "solid": Key("bool", False, doc="the placed model joins the terrain for later placements"),
}


SUPPORTED = True


def read_placement(st: Statement, name: str, model: ir.Model | None, path: ir.Path2D | None,
                   out: Collector) -> ir.Placement | None:
    if not SUPPORTED:
        out.error(st.loc, "`place` is not supported yet",
                  "placements arrive with the placement stage; remove the statement to render the rest")
        return None
    n_errors = len(out.errors)
    values = schema.read_block(f"place `{name}`", st.items, {**PLACE, **schema.APPEARANCE},
                               out, st.loc, extra={"finish": schema.OBJECT_EXTRA["finish"]})
    locs = {item.key: item.loc for item in st.items}
    if values.get("span") is not None and values["span"][0] >= values["span"][1]:
        out.error(locs["span"], "`span` needs U0 < U1", "write `span 0.1 0.9`")
    if values.get("lattice") is not None and values.get("degree") is not None:
        low = min(values["lattice"][:2])
        if low < values["degree"] + 1:
            out.error(locs["lattice"], f"`lattice` needs at least degree + 1 = "
                      f"{values['degree'] + 1} control points along u and v")
    if len(out.errors) > n_errors or model is None or path is None:
        return None
    appearance = model.appearance
    if any(k in locs for k in ("pigment", "texture", "finish")):
        from ..lang.resolve import appearance_of  # one reader of appearance keys

        appearance = appearance_of(values, st.items, out, base=model.appearance)
    return ir.Placement(name, model, path, values, appearance, st.loc, locs)
