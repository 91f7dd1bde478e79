"""Which keys each block takes, their types and defaults, and how values are checked.

The grammar (place.lark) only knows `KEY VALUE*`; this module gives the keys meaning so that
every mistake in a file is found in one pass and reported with a "did you mean".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..geometry import shapes
from ..keys import REQUIRED, Key
from . import limits
from .errors import Collector, did_you_mean
from .parse import Item, Value

_BOOL_WORDS = {"yes": True, "on": True, "true": True, "no": False, "off": False, "false": False}


_EXAMPLES = {
    "float": "1.5", "int": "8", "vec2": "<1, 2>", "vec3": "<1, 2, 3>", "vec2s": "<1, 2> <3, 4>",
    "vecs": "<0, 0.5, 1> <0.2, 0.4, 0.1>", "string": '"name"', "bool": "yes", "flag": "",
    "length": "0.5  or  24 px", "scale": "2  or  <1, 2, 1>", "crease": "30  or  flat",
    "name": "top",
}

_NAMES = {"number": "a number", "vector": "a vector", "string": "a string", "word": "a word"}


def describe(key: Key) -> str:
    """The value type in words, for messages and `scenec check --keys`."""
    return {
        "float": "a number", "int": "a whole number", "vec2": "a 2-vector <a, b>",
        "vec3": "a 3-vector <x, y, z>", "vec2s": "one or more 2-vectors",
        "vecs": "one or more vectors", "string": "a string", "bool": "yes or no",
        "flag": "no value", "length": "a number, optionally followed by `px`",
        "scale": "a number or a 3-vector", "name": "a name",
        "crease": "an angle in degrees or `flat`",
        "enum": " or ".join(f"`{c}`" for c in key.choices),
        "ints": f"{key.count} whole numbers", "floats": f"{key.count} numbers",
    }[key.kind]


def _example(key: Key, name: str) -> str:
    if key.kind == "enum":
        return f"{name} {key.choices[0]}"
    if key.kind in ("ints", "floats"):
        return f"{name} " + " ".join(["8"] * key.count)
    return f"{name} {_EXAMPLES.get(key.kind, '')}".rstrip()


def convert(name: str, key: Key, item: Item, out: Collector) -> Any:
    """Check an item's values against `key` and return the Python value (None on error).

    Values become: float, int, tuple of floats (vectors), tuple of tuples, str, bool, or
    ("world" | "px", float) for lengths.
    """
    vals = item.values
    if item.block is not None:
        out.error(item.loc, f"`{name}` takes {describe(key)}, not a block", f"write `{_example(key, name)}`")
        return None

    def bad(at: Value | None = None, why: str = "") -> None:
        got = f", got {_NAMES[at.kind]}" if at is not None else (", got nothing" if not vals else "")
        msg = why or f"`{name}` takes {describe(key)}{got}"
        out.error(at.loc if at is not None else item.loc, msg, f"write `{_example(key, name)}`")

    kinds = [v.kind for v in vals]
    k = key.kind
    if k == "flag":
        if vals:
            return bad(vals[0], f"`{name}` takes no value")
        return True
    if k in ("float", "int"):
        if kinds != ["number"]:
            return bad(vals[1] if len(vals) > 1 and kinds[0] == "number" else (vals[0] if vals else None))
        return _number(name, key, vals[0], out)
    if k in ("ints", "floats"):
        if kinds != ["number"] * key.count:
            extra = vals[key.count] if len(vals) > key.count else None
            wrong = next((v for v in vals if v.kind != "number"), extra)
            return bad(wrong)
        nums = [_number(name, key, v, out, integer=(k == "ints")) for v in vals]
        return None if any(n is None for n in nums) else tuple(nums)
    if k in ("vec2", "vec3"):
        n = int(k[-1])
        if kinds != ["vector"]:
            return bad(vals[1] if len(vals) > 1 else (vals[0] if vals else None))
        if len(vals[0].value) != n:
            return bad(vals[0], f"`{name}` takes a {n}-vector, got {len(vals[0].value)} components")
        return _bounded(name, key, vals[0], out)
    if k == "scale":
        if kinds == ["number"]:
            return (vals[0].value,) * 3
        if kinds == ["vector"] and len(vals[0].value) == 3:
            return vals[0].value
        return bad(vals[0] if vals else None)
    if k in ("vec2s", "vecs"):
        if not vals or any(x != "vector" for x in kinds):
            return bad(next((v for v in vals if v.kind != "vector"), None))
        if k == "vec2s":
            wrong = next((v for v in vals if len(v.value) != 2), None)
            if wrong is not None:
                return bad(wrong, f"`{name}` takes 2-vectors, got one with {len(wrong.value)} components")
        rows = [_bounded(name, key, v, out) for v in vals]
        return None if any(r is None for r in rows) else tuple(rows)
    if k == "string":
        if kinds != ["string"]:
            return bad(vals[0] if vals else None)
        return vals[0].value
    if k == "bool":
        if kinds != ["word"] or vals[0].value not in _BOOL_WORDS:
            return bad(vals[0] if vals else None)
        return _BOOL_WORDS[vals[0].value]
    if k == "name":  # a bare NAME parses as a key of its own: _join_enum_words gives it back
        if kinds != ["word"]:
            return bad(vals[0] if vals else None)
        return vals[0].value
    if k == "enum":
        if kinds != ["word"] or vals[0].value not in key.choices:
            v = vals[0] if vals else None
            hint = did_you_mean(str(v.value), key.choices) if v is not None else ""
            out.error(v.loc if v else item.loc, f"`{name}` takes {describe(key)}", hint)
            return None
        return vals[0].value
    if k == "crease":  # `smooth 30` (degrees) or `smooth flat` (0: every face its own normal)
        if kinds == ["word"] and vals[0].value == "flat":
            return 0.0
        if kinds == ["number"]:
            return _number(name, key, vals[0], out)
        v = vals[0] if vals else None
        why = (f"`{name}` takes an angle in degrees or `flat`, got `{v.value}`"
               if v is not None and v.kind == "word" else "")
        hint = f"write `{name} 30` (split where faces meet at more than 30 degrees) or `{name} flat`"
        got = f", got {_NAMES[v.kind]}" if v is not None else ", got nothing"
        out.error(v.loc if v is not None else item.loc,
                  why or f"`{name}` takes {describe(key)}{got}", hint)
        return None
    if k == "length":
        if kinds == ["number"]:
            n = _number(name, key, vals[0], out)
            return None if n is None else ("world", n)
        if kinds == ["number", "word"] and vals[1].value == "px":
            n = _number(name, key, vals[0], out)
            return None if n is None else ("px", n)
        return bad(vals[-1] if vals else None)
    raise AssertionError(f"unknown key kind {k}")


def _number(name: str, key: Key, v: Value, out: Collector, integer: bool | None = None):
    x = float(v.value)
    if integer is None:
        integer = key.kind == "int"
    if integer and not x.is_integer():
        out.error(v.loc, f"`{name}` takes a whole number, got {x:g}", f"write `{name} {round(x)}`")
        return None
    if key.min is not None and x < key.min:
        out.error(v.loc, f"`{name}` must be at least {key.min:g}, got {x:g}")
        return None
    if key.max is not None and x > key.max:
        out.error(v.loc, f"`{name}` must be at most {key.max:g}, got {x:g}")
        return None
    return int(x) if integer else x


def fmt_vector(comps) -> str:
    return "<" + ", ".join(f"{c:.4g}" for c in comps) + ">"


def looks_0_255(comps) -> bool:
    """Colour components that look like 8-bit values (whole numbers, some above 1, none above 255)."""
    return 1 < max(comps) <= 255 and all(float(c).is_integer() for c in comps)


def _bounded(name: str, key: Key, v: Value, out: Collector):
    comps = tuple(float(c) for c in v.value)
    lo, hi = key.min, key.max
    if (lo is not None and min(comps) < lo) or (hi is not None and max(comps) > hi):
        rng = f"[{lo:g}, {hi:g}]" if lo is not None and hi is not None else (
            f"at least {lo:g}" if lo is not None else f"at most {hi:g}")
        hint = ""
        if hi == 1.0 and lo == 0.0 and len(comps) == 3 and looks_0_255(comps):
            hint = f"these look like 0-255 values: write {fmt_vector(tuple(c / 255 for c in comps))}"
        out.error(v.loc, f"components of `{name}` must be {rng}", hint)
        return None
    return comps


def read_block(what: str, items: tuple[Item, ...], keys: Mapping[str, Key], out: Collector,
               where, extra: Mapping[str, Key] | None = None) -> dict[str, Any]:
    """Convert a block's items by `keys`; unknown and repeated keys are errors.

    Returns every key with its value or default; a REQUIRED key that is missing is an error
    reported at `where` (the block's location). Keys in `extra` are skipped (the caller
    handles them, e.g. transforms that may repeat).
    """
    items = _join_enum_words(items, keys)
    values: dict[str, Any] = {}
    seen: dict[str, Item] = {}
    misspelled: set[str] = set()  # keys an unknown key was taken for: no "needs" error too
    extra = extra or {}
    previous: Item | None = None
    for item in items:
        if item.key in extra:
            previous = item
            continue
        key = keys.get(item.key)
        if key is None and _glued(item, previous):
            unit, last = item.key, previous.values[-1].loc
            written = last.line_text[last.col - 1:item.loc.col + len(unit) - 1]
            out.error(replace(last, length=len(written)), f"`{written}`: numbers take no units (`{unit}`)",
                      "lengths are in world units and angles in degrees: write the number alone "
                      "(or `N px` for a width in pixels)")
            previous = item
            continue
        previous = item
        if key is None:
            hint = did_you_mean(item.key, list(keys) + list(extra))
            misspelled.update(k for k in keys if hint == f"did you mean `{k}`?")
            out.error(item.loc, f"unknown key `{item.key}` in {what}", hint)
            continue
        if item.key in seen:
            out.error(item.loc, f"`{item.key}` is given twice in {what}",
                      f"the first is on line {seen[item.key].loc.line}")
            continue
        seen[item.key] = item
        values[item.key] = convert(item.key, key, item, out)
    for name, key in keys.items():
        if name not in seen:
            if key.default is REQUIRED:
                if name not in misspelled:
                    out.error(where, f"{what} needs `{name}`", f"add `{_example(key, name)}`")
                values[name] = None
            else:
                values[name] = key.default
    return values


UNITS = frozenset({"mm", "cm", "m", "km", "in", "inch", "ft", "deg", "degrees", "rad", "pt", "e"})


def _glued(item: Item, previous: Item | None) -> bool:
    """`radius 50cm`: a unit word written right after the previous item's last number."""
    if previous is None or not previous.values or item.values or item.block is not None:
        return False
    last = previous.values[-1]
    return (item.key.lower() in UNITS and last.kind == "number" and last.loc.line == item.loc.line
            and last.loc.col + last.loc.length == item.loc.col)


