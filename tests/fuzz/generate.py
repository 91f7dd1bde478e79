"""Fuzz cases for the scene compiler: schema-aware random scenes, byte and token mutations of
every `scenes/*.place`, and the hand-written absurd values of issue 13.

Every generator is seeded (`random.Random`), so a case is reproduced from its name alone
(`Case.name` is `KIND-SEED-INDEX`). A case is the bytes of one `.place` file and the command
to run on it; the runner (runner.py) writes it next to a copy of `scenes/parts`.
"""

from __future__ import annotations

import random
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from scenec.geometry import shapes
from scenec.keys import REQUIRED, Key
from scenec.lang import schema
from scenec.place import settings

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.place"))


@dataclass(frozen=True)
class Case:
    """One fuzz input: `text` is the scene file's bytes, `command` is check or compile.

    `big` marks sizes above the defaults: the issue's 10 s goal does not apply to them, but
    they run with `--memory 1G` and must be refused or fit (the estimate must hold)."""

    name: str
    text: bytes
    command: str = "check"
    args: tuple[str, ...] = ()
    big: bool = False


# ---- values ---------------------------------------------------------------------------------

ABSURD_NUMBERS = (
    "0", "-0", "-1", "-300", "0.5", "400.5", "3.14", "180", "360", "255", "4096", "100000",
    "1e5", "1e9", "1e12", "1000000000000", "1e308", "1e309", "-1e309", "1e-9", "1e-300", "1e-320",
    "1" + "0" * 400, "0." + "0" * 400 + "1", "-1e308", "2147483648", "9223372036854775808",
)
ABSURD_TOKENS = ("nan", "inf", "-inf", "NaN", "50cm", "1e", "1.2.3", "--1", "<", ">", "{", "}",
                 ",", '"', "'x'", "/*", "*/", "//", "\\", "\x00", "\t", "px", "yes", "\u00e9")
WORDS = ("yes", "no", "on", "off", "true", "false", "extrude", "offset", "error", "floor",
         "extend", "maxerror", "midpoint", "ray", "normal", "px")
STATEMENTS = ("image", "camera", "light", "background", "solid", "model", "path", "place",
              "include", "mesh", "along")

BLOCKS: dict[str, dict[str, Key]] = {
    "image": schema.IMAGE, "camera": schema.CAMERA, "light": schema.LIGHT,
    "finish": schema.FINISH, "place": {**settings.PLACE, **schema.APPEARANCE},
    "springs": settings.SPRINGS, "refine": settings.REFINE,
}


def vocabulary() -> list[str]:
    """Every key, shape and statement word of the language (for token replacement)."""
    names = set(STATEMENTS) | set(shapes.SHAPES)
    for keys in (*BLOCKS.values(), schema.APPEARANCE, schema.OBJECT_EXTRA, schema.PATH):
        names |= set(keys)
    for spec in shapes.SHAPES.values():
        names |= set(spec.params)
    return sorted(names)


def _num(rng: random.Random, lo: float, hi: float, integer: bool) -> str:
    x = rng.uniform(lo, hi)
    return str(round(x)) if integer else f"{x:.3g}"


def _sane_range(key: Key) -> tuple[float, float]:
    lo = key.min if key.min is not None else -2.0
    hi = key.max if key.max is not None else lo + 4.0
    if key.kind in ("int", "ints"):
        hi = min(hi, lo + 12)  # counts stay small: the default sizes of the goal
    return lo, min(hi, lo + 4.0) if key.kind not in ("int", "ints") else hi


