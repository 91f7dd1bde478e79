"""The keys of a `place` block and the typed, checked settings they become (PlaceSettings), which
the placement stage (stage.py) reads: grammar -> schema.read_block -> PlaceSettings -> place_one."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .. import ir
from ..lang import schema
from ..lang.appearance import appearance_of
from ..lang.errors import Collector
from ..lang.parse import Statement
from ..lang.schema import Key

PLACE = {
    "width": Key("length", None, 0.0, 1e6, doc="half-width d across the path: world units at the hit "
                 "depth, or `N px` (default: half the model's width)"),
    "height": Key("float", None, 1e-9, 1e6, doc="height h of the volume above the terrain, world "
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
    "clearance": Key("float", 0.01, 0.0, 10.0, doc="largest penetration of the contact surface into the "
                     "terrain allowed, as a fraction of `height`"),
    "copies": Key("int", 1, 1, 64, "N copies of the model in a row along the path, each with its "
                  "own span (needs `span`: the first copy's)"),
    "spacing": Key("float", None, 1e-6, 1.0, doc="u from one copy's start to the next's (default: "
                   "the span's length, end to end)"),
}
SPRINGS = {
    "stiffness": Key("float", 4.0, 0.0, doc="the sheet's stiffness in multiples of `height` h, "
                     "relative to its own weight: a free end stiffness * h long droops by h; 0 "
                     "follows the terrain, large bridges gaps straight"),
    "bending": Key("float", 0.0, 0.0, doc="resistance to changes of curvature: bends spread over "
                   "about bending * h, so step noses are rounded, not kinked"),
    "neighborhood": Key("int", 1000, 0, 1000, "masses around each candidate that may move (§3.2; "
                        "default: all of them, the whole strip is one material)"),
    "threshold": Key("float", 10.0, 0.0, 180.0, "angle test of §3.2 in degrees"),
    "steps": Key("int", 3000, 1, 100_000, "cap on the solver's iterations, all passes"),
    "direction": Key("enum", "ray", choices=("ray", "normal"),
                     doc="each mass moves along its camera ray (default), or along the surface "
                     "normal as the paper does for `volume offset`"),
}
REFINE = {
    "tolerance": Key("float", None, 1e-6, 1e6, doc="largest certified distance of a deformed edge "
                     "from its straight chord, world units (default: 1% of the height)"),
    "method": Key("enum", "maxerror", choices=("maxerror", "midpoint", "off"),
                  doc="split at the farthest Bezier control point (§4.2), at the midpoint [10], "
                  "or not at all; every placement is refined unless `refine { method off }`"),
    "faces": Key("bool", False, doc="also bound and refine the interior of faces"),
}



MAX_WIDTH_PX = 16384


@dataclass(frozen=True)
class PlaceSettings:
    """A `place` block's settings, defaulted and checked (the PLACE keys above). `width` is
    ("world", d) or ("px", d) or None (half the model's width); `height` None: the model's
    height; `springs` and `refine` are their blocks' values (springs.py and refine/ read them)
    or None when the block is absent."""

    width: tuple[str, float] | None
    height: float | None
    volume: str
    samples: tuple[int, int]
    degree: int
    lattice: tuple[int, int, int] | None
    span: tuple[float, float] | None
    on_miss: str
    solid: bool
    clearance: float
    springs: dict[str, Any] | None = None
    refine: dict[str, Any] | None = None
    copies: int = 1
    spacing: float | None = None

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> PlaceSettings:
        """From schema.read_block's values (appearance keys and others are left to their readers)."""
        return cls(**{f.name: values.get(f.name) for f in fields(cls)})


def check_counts(values: dict, locs: dict, st: Statement, out: Collector) -> None:
    """Samples, lattice and degree against each other and the limits (_check_samples), and a
    lattice with fewer than degree + 1 control points along u or v."""
    _check_samples(values, locs, st, out)
    lattice, degree = values.get("lattice"), values.get("degree")
    if lattice is not None and degree is not None and min(lattice[:2]) < degree + 1:
        out.error(locs["lattice"], f"`lattice` needs at least degree + 1 = "
                  f"{degree + 1} control points along u and v")


def _check_samples(values: dict, locs: dict, st: Statement, out: Collector) -> None:
    """Samples, lattice and degree against what the contact fit can do (a least-squares fit
    needs at least as many samples as control points, and degree + 1 of each along u and v),
    and the named limits on rays and control points (scenec/lang/limits.py)."""
    from ..lang import limits

    samples, lattice, degree = values.get("samples"), values.get("lattice"), values.get("degree")
    if samples is None or degree is None:
        return
    at = locs.get("samples", st.loc)
    need = lattice[:2] if lattice is not None else (degree + 1, degree + 1)
    for axis, n, low in zip("uv", samples, need, strict=True):
        if n < max(low, degree + 1):
            what = "the lattice's" if lattice is not None and low > degree + 1 else "degree + 1 ="
            out.error(at, f"`samples` along {axis} must be at least {what} {max(low, degree + 1)}, "
                      f"got {n}", "raise `samples`, or lower `lattice` or `degree`")
    if samples[0] * samples[1] > limits.MAX_RAYS:
        out.error(at, f"`samples {samples[0]} {samples[1]}` casts {samples[0] * samples[1]:,} rays; "
                  f"the limit is {limits.MAX_RAYS:,}", "lower `samples`")
    if lattice is not None and lattice[0] * lattice[1] * lattice[2] > limits.MAX_CONTROL_POINTS:
        out.error(locs["lattice"], f"`lattice` has {lattice[0] * lattice[1] * lattice[2]:,} control "
                  f"points; the limit is {limits.MAX_CONTROL_POINTS:,}", "lower `lattice`")
    width = values.get("width")
    if width is not None and width[0] == "px" and width[1] > MAX_WIDTH_PX:
        out.error(locs["width"], f"`width {width[1]:g} px` is wider than {MAX_WIDTH_PX} pixels")


def read_placement(st: Statement, name: str, model: ir.Model | None, path: ir.Path2D | None,
                   out: Collector) -> ir.Placement | None:
    n_errors = len(out.errors)
    blocks = {"finish": schema.OBJECT_EXTRA["finish"], "springs": Key("flag"), "refine": Key("flag")}
    values = schema.read_block(f"place `{name}`", st.items, {**PLACE, **schema.APPEARANCE},
                               out, st.loc, extra=blocks)
    locs = {item.key: item.loc for item in st.items}
    for block, keys, example in (("springs", SPRINGS, "springs { stiffness 10 }"),
                                 ("refine", REFINE, "refine { tolerance 0.01 }")):
        values[block] = None
        for item in st.items:
            if item.key != block:
                continue
            if item.block is None:
                out.error(item.loc, f"`{block}` takes a block", f"write `{example}`")
            elif values[block] is not None:
                out.error(item.loc, f"`{block}` is given twice")
            else:
                values[block] = schema.read_block(block, item.block, keys, out, item.loc)
    if values.get("span") is not None and values["span"][0] >= values["span"][1]:
        out.error(locs["span"], "`span` needs U0 < U1", "write `span 0.1 0.9`")
    check_counts(values, locs, st, out)
    if len(out.errors) > n_errors or model is None or path is None:
        return None
    appearance = model.appearance
    if any(k in locs for k in ("pigment", "texture", "finish", "smooth")):
        appearance = appearance_of(values, st.items, out, base=model.appearance)
    return ir.Placement(name, model, path, PlaceSettings.from_values(values), appearance, st.loc, locs)
