"""Named limits on what a scene may ask for, and the memory estimate checked before building.

`scenec check` passing means `scenec compile` cannot fail on the scene's values: every count a
stage allocates from (triangles of each shape, rays of each placement, control points) is
estimated here from the checked keys, before anything is built, and compared with a named
limit and with the memory budget (default 4 GB, `--memory` to change). The bytes per item are
measured peaks of a compile on this kind of machine (README: limits), rounded up.

Refinement's growth is not guessed up front: a scene is estimated with its models as loaded,
and what the budget leaves over is shared equally by the refined placements as a cap on the
triangles each may make (`refine_cap`); refinement stops, with a warning, before a round that
would pass it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

MAX_NAME = 100  # characters in a solid, model or path name (file names are built from them)
MAX_COORDINATE = 1e7  # |x|, |y|, |z| of any vertex, camera or light, world units
MIN_EXTENT = 1e-6  # the largest side of an object's box must be at least this (single precision)
MAX_OBJECT_TRIANGLES = 20_000_000  # one solid or model, as built
MAX_RAYS = 1 << 20  # samples NU x NV of one placement
MAX_CONTROL_POINTS = 1 << 18  # lattice NU x NV x NW of one placement
DEFAULT_MEMORY = 4 << 30  # bytes

BASE_BYTES = 300 << 20  # the interpreter, numpy, numba's kernels and Embree, before any scene
BYTES_PER_SOLID_TRIANGLE = 320  # mesh, transformed copies, Embree's BVH, mesh2 text
BYTES_PER_MODEL_TRIANGLE = 640  # plus uvw, the deformation, its Jacobian and normals
BYTES_PER_REFINED_TRIANGLE = 1200  # refinement's peak per triangle it leaves (its rounds' tables)
BYTES_PER_RAY = 200  # strip points, hits, the contact fit
NOISE_BYTES_PER_NODE = 8  # heightfield noise lattices, one float per node


def _grid_box(counts: tuple[int, int, int]) -> int:
    a, b, c = counts
    return 4 * (a * b + b * c + a * c)


def shape_triangles(kind: str, p: Mapping[str, Any]) -> int:
    """Triangles the procedural shape `kind` will have with checked parameters `p` (an upper
    bound within a few percent of scenec/geometry/shapes.py's builders)."""
    seg = int(p.get("segments") or 0)
    if kind == "plane":
        return 2 * p["divisions"] ** 2
    if kind == "sphere":
        return 2 * seg * (max(2, seg // 2) + 1)
    if kind in ("cylinder", "cone"):
        return 4 * seg
    if kind == "torus":
        return 2 * seg * p["sides"]
    if kind == "stairs":
        return 8 * p["steps"] + 8
    if kind == "jar":
        return 2 * (len(p["profile"] or ()) + 1) * seg
    if kind == "heightfield":
        return 2 * p["resolution"] ** 2
    if kind == "teapot":
        return 64 * p["subdivisions"] ** 2
    if kind == "snake":
        return 2 * p["rings"] * p["segments"]
    if kind == "rug":
        n = p["divisions"]
        ratio = p["width"] / p["length"] if p["length"] > 0 else 1.0
        across = max(1.0, n * ratio) if math.isfinite(ratio) else float("inf")
        return int(min(4 * (n + n * across + across), 1e18))
    if kind == "car":
        return 2 * _grid_box((p["divisions"],) * 3) + 4 * 48
    if kind == "ant":
        return 4000
    return 100  # box, dodecahedron: a few dozen


def shape_extra_bytes(kind: str, p: Mapping[str, Any]) -> int:
    """Memory a shape's builder needs besides its triangles (the heightfield's noise lattices)."""
    if kind == "heightfield" and p.get("heights") is None:
        return NOISE_BYTES_PER_NODE * sum((4 * 2**o + 1) ** 2 for o in range(p["octaves"]))
    return 0


def parse_memory(text: str) -> int:
    """`--memory` values: bytes, or a number with K, M, G or T (powers of 1024)."""
    units = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    t = text.strip().upper().removesuffix("B")
    unit = t[-1:] if t[-1:] in units and t[-1:] else ""
    number = float(t[: len(t) - len(unit)])
    if not math.isfinite(number) or number <= 0:
        raise ValueError(text)
    return int(number * units[unit])


def gigabytes(n: float) -> str:
    return f"{n / (1 << 30):.2f} GB" if n >= 1 << 30 else f"{n / (1 << 20):.0f} MB"


def memory_flag(n: float) -> str:
    """The `--memory` value that admits an estimate of n bytes: whole gigabytes, rounded up."""
    return f"--memory {max(1, -(-int(n) // (1 << 30)))}G"


def refine_cap(triangles: int, spare: float, sharing: int) -> tuple[int, str]:
    """(most triangles, what binds: "budget" or "limit") a refined placement of `triangles`
    may grow to when `sharing` refined placements share `spare` bytes of the budget equally:
    each triangle refinement adds costs BYTES_PER_REFINED_TRIANGLE (a 12-triangle box refined
    to 459k peaked 1,050 bytes per triangle above the compile before it), and no object passes
    MAX_OBJECT_TRIANGLES."""
    by_budget = triangles + max(0, int(spare)) // max(1, sharing) // BYTES_PER_REFINED_TRIANGLE
    if by_budget > MAX_OBJECT_TRIANGLES:
        return max(triangles, MAX_OBJECT_TRIANGLES), "limit"
    return by_budget, "budget"