def value_text(rng: random.Random, key: Key, absurd: float) -> str:
    """Text for a value of `key`: usually in range, with probability `absurd` a wild one."""
    def number(integer: bool = False) -> str:
        if rng.random() < absurd:
            return rng.choice(ABSURD_NUMBERS + ABSURD_TOKENS[:4])
        lo, hi = _sane_range(key)
        return _num(rng, lo, hi, integer)

    def vector(n: int) -> str:
        return "<" + ", ".join(number() for _ in range(n)) + ">"

    k = key.kind
    if rng.random() < absurd / 4:  # the wrong type altogether
        return rng.choice(("", "yes", '"x"', "<1, 2>", "<1, 2, 3>", "1 2", "{ }", "12 px"))
    if k == "float":
        return number()
    if k == "int":
        return number(integer=True)
    if k in ("ints", "floats"):
        return " ".join(number(integer=k == "ints") for _ in range(key.count))
    if k in ("vec2", "vec3"):
        return vector(int(k[-1]))
    if k == "vec2s":
        return " ".join(vector(2) for _ in range(rng.randint(1, 5)))
    if k == "vecs":
        n = rng.randint(1, 4)
        return " ".join(vector(n) for _ in range(rng.randint(1, 4)))
    if k == "string":
        return rng.choice(('"pigment { rgb 1 }"', '"x"', '""', '"' + "a" * 10_000 + '"'))
    if k == "bool":
        return rng.choice(("yes", "no", "on", "true", "maybe"))
    if k == "flag":
        return ""
    if k == "enum":
        return rng.choice(key.choices + ("bogus",) if rng.random() < absurd else key.choices)
    if k == "length":
        return number() + (" px" if rng.random() < 0.3 else "")
    if k == "scale":
        return number() if rng.random() < 0.5 else vector(3)
    if k == "crease":
        return "flat" if rng.random() < 0.3 else number()
    raise AssertionError(k)


def _items(rng: random.Random, keys: dict[str, Key], absurd: float, most: int = 3) -> str:
    chosen = rng.sample(sorted(keys), min(len(keys), rng.randint(0, most)))
    required = [n for n, k in keys.items() if k.default is REQUIRED and n not in chosen]
    if rng.random() > absurd:
        chosen += required
    out = []
    for name in chosen:
        if rng.random() < absurd / 3:
            name = rng.choice(vocabulary())  # a key of some other block
        key = keys.get(name, Key("float", 0.0))
        out.append(f"{name} {value_text(rng, key, absurd)}".rstrip())
    return "  ".join(out)


# ---- schema-aware random scenes ---------------------------------------------------------------

_SOLIDS = [n for n, s in shapes.SHAPES.items() if not s.model]
_MODELS = [n for n, s in shapes.SHAPES.items() if s.model]


def _shape(rng: random.Random, name: str, absurd: float) -> str:
    spec = shapes.SHAPES[name]
    return f"{name} {{ {_items(rng, spec.params, absurd)} }}"


def _transforms(rng: random.Random, absurd: float) -> str:
    out = []
    for _ in range(rng.randint(0, 2)):
        t = rng.choice(("scale", "rotate", "translate"))
        out.append(f"{t} {value_text(rng, schema.OBJECT_EXTRA[t], absurd / 2)}")
    return "  ".join(out)


def random_scene(rng: random.Random, absurd: float = 0.1) -> str:
    """A scene built from the schema: a floor the camera looks down on, a few solids, models,
    paths in the lower half of the image (on the floor) and placements with random keys."""
    lines = ["image { width 160 height 120 }" if rng.random() > absurd else
             f"image {{ {_items(rng, schema.IMAGE, absurd, 2)} }}"]
    lines.append("camera { location <0, 3, -6>  look_at <0, 0, 0>  angle 60 }" if rng.random() > absurd
                 else f"camera {{ {_items(rng, schema.CAMERA, absurd)} }}")
    for _ in range(rng.randint(0, 2)):
        lines.append(f"light {{ {_items(rng, schema.LIGHT, absurd)} }}")
    if rng.random() < 0.3:
        lines.append(f"background {value_text(rng, Key('vec3', None, 0.0, 1.0), absurd)}")
    lines.append("solid floor { plane { size 40 } }")
    for i in range(rng.randint(0, 2)):
        appearance = f"pigment {value_text(rng, schema.APPEARANCE['pigment'], absurd)}"
        finish = f"finish {{ {_items(rng, schema.FINISH, absurd)} }}" if rng.random() < 0.3 else ""
        lines.append(f"solid s{i} {{ {_shape(rng, rng.choice(_SOLIDS), absurd)} "
                     f"{_transforms(rng, absurd)} {appearance} {finish} }}")
    for i in range(rng.randint(0, 2)):
        lines.append(f"model m{i} {{ {_shape(rng, rng.choice(_MODELS), absurd)} "
                     f"{_transforms(rng, absurd / 2)} }}")
        n = rng.randint(2, 5)
        x0 = rng.uniform(0.1, 0.5)
        points = " ".join(f"<{x0 + 0.4 * t / (n - 1):.3f}, {rng.uniform(0.6, 0.9):.3f}>"
                          for t in range(n))
        if rng.random() < absurd:
            points = value_text(rng, schema.PATH["fractions"], absurd)
        lines.append(f"path p{i} {{ fractions {points} }}")
        blocks = ""
        if rng.random() < 0.3:
            blocks += f" springs {{ {_items(rng, settings.SPRINGS, absurd)} steps 200 }}"
        if rng.random() < 0.2:
            blocks += f" refine {{ {_items(rng, settings.REFINE, absurd)} }}"
        place_keys = {k: v for k, v in BLOCKS["place"].items() if k != "samples"}
        samples = f"samples {rng.randint(4, 24)} {rng.randint(3, 9)}"
        lines.append(f"place m{i} along p{i} {{ on_miss extend  {samples}  "
                     f"{_items(rng, place_keys, absurd)}{blocks} }}")
    return "\n".join(lines) + "\n"