def _join_enum_words(items: tuple[Item, ...], keys: Mapping[str, Key]) -> tuple[Item, ...]:
    """`volume extrued`: a misspelt choice is not a reserved word, so it parses as a second,
    bare key. Give it back to the enum key before it, so the error names the real mistake.
    A key that takes a name (`camera top` in a path) gets its value the same way."""
    out: list[Item] = []
    skip = False
    for i, item in enumerate(items):
        if skip:
            skip = False
            continue
        key = keys.get(item.key)
        nxt = items[i + 1] if i + 1 < len(items) else None
        if (key is not None and key.kind in ("enum", "crease", "name") and not item.values
                and item.block is None
                and nxt is not None and not nxt.values and nxt.block is None and nxt.key not in keys):
            out.append(Item(item.key, item.loc, (Value("word", nxt.key, nxt.loc),)))
            skip = True
        else:
            out.append(item)
    return tuple(out)


def shape_keys(spec: shapes.ShapeSpec) -> dict[str, Key]:
    """The procedural shape's parameters as block keys."""
    return dict(spec.params)


# ---- the blocks ---------------------------------------------------------------------------

_FAR = limits.MAX_COORDINATE

IMAGE = {
    "width": Key("int", 640, 1, 16384, "image width in pixels"),
    "height": Key("int", 480, 1, 16384, "image height in pixels"),
}
CAMERA = {
    "location": Key("vec3", REQUIRED, -_FAR, _FAR, doc="where the eye is"),
    "look_at": Key("vec3", (0.0, 0.0, 0.0), -_FAR, _FAR, doc="the point at the image centre"),
    "angle": Key("float", 60.0, 0.001, 179.0, "horizontal field of view, degrees"),
    "sky": Key("vec3", (0.0, 1.0, 0.0), -_FAR, _FAR, doc="which way is up in the image"),
    "orthographic": Key("flag", False, doc="parallel projection with the same image area at look_at"),
    "perspective": Key("flag", False, doc="the default projection"),
}
LIGHT = {
    "location": Key("vec3", REQUIRED, -_FAR, _FAR, doc="point light position"),
    "color": Key("vec3", (1.0, 1.0, 1.0), 0.0, 1e3, doc="light colour (may exceed 1)"),
    "shadowless": Key("flag", False, doc="casts no shadows"),
}
FINISH = {name: Key("float", None, 0.0, 1e6, doc=f"POV-Ray finish `{name}`")
          for name in ("ambient", "diffuse", "specular", "roughness", "phong", "phong_size",
                       "reflection", "brilliance", "metallic", "emission")}
