"""Certified adaptive refinement of a model before its deformation (paper §4.2, DESIGN.md).

Mapping only the vertices through F leaves every edge straight, while the exact image of edge
e(t) = a + t (b - a) (parameter space, t in [0, 1]) is the curve E(t) = F(e(t)), piecewise
polynomial of degree D = pu + pv + pw (3 (o - 1) for order o = p + 1). Two ways to decide which
edges to split, side by side (`method`):

    midpoint  the older method [10]: the error is estimated at the middle, Equation (2),
              |F(mid) - (F(a) + F(b)) / 2|; the edge is split at t = 1/2 while that estimate
              exceeds the tolerance. A sample, so it can accept edges that bend elsewhere.
    maxerror  the paper's: the Bezier control points of E's pieces bound the distance of the
              whole curve from the emitted segment F(a) F(b) (`bounds.edge_bounds`); the edge
              is split at the nodal (Greville) parameter of the farthest control point and
              accepted only when the bound is within the tolerance.

Both report `certified_max_bound`, the maxerror bound over the result's edges, so a midpoint
mesh shows what it left above the tolerance. `faces yes` also bounds the inside of every
triangle (`bounds.face_bounds`) and bisects the longest edge of one that bulges.

The modules, by idea: `bounds` the numba kernels of the edge and face bounds; `bisect` the
crack-free longest-edge bisection of the mesh (numpy); this one the rounds that join them. It
all runs in parameter space, before the stage deforms the result. Python loops run over rounds
and the closure only. Why the result keeps to the tolerance on *every emitted edge*: an edge is
accepted only with its bound computed on the chord between the exact vertices that are emitted
(F at the canonical uvw, which neither the weld nor a later round moves), and every edge of the
final mesh is either such an accepted edge or re-bounded before the loop may stop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...geometry.mesh import Mesh
from ...memory import release_freed, worth_releasing
from ...spline.trivariate import Trivariate
from .bisect import (
    EdgeCache,
    MeshState,
    close_marks,
    cut_faces,
    edge_keys,
    edge_table,
    face_corners,
    guard_splits,
    longest_sides,
    quality,
    split_marked,
    start_state,
)
from .bounds import (
    centroid_estimates,
    edge_bounds,
    edge_screen_at,
    face_bounds,
    midpoint_estimates,
    second_derivative_bounds,
)

__all__ = ["RefineOptions", "cut_faces", "edge_bounds", "face_bounds", "quality", "refine",
           "refine_mesh"]

METHODS = ("maxerror", "midpoint")


@dataclass(frozen=True)
class RefineOptions:
    """Everything the refinement needs to know; `from_dict` reads a `refine { }` block.

    tolerance: world units, the largest distance of a deformed edge from its emitted segment.
    method: maxerror or midpoint. faces: also bound the inside of triangles. split_margin:
    maxerror's split parameter is kept in [margin, 1 - margin]. weld_tol: parameter-space
    distance under which vertices are one. merge_tol: knot crossings closer than this in t are
    one. max_rounds, max_triangles: stop (report converged false, and which of them stopped
    it) rather than run away; no round is done that would make more than max_triangles (the
    placement stage derives it from the memory budget: lang/limits.refine_cap).
    """

    tolerance: float
    method: str = "maxerror"
    faces: bool = False
    split_margin: float = 0.1
    weld_tol: float = 1e-9
    merge_tol: float = 1e-13
    max_rounds: int = 48
    max_triangles: int = 4_000_000

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be maxerror or midpoint, got {self.method!r}")
        if not self.tolerance > 0.0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance!r}")
        if not 0.0 < self.split_margin <= 0.5:
            raise ValueError(f"split_margin must lie in (0, 0.5], got {self.split_margin!r}")

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> RefineOptions:
        """From the parsed block (place.settings.REFINE: tolerance, method, faces)."""
        return cls(tolerance=float(settings["tolerance"]),
                   method=str(settings.get("method", "maxerror")),
                   faces=bool(settings.get("faces", False)))


#: Edges per block of _bound_edges (each edge's bound is its own: blocks change no number).
_EDGE_BLOCK = 1 << 18


def _bound_edges(volume: Trivariate, state: MeshState, lo: np.ndarray, hi: np.ndarray,
                 cache: EdgeCache, options: RefineOptions, curvature: np.ndarray):
    """(value (E,), split, exact (E,) bool, todo): bound (or Eq. 2 sample) of each edge (cached
    ones keep their value), the split parameters, and the indices of the edges bounded here,
    not cached (None: all of them). split: (indices, t) lists of the edges given an exact bound
    and their split parameters (_split_parameters makes the (E,) array, t 1/2 elsewhere): a
    round that splits nothing needs no (E,) array of them (1M triangles: 12 MB less at the
    refinement's peak).

    maxerror screens first (bounds.edge_screen): an edge whose cheap upper bound is within the
    tolerance is accepted as the exact bound would accept it, with that upper bound as its
    value (exact False); only the rest get the exact Bezier bound and its split parameter."""
    found = cache.lookup(edge_keys(lo, hi)) if cache.key.size else None
    split: tuple[list, list] = ([], [])
    if found is None:  # nothing cached: every edge, without (E,) keys or an index array
        todo, count = None, lo.size
        value, exact = np.zeros(lo.size), np.ones(lo.size, bool)
    else:
        hit, cached, cached_exact = found
        todo = np.flatnonzero(~hit)
        count = todo.size
        value, exact = np.where(hit, cached, 0.0), np.where(hit, cached_exact, True)
        del hit, cached, cached_exact
    if options.method == "maxerror":
        for start in range(0, count, _EDGE_BLOCK):  # blocks: the (k, 3) gathers stay small
            stop = min(count, start + _EDGE_BLOCK)
            block = np.arange(start, stop) if todo is None else todo[start:stop]
            upper = edge_screen_at(volume, state.c_uvw, lo, hi, block, curvature)
            screened = upper <= options.tolerance
            value[block[screened]] = upper[screened]
            exact[block[screened]] = False
            rest = block[~screened]  # those crossing a knot, mostly: ~2.5% of a fine mesh's
            value[rest], at = edge_bounds(volume, state.c_uvw[lo[rest]], state.c_uvw[hi[rest]],
                                          state.c_world[lo[rest]], state.c_world[hi[rest]],
                                          options.merge_tol)
            split[0].append(rest)
            split[1].append(at)
    else:
        every = np.arange(lo.size) if todo is None else todo
        a, b = state.c_uvw[lo[every]], state.c_uvw[hi[every]]
        p1, p2 = state.c_world[lo[every]], state.c_world[hi[every]]
        value[every] = midpoint_estimates(volume, a, b, p1, p2)
    return value, split, exact, todo


def _split_parameters(size: int, split: tuple[list, list], options: RefineOptions) -> np.ndarray:
    """(E,) the split parameter of every edge: maxerror's (_bound_edges' split) kept in
    [margin, 1 - margin], 1/2 elsewhere."""
    t = np.full(size, 0.5)
    for edges, at in zip(*split, strict=True):
        t[edges] = at
    if options.method == "maxerror":
        np.clip(t, options.split_margin, 1.0 - options.split_margin, out=t)
    return t


def _cache_accepted(cache: EdgeCache, lo: np.ndarray, hi: np.ndarray, value: np.ndarray,
                    exact: np.ndarray, todo: np.ndarray | None, tolerance: float) -> None:
    """Remember the edges of `todo` (None: all) bounded within the tolerance (for the next
    round)."""
    ok = np.flatnonzero(value <= tolerance) if todo is None else todo[value[todo] <= tolerance]
    cache.add(edge_keys(lo[ok], hi[ok]), value[ok], exact[ok])


def _exact_top(volume: Trivariate, state: MeshState, lo: np.ndarray, hi: np.ndarray,
               value: np.ndarray, exact: np.ndarray, options: RefineOptions):
    """value with the exact bound wherever an upper bound (exact False) could exceed the
    largest exact one: its max and count over the tolerance are then those of a full pass.
    value and exact are updated in place (the report's own: no copies of them)."""
    while True:
        top = value[exact].max() if exact.any() else -np.inf
        need = np.flatnonzero(~exact & (value > top))
        if not need.size:
            return value
        value[need], _ = edge_bounds(volume, state.c_uvw[lo[need]], state.c_uvw[hi[need]],
                                     state.c_world[lo[need]], state.c_world[hi[need]],
                                     options.merge_tol)
        exact[need] = True


def _bulging_faces(volume: Trivariate, state: MeshState, face_edge: np.ndarray,
                   mark: np.ndarray, options: RefineOptions) -> np.ndarray:
    """Indices of the faces without a marked edge whose inside leaves their plane by > tol."""
    check = np.flatnonzero(~mark[face_edge].any(axis=1))
    corner_uvw, corner_world = face_corners(state)
    estimate = face_bounds if options.method == "maxerror" else centroid_estimates
    fb = estimate(volume, corner_uvw[check], corner_world[check])
    return check[fb > options.tolerance]


def refine_mesh(volume: Trivariate, model: Mesh, uvw: np.ndarray, options: RefineOptions,
                tick: Callable[[int], None] | None = None):
    """Refine model (its vertices at uvw (n, 3) in [0, 1]^3) until every edge keeps to the
    tolerance through volume. Returns (Mesh in the model frame, its uvw (n', 3), report dict).
    tick(1) after each round of splits, for progress."""
    clock = time.perf_counter()
    tol = options.tolerance
    state = start_state(volume, model, uvw, options.weld_tol)
    if worth_releasing(len(model.faces)):  # the weld's, under the edge table's (memory.py)
        release_freed()
    cache = EdgeCache()
    curvature = second_derivative_bounds(volume) if options.method == "maxerror" else None
    rounds = edges_split = faces_split = by_closure = 0
    converged, stopped = True, None
    while True:
        face_edge, lo, hi = edge_table(state.faces, state.canon, keys=False)
        value, split, exact, todo = _bound_edges(volume, state, lo, hi, cache, options, curvature)
        mark = value > tol
        longest = longest_sides(state.c_world, lo, hi, face_edge)
        if options.faces:
            bulge = _bulging_faces(volume, state, face_edge, mark, options)
            faces_split += bulge.size
            mark[face_edge[bulge, longest[bulge]]] = True  # t stays 1/2: bisection
        if not mark.any():
            break
        if rounds >= options.max_rounds:
            converged, stopped = False, "rounds"
            break
        marked = int(mark.sum())
        closed = close_marks(face_edge, longest, mark)
        # a face with k marked edges becomes k + 1 faces: stop before a round that passes the cap
        if len(state.faces) + int(np.count_nonzero(closed[face_edge])) > options.max_triangles:
            converged, stopped = False, "triangles"
            break
        mark = closed
        del closed
        # cached only when another round follows (a mesh within tolerance at once: 1M
        # triangles, ~40 MB less at the refinement's peak)
        _cache_accepted(cache, lo, hi, value, exact, todo, tol)
        del todo
        by_closure += int(mark.sum()) - marked
        t = _split_parameters(lo.size, split, options)
        del split
        t = np.where(value > tol, t, 0.5)  # closure and face marks bisect
        t = guard_splits(state, face_edge, lo, hi, longest, mark, t, value > tol)
        state = split_marked(state, volume, face_edge, lo, hi, longest, mark, t)
        del t
        rounds += 1
        edges_split += int(mark.sum())
        if tick:
            tick(1)
    known = None
    if options.method == "maxerror":  # the last round bounded every edge of the result
        known = (lo, hi, value, exact)
    del face_edge, split, mark, cache, todo  # the report and the mesh do not need them
    report = _report(volume, state, options, model, rounds, edges_split, faces_split, converged,
                     known)
    report["stopped_by"] = stopped  # None, "rounds" or "triangles" (max_triangles)
    report["max_triangles"] = options.max_triangles
    del known, lo, hi, value, exact  # before the result's arrays are made (4M: ~300 MB)
    mesh, out_uvw = state.mesh()
    report["edges_split_by_closure"] = by_closure  # within tolerance, split to keep shape
    report["seconds"] = round(time.perf_counter() - clock, 4)
    return mesh, out_uvw, report


def _report(volume: Trivariate, state: MeshState, options: RefineOptions, model: Mesh, rounds: int,
            edges_split: int, faces_split: int, converged: bool,
            known: tuple | None = None) -> dict:
    """The maxerror bound over the result's edges (and faces), whichever method refined it;
    known: (lo, hi, value, exact) of the result's edges from the last maxerror round, exact
    bounds or upper bounds of them (at 1M triangles a second pass was a fifth of the compile).
    Upper bounds that could be the largest are made exact (_exact_top), so the maximum and the
    count over the tolerance are a full exact pass's."""
    if known is None:
        _, lo, hi = edge_table(state.faces, state.canon, keys=False)
        upper = edge_screen_at(volume, state.c_uvw, lo, hi, np.arange(lo.size))
        known = (lo, hi, upper, np.zeros(upper.size, dtype=bool))
    lo, hi, value, exact = known
    bound = _exact_top(volume, state, lo, hi, value, exact, options)
    tol = options.tolerance
    report = {
        "method": options.method, "tolerance": tol,
        "triangles_in": int(len(model.faces)), "triangles_out": int(len(state.faces)),
        "vertices_in": int(len(model.vertices)), "vertices_out": int(len(state.canon)),
        "edges_split": edges_split, "rounds": rounds, "converged": converged,
        "edges": int(lo.size),
        "certified_max_bound": float(bound.max()) if bound.size else 0.0,
        "edges_over_tolerance": int(np.count_nonzero(bound > tol)),
    }
    if options.faces:
        fb = face_bounds(volume, *face_corners(state))
        report["faces"] = {
            "certified_max_bound": float(fb.max()) if fb.size else 0.0,
            "faces_over_tolerance": int(np.count_nonzero(fb > tol)),
            "faces_split": faces_split,
        }
    return report


def refine(volume: Trivariate, model: Mesh, uvw: np.ndarray,
           settings: dict[str, Any] | RefineOptions, tick: Callable[[int], None] | None = None):
    """The stage's hook: settings is the parsed `refine { tolerance method faces }` block (or
    RefineOptions). Returns refine_mesh's (Mesh, uvw, report)."""
    options = settings if isinstance(settings, RefineOptions) else RefineOptions.from_dict(settings)
    return refine_mesh(volume, model, uvw, options, tick)
