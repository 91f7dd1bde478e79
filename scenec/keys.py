"""One key of a block or parameter of a shape: its value kind, default, bounds and doc.

Shared by the language's schema (scenec/lang/schema.py) and the shapes (scenec/geometry/shapes.py),
and importing neither, so either can use it.
"""

from __future__ import annotations

from dataclasses import dataclass


class _Required:
    """The type of `REQUIRED`: a key the scene must give."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED = _Required()


@dataclass(frozen=True)
class Key:
    """One key of a block. `kind` is a value type (see `convert`); `choices` for enums."""

    kind: str
    default: object = REQUIRED
    min: float | None = None
    max: float | None = None
    doc: str = ""
    choices: tuple[str, ...] = ()
    count: int = 1  # for "ints"/"floats": how many numbers