# ---- mutations -----------------------------------------------------------------------------

_TOKEN = re.compile(r'"(?:[^"\\\n]|\\.)*"|//[^\n]*|/\*.*?\*/|[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?'
                    r"|[A-Za-z_][A-Za-z0-9_]*|\s+|.", re.S)
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")


def mutate_tokens(rng: random.Random, text: str, count: int = 1) -> str:
    """Replace, delete, duplicate, swap or insert tokens; numbers become absurd values."""
    tokens = _TOKEN.findall(text)
    solid = [i for i, t in enumerate(tokens) if not t.isspace()]
    vocab = vocabulary()
    for _ in range(count):
        if not solid:
            break
        i = rng.choice(solid)
        tok = tokens[i]
        op = rng.random()
        if _NUMBER.match(tok) and op < 0.5:
            tokens[i] = rng.choice(ABSURD_NUMBERS)
        elif op < 0.6:
            tokens[i] = rng.choice(vocab + list(WORDS))
        elif op < 0.7:
            tokens[i] = ""
        elif op < 0.78:
            tokens[i] = tok + " " + tok
        elif op < 0.86:
            j = rng.choice(solid)
            tokens[i], tokens[j] = tokens[j], tokens[i]
        elif op < 0.93:
            tokens[i] = tok + " " + rng.choice(ABSURD_TOKENS + ABSURD_NUMBERS[:6])
        elif tok.startswith('"'):
            tokens[i] = rng.choice(('"' + "x" * 10_000 + '"', '"missing.obj"', '"../../etc"', '""'))
        else:
            tokens[i] = tok + rng.choice(("cm", "px", "e", ".", "_" + "n" * 300))
    return "".join(tokens)


def mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    """One raw-byte mutation: a flipped bit, inserted junk, a cut, BOM, CRLF, invalid UTF-8."""
    b = bytearray(data)
    n = len(b)
    op = rng.randrange(10)
    at = rng.randrange(n + 1) if n else 0
    if op == 0 and n:
        b[min(at, n - 1)] ^= 1 << rng.randrange(8)
    elif op == 1:
        b[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    elif op == 2 and n:
        del b[at:at + rng.randint(1, 64)]
    elif op == 3:
        b[at:at] = b[at:at + rng.randint(1, 200)]
    elif op == 4:
        b = bytearray(b"\xef\xbb\xbf" + bytes(b))
    elif op == 5:
        b = bytearray(bytes(b).replace(b"\n", b"\r\n"))
    elif op == 6:
        b[at:at] = rng.choice((b"\xff\xfe", b"\xc3", b"\x80", b"\xed\xa0\x80"))
    elif op == 7:
        b[at:at] = b"\x00"
    elif op == 8:
        b = b[:at]
    else:
        b[at:at] = b"x" * 10_000
    return bytes(b)


# ---- the hand-written absurd values (issue 13) ------------------------------------------------

BASE = """image {{ width 160 height 120 {image} }}
camera {{ location <0, 3, -6>  look_at <0, 0, 0>  {camera} }}
light {{ location <-5, 8, -5> {light} }}
solid floor {{ plane {{ size 40 {plane} }} }}
solid {solid}
model m {{ {model} }}
path p {{ {path} }}
place m along p {{ on_miss extend {place} }}
"""
_DEFAULTS = {"image": "", "camera": "angle 60", "light": "", "plane": "",
             "solid": "s { box { corner1 <1, 0, 0> corner2 <2, 1, 1> } }",
             "model": "snake { length 2 radius 0.1 rings 24 segments 8 }",
             "path": "fractions <0.3, 0.8> <0.5, 0.75> <0.7, 0.8>", "place": "samples 24 5"}

ABSURD: dict[str, dict[str, str]] = {
    **{f"image-width-{v}": {"image": f"width {v}"} for v in
       ("0", "-1", "400.5", "100000", "1e309", "1e12", "16385")},
    **{f"image-height-{v}": {"image": f"height {v}"} for v in ("-300", "0", "1e309")},
    **{f"camera-angle-{v}": {"camera": f"angle {v}"} for v in
       ("0", "180", "360", "-10", "3.14", "1e-9", "179.99", "1e309")},
    "camera-look-at-eye": {"camera": "angle 60 look_at <0, 3, -6>"},
    "camera-sky-zero": {"camera": "angle 60 sky <0, 0, 0>"},
    "camera-sky-parallel": {"camera": "angle 60 sky <0, -3, 6>"},
    "camera-location-huge": {"camera": "angle 60 location <1e308, 1e308, 1e308>"},
    **{f"light-color-{v}": {"light": f"color {v}"} for v in
       ("<1e309, 1, 1>", "<255, 255, 255>", "<1" + "0" * 400 + ", 1, 1>", "<-1, 0, 0>")},
    "light-location-1e309": {"light": "location <1e309, 0, 0>"},
    **{f"plane-divisions-{v}": {"plane": f"divisions {v}"} for v in ("4096", "1e309", "0")},
    "plane-size-1e-300": {"plane": "size 1e-300"},
    "plane-size-1e308": {"plane": "size 1e308"},
    "solid-scale-1e-300": {"solid": "s { box { } scale 1e-300 }"},
    "solid-scale-1e300": {"solid": "s { box { } scale 1e300 }"},
    "solid-scale-1e309": {"solid": "s { box { } scale 1e309 }"},
    "solid-scale-neg": {"solid": "s { box { } scale <-1, 1, 1> }"},
    "solid-translate-1e308": {"solid": "s { box { } translate <1e308, 0, 0> }"},
    "solid-rotate-1e309": {"solid": "s { box { } rotate <1e309, 0, 0> }"},
    "solid-box-flat": {"solid": "s { box { corner1 <0, 0, 0> corner2 <1, 0, 1> } }"},
    "solid-box-tiny": {"solid": "s { box { corner1 <0, 0, 0> corner2 <1e-300, 1e-300, 1e-300> } }"},
    "solid-sphere-segments-1e5": {"solid": "s { sphere { segments 100000 } }"},
    "solid-sphere-radius-1e-300": {"solid": "s { sphere { radius 1e-300 } }"},
    "solid-torus-1024": {"solid": "s { torus { segments 1024 sides 1024 } }"},
    "solid-teapot-256": {"solid": "s { teapot { subdivisions 256 } }"},
    "solid-stairs-10000": {"solid": "s { stairs { steps 10000 } }"},
    "solid-heightfield-4096": {"solid": "s { heightfield { resolution 4096 } }"},
    "solid-heightfield-octaves": {"solid": "s { heightfield { octaves 12 resolution 64 } }"},
    "solid-heightfield-seed-huge": {"solid": "s { heightfield { seed 1e12 } }"},
    "solid-heightfield-amp-1e309": {"solid": "s { heightfield { amplitude 1e309 } }"},
    "solid-jar-two-equal": {"solid": "s { jar { profile <1, 0> <1, 0> } }"},
    "solid-jar-1e309": {"solid": "s { jar { profile <1, 0> <1e309, 1> } }"},
    "solid-cone-zero": {"solid": "s { cone { base_radius 0 cap_radius 0 } }"},
    "solid-cylinder-same-ends": {"solid": "s { cylinder { base <0, 0, 0> cap <0, 0, 0> } }"},
    "solid-name-300": {"solid": "n" * 300 + " { box { } }"},
    "solid-name-keyword": {"solid": "sphere { box { } }"},
    "model-snake-rings-1e5": {"model": "snake { rings 100000 }"},
    "model-snake-segments-1024": {"model": "snake { segments 1024 rings 100000 }"},
    "model-snake-length-1e-300": {"model": "snake { length 1e-300 }"},
    "model-snake-length-1e308": {"model": "snake { length 1e308 }"},
    "model-rug-width-1e5": {"model": "rug { width 1e5 }"},
    "model-rug-divisions-4096": {"model": "rug { divisions 4096 width 100 }"},
    "model-rug-thickness-1e-300": {"model": "rug { thickness 1e-300 }"},
    "model-car-divisions-64": {"model": "car { divisions 64 }"},
    "model-ant-1e-300": {"model": "ant { length 1e-300 }"},
    "model-scale-1e-300": {"model": "snake { rings 24 } scale 1e-300"},
    **{f"path-{k}": {"path": v} for k, v in {
        "all-equal": "fractions <0.5, 0.8> <0.5, 0.8> <0.5, 0.8>",
        "two-equal": "fractions <0.5, 0.8> <0.5, 0.8>",
        "one-point": "fractions <0.5, 0.8>",
        "back-and-forth": "fractions <0.3, 0.8> <0.7, 0.8> <0.3, 0.8>",
        "tiny": "fractions <0.5, 0.8> <0.5000001, 0.8>",
        "pixels-outside": "pixels <-1, 5> <1e309, 5>",
        "1000-points": "fractions " + " ".join(f"<{0.2 + 0.6 * i / 999:.6f}, 0.8>" for i in range(1000)),
        "zigzag": "fractions " + " ".join(f"<{0.2 + 0.6 * i / 99:.4f}, {0.7 + 0.1 * (i % 2)}>"
                                         for i in range(100)),
    }.items()},
    **{f"place-{k}": {"place": v} for k, v in {
        "samples-2-2": "samples 2 2", "samples-200-3": "samples 200 3", "samples-3-200": "samples 3 200",
        "samples-4096": "samples 4096 4096", "samples-1e309": "samples 1e309 9",
        "lattice-over-samples": "samples 8 4 lattice 64 8 4",
        "lattice-1024": "samples 24 5 lattice 1024 1024 1024",
        "lattice-nw-1": "lattice 8 4 1", "lattice-degree": "samples 24 5 lattice 3 3 2",
        "degree-5": "samples 24 5 degree 5", "degree-1": "samples 24 5 degree 1",
        "degree-5-lattice": "samples 24 5 degree 5 lattice 6 6 6",
        "height-1e309": "samples 24 5 height 1e309", "height-1e-300": "samples 24 5 height 1e-300",
        "height-1e308": "samples 24 5 height 1e308",
        "width-1e309": "samples 24 5 width 1e309", "width-1e5": "samples 24 5 width 1e5",
        "width-0": "samples 24 5 width 0", "width-1e-300": "samples 24 5 width 1e-300",
        "width-px-1e9": "samples 24 5 width 1e9 px", "width-50cm": "samples 24 5 width 50cm",
        "span-equal": "span 0.5 0.5", "span-tiny": "span 0.5 0.5000000001",
        "clearance-1e309": "clearance 1e309", "clearance-1e5": "clearance 1e5",
        "springs-stiffness-1e309": "springs { stiffness 1e309 }",
        "springs-stiffness-1e300": "springs { stiffness 1e300 }",
        "springs-threshold-180": "springs { threshold 180 stiffness 1e9 }",
        "springs-bending-1e-300": "springs { bending 1e-300 stiffness 1e-300 }",
        "springs-steps-1e7": "springs { steps 10000000 stiffness 1e-9 }",
        "springs-neighborhood-1000": "springs { neighborhood 1000 }",
        "springs-steps-1": "springs { steps 1 stiffness 1e4 }",
        "springs-bending-1e309": "springs { bending 1e309 }",
        "springs-direction-normal": "springs { direction normal stiffness 1e4 neighborhood 0 }",
        "refine-tolerance-1e-9": "refine { tolerance 1e-9 }",
        "refine-tolerance-1e-300": "refine { tolerance 1e-300 faces yes }",
        "refine-tolerance-1e309": "refine { tolerance 1e309 }",
        "on-miss-floor": "on_miss floor",
    }.items()},
}


def absurd_text(name: str) -> str:
    return BASE.format(**{**_DEFAULTS, **ABSURD[name]})


_BIG = ("divisions-4096", "1024", "256", "10000", "4096", "octaves", "1e5", "rings", "rug-width",
        "car-divisions", "1000-points", "zigzag", "steps", "timestep", "neighborhood",
        "tolerance-1e-9", "tolerance-1e-300", "many-statements")


def is_big(name: str) -> bool:
    return any(word in name for word in _BIG)


_NUMBER_LITERAL = re.compile(rb"(?<![A-Za-z0-9_.])[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def has_big_numbers(text: bytes, above: float = 999.0) -> bool:
    """Whether any number in the scene exceeds `above`: no example scene has one, so such a
    case may ask for sizes above the defaults (the issue's 10 s goal is for default sizes)."""
    for m in _NUMBER_LITERAL.finditer(text):
        try:
            if abs(float(m.group(0))) > above:
                return True
        except ValueError:
            continue
    return False


def absurd_cases(command: str = "compile") -> list[Case]:
    """The issue's hand-written absurd values, each in a small scene that is otherwise fine."""
    return [Case(f"absurd-{name}", absurd_text(name).encode(), command, big=is_big(name))
            for name in ABSURD]


# ---- streams of cases -----------------------------------------------------------------------

def grammar_cases(seed: int, n: int, command: str = "check") -> Iterator[Case]:
    rng = random.Random(seed)
    for i in range(n):
        text = random_scene(rng, absurd=rng.choice((0.0, 0.05, 0.2, 0.5)))
        yield Case(f"grammar-{seed}-{i}", text.encode(), command, big=has_big_numbers(text.encode()))


def mutation_cases(seed: int, n: int, command: str = "check") -> Iterator[Case]:
    rng = random.Random(seed)
    sources = [(p.stem, p.read_bytes()) for p in SCENES]
    for i in range(n):
        stem, data = rng.choice(sources)
        if rng.random() < 0.4:
            data = mutate_bytes(rng, data)
            if rng.random() < 0.3:
                data = mutate_bytes(rng, data)
        else:
            data = mutate_tokens(rng, data.decode(), rng.randint(1, 3)).encode()
        yield Case(f"mutation-{seed}-{i}-{stem}", data, command, big=has_big_numbers(data))


def special_cases() -> list[Case]:
    """Files that are not scenes at all: empty, only comments, a BOM, invalid UTF-8, deep nesting."""
    good = (ROOT / "scenes" / "stairs.place").read_bytes()
    texts = {
        "empty": b"", "comment-only": b"// nothing\n", "whitespace": b" \n\t\n",
        "bom": b"\xef\xbb\xbf" + good, "crlf": good.replace(b"\n", b"\r\n"),
        "latin1": good.replace(b"default scene", b"d\xe9faut"), "nul": b"\x00" * 64,
        "png": b"\x89PNG\r\n\x1a\n" + bytes(range(256)), "utf16": good.decode().encode("utf-16"),
        "deep": good + b"place a along b { " + b"springs { " * 2000 + b"}" * 2000 + b" }\n",
        "long-line": good + b"// " + b"x" * 200_000 + b"\n",
        "many-errors": b"\n".join(b"camera { lookat <0, 0, 0> }" for _ in range(500)),
        "many-statements": good + b"light { location <1, 2, 3> }\n" * 2000,
        "backround": good + b"backround <1, 1, 1>\nlight { locaton <1, 1, 1> }\n",
        "include-missing": b'include "nope.place"\n' + good + b"light { locaton <1, 1, 1> }\n",
        "include-self": b'include "case.place"\n' + good,
        "include-dir": b'include "parts"\n' + good,
        "unclosed-comment": good + b"/* never closed",
        "unclosed-string": good + b'solid x { mesh "abc }',
    }
    return [Case(f"special-{k}", v, "compile", big=is_big(k)) for k, v in texts.items()]


def mixed_cases(seed: int, n: int, compile_fraction: float = 0.1) -> list[Case]:
    """`n` cases: the special and absurd ones first, then grammar and mutation cases half
    and half; a `compile_fraction` of the random ones compile, the rest only check."""
    fixed = special_cases() + absurd_cases()
    rng = random.Random(seed)
    rest = max(0, n - len(fixed))
    cases = list(grammar_cases(seed, rest // 2)) + list(mutation_cases(seed + 1, rest - rest // 2))
    cases = [Case(c.name, c.text, "compile" if rng.random() < compile_fraction else c.command,
                  big=c.big) for c in cases]
    return (fixed + cases)[:n]