APPEARANCE = {
    "pigment": Key("vec3", None, 0.0, 1.0, "surface colour <r, g, b>"),
    "texture": Key("string", None, doc="raw POV-Ray texture statements, replacing pigment and finish"),
    "smooth": Key("crease", 30.0, 0.0, 180.0, doc="crease angle in degrees: faces meeting at "
                  "more are shaded with a sharp edge, at less smoothly; `flat` (or 0): every "
                  "face flat"),
}
# Keys that a solid or model handles itself: transforms repeat and keep their order, and
# `finish` holds a block.
OBJECT_EXTRA = {
    "scale": Key("scale", doc="scale by a number or per axis"),
    "rotate": Key("vec3", doc="rotate about x, then y, then z (degrees)"),
    "translate": Key("vec3", doc="move"),
    "finish": Key("flag", doc="finish { ambient .. diffuse .. specular .. }"),
}
TRANSFORMS = {k: OBJECT_EXTRA[k] for k in ("scale", "rotate", "translate")}
PATH = {
    "camera": Key("name", None, doc="the camera the path was sketched in (default: the first)"),
    "pixels": Key("vec2s", None, 0.0, doc="points on the image, pixels from the top-left corner, y down"),
    "fractions": Key("vec2s", None, 0.0, 1.0, doc="points as fractions of the image width and height"),
}
