"""The keys of a `place` block and the checked Placement they become."""

from __future__ import annotations

from .. import ir
from ..lang.errors import Collector
from ..lang.parse import Statement


def read_placement(st: Statement, name: str, model: ir.Model | None, path: ir.Path2D | None,
                   out: Collector) -> ir.Placement | None:
    out.error(st.loc, "`place` is not supported yet",
              "placements arrive with the placement stage; remove the statement to render the rest")
    return None
