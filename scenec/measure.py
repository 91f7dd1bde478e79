"""Placement quality measured from outside the pipeline: the emitted mesh against the terrain.

Nothing here uses scenec's spline, ray-cast or placement code. Rays and nearest points come from
trimesh (Embree through `ray_pyembree`, rtree for proximity), the FFD of an `--export-ffd` file is
evaluated with scipy's `NdBSpline`. The functions take plain arrays (or trimesh meshes) and
return numbers, so `bench/quality.py` and the tests judge any version of the pipeline alike.

Vocabulary: `model` is the undeformed model mesh, `placed` the emitted deformed mesh with the
same vertex order (no refinement), `height` the placement's h and `half_width` its d (world
units). Percentages are of h. The terrain is a list of `Terrain`: a closed mesh is a solid, an
open one (the floor `plane`, a `heightfield`) stands for the half-space below it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.interpolate import NdBSpline
from trimesh.ray.ray_pyembree import RayMeshIntersector

# A skin point counts as inside the terrain when deeper than this fraction of h: points on the
# terrain (a rug's bottom face, a tube's belly line) must not flip in and out with rounding.
INSIDE_TOLERANCE = 1e-3
# The bottom skin: model vertices within this fraction of the model's height of its lowest point.
BOTTOM_BAND = 5e-3


@dataclass
class Terrain:
    """One terrain mesh with its ray engine; `closed`: a solid (else the half-space below)."""

    mesh: trimesh.Trimesh
    closed: bool
    rays: RayMeshIntersector


def terrain(vertices: np.ndarray, faces: np.ndarray) -> Terrain:
    """A Terrain from (n, 3) float vertices and (m, 3) int faces; duplicate vertices are merged
    (facetted shapes duplicate them per facet), then watertight means closed."""
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=True)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return Terrain(mesh, bool(mesh.is_watertight), RayMeshIntersector(mesh))


def _ray_parity(t: Terrain, origins: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(n,) bool: an odd number of crossings of t along `direction` (3,) from each origin."""
    if not len(origins):
        return np.zeros(0, bool)
    dirs = np.broadcast_to(direction, origins.shape)
    _, index_ray, _ = t.rays.intersects_location(origins, dirs, multiple_hits=True)
    return np.bincount(index_ray, minlength=len(origins)) % 2 == 1


def inside_depth(points: np.ndarray, terrains: list[Terrain]) -> np.ndarray:
    """(n,) float: how deep each of the (n, 3) points lies inside the terrain (0 outside).

    Inside a closed mesh: trimesh's `contains`; below an open one: an odd number of crossings
    straight up (+y). Depth is the distance to the nearest point of that terrain's surface,
    the largest over the terrains that contain the point.
    """
    points = np.asarray(points, float)
    depth = np.zeros(len(points))
    for t in terrains:
        inside = t.mesh.contains(points) if t.closed else _ray_parity(t, points, np.array([0.0, 1.0, 0.0]))
        if inside.any():
            _, distance, _ = trimesh.proximity.closest_point(t.mesh, points[inside])
            depth[inside] = np.maximum(depth[inside], distance)
    return depth


def _first_hit(terrains: list[Terrain], origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """(n,) float distance to the first terrain hit along unit dirs (n, 3); inf for a miss."""
    best = np.full(len(origins), np.inf)
    if not len(origins):
        return best
    for t in terrains:
        loc, index_ray, _ = t.rays.intersects_location(origins, dirs, multiple_hits=False)
        if len(index_ray):
            d = np.einsum("ij,ij->i", loc - origins[index_ray], dirs[index_ray])
            np.minimum.at(best, index_ray, np.where(d >= 0, d, np.inf))
    return best


def _nearest(terrains: list[Terrain], points: np.ndarray) -> np.ndarray:
    """(n,) float unsigned distance from each point to the nearest terrain surface."""
    best = np.full(len(points), np.inf)
    for t in terrains:
        if len(points):
            _, distance, _ = trimesh.proximity.closest_point(t.mesh, points)
            best = np.minimum(best, distance)
    return best


def bottom_vertices(model_vertices: np.ndarray) -> np.ndarray:
    """(k,) int indices of the model's bottom skin: within BOTTOM_BAND of its height of min y."""
    y = model_vertices[:, 1]
    return np.flatnonzero(y <= y.min() + BOTTOM_BAND * max(np.ptp(y), 1e-12))


def ring_bottoms(model_vertices: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A ringed model's bottom skin: (r,) the lowest skin vertex of each ring, and (r,) how far
    above the model's lowest point it lies, scaled to h (a snake's thin tail rests that high)."""
    _, ring = ring_ids(model_vertices)
    y = model_vertices[:, 1]
    order = np.lexsort((y, ring))
    first = order[np.r_[True, np.diff(ring[order]) != 0]]
    return first, (y[first] - y.min()) * height / max(np.ptp(y), 1e-12)


def rest(model_vertices: np.ndarray, placed: trimesh.Trimesh, terrains: list[Terrain],
         height: float, index: np.ndarray | None = None, expected: np.ndarray | None = None) -> dict:
    """How the bottom skin rests on the terrain: median and 95th percentile of its distance to
    the nearest terrain point, % of h, over the supported bottom vertices.

    A bottom vertex is supported when the terrain lies within h of it straight below (world -y)
    or along its outward normal (a wrap around a jar's side); others (over a gap, past a cliff)
    are left out and counted. Vertices inside the terrain rest at 0 (penetration measures them).
    `index` (k,) picks other bottom vertices (default `bottom_vertices`), `expected` (k,) the
    distance each should keep (default 0); the figure is |distance - expected|.
    """
    index = bottom_vertices(model_vertices) if index is None else index
    expected = np.zeros(len(index)) if expected is None else expected
    points = placed.vertices[index]
    lift = INSIDE_TOLERANCE * height
    down = np.broadcast_to([0.0, -1.0, 0.0], points.shape).copy()
    drop = _first_hit(terrains, points - down * lift, down) - lift
    normals = placed.vertex_normals[index]
    along = _first_hit(terrains, points - normals * lift, normals) - lift
    inside = inside_depth(points, terrains) > 0
    supported = (drop <= height) | (along <= height) | inside
    distance = np.where(inside, 0.0, _nearest(terrains, points))
    flat = flat_support(terrains, points, height)
    d = np.abs(distance - expected)[supported & flat] / height * 100.0
    return {"rest_median": float(np.median(d)) if d.size else float("nan"),
            "rest_p95": float(np.percentile(d, 95)) if d.size else float("nan"),
            "rest_points": int(d.size), "unsupported": int((~supported).sum()),
            "not_flat": int((supported & ~flat).sum())}


def flat_support(terrains: list[Terrain], points: np.ndarray, height: float,
                 tolerance: float = 0.02) -> np.ndarray:
    """(n,) bool: the terrain nearest each point is flat within h around it (the issue's "flat
    supports"): probes dropped onto the terrain at four points h away in its tangent plane land
    within `tolerance` h of that plane. Next to a crease (a riser's foot, a bump's edge) a model
    of height h cannot lie flat, and its rest is not measured there."""
    best = np.full(len(points), np.inf)
    foot = np.zeros_like(points)
    normal = np.zeros_like(points)
    for t in terrains:
        if not len(points):
            break
        closest, distance, triangle = trimesh.proximity.closest_point(t.mesh, points)
        nearer = distance < best
        best[nearer], foot[nearer] = distance[nearer], closest[nearer]
        normal[nearer] = t.mesh.face_normals[triangle[nearer]]
    normal *= np.where(np.einsum("ij,ij->i", points - foot, normal) < 0, -1.0, 1.0)[:, None]
    helper = np.where(np.abs(normal[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    first = np.cross(normal, helper)
    first /= np.maximum(np.linalg.norm(first, axis=1, keepdims=True), 1e-300)
    second = np.cross(normal, first)
    flat = np.ones(len(points), dtype=bool)
    for offset in (first, -first, second, -second):  # four probes, each over all points at once
        start = foot + height * offset + height * normal
        hit = _first_hit(terrains, start, -normal)
        off_plane = np.abs(hit - height)
        flat &= np.isfinite(hit) & (off_plane <= tolerance * height)
    return flat


def penetration(placed: trimesh.Trimesh, terrains: list[Terrain], height: float,
                samples: int = 20000, seed: int = 0) -> dict:
    """Deepest skin point inside the terrain (% of h, over the vertices and `samples`
    area-uniform surface points) and the % of skin area inside (deeper than INSIDE_TOLERANCE h)."""
    surface, _ = trimesh.sample.sample_surface(placed, samples, seed=seed)
    depth_area = inside_depth(surface, terrains)
    depth_vertices = inside_depth(placed.vertices, terrains)
    deepest = max(float(depth_area.max(initial=0.0)), float(depth_vertices.max(initial=0.0)))
    inside = depth_area > INSIDE_TOLERANCE * height
    return {"penetration": deepest / height * 100.0, "area_inside": float(inside.mean()) * 100.0}


def ring_ids(model_vertices: np.ndarray, decimals: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Rings of a ringed tube: (r,) their model x, sorted, and (n,) each vertex's ring index."""
    xs, ring = np.unique(np.round(model_vertices[:, 0], decimals), return_inverse=True)
    return xs, ring.reshape(-1)


def _group_centres(points: np.ndarray, group: np.ndarray, count: int, weight: np.ndarray) -> np.ndarray:
    """(count, 3) weighted mean of the points of each group."""
    total = np.zeros((count, 3))
    np.add.at(total, group, points * weight[:, None])
    norm = np.bincount(group, weight, minlength=count)
    return total / np.where(norm > 0, norm, 1.0)[:, None]


def _polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def tube_shape(model_vertices: np.ndarray, placed_vertices: np.ndarray, half_width: float,
               height: float) -> dict:
    """Ring radius error and axis length of a placed ringed tube (rings at constant model x).

    Per ring: centre = mean of its deformed vertices (axis vertices, model radius 0, left out),
    tangent = central difference of neighbouring centres, radius = distance from that axis line.
    A vertex at model offset (dy, dz) from the model axis expects radius
    hypot(dz d / r_z, dy h / e_y) (the model's box maps to 2d across and h up). Errors are
    |r - r_expected| / r_expected in %, mean and max. Length: the deformed ring-centre polyline
    against the model's, in % (+ longer).
    """
    xs, ring = ring_ids(model_vertices)
    low, high = model_vertices.min(axis=0), model_vertices.max(axis=0)
    axis_yz = 0.5 * (low + high)[1:]
    offset = model_vertices[:, 1:] - axis_yz
    model_radius = np.linalg.norm(offset, axis=1)
    skin = model_radius > 1e-6 * max(high[1] - low[1], 1e-12)
    weight = skin.astype(float)
    centres = _group_centres(placed_vertices, ring, len(xs), weight)
    model_centres = _group_centres(model_vertices, ring, len(xs), weight)
    tangent = np.gradient(centres, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
    rel = placed_vertices - centres[ring]
    t = tangent[ring]
    radius = np.linalg.norm(rel - np.einsum("ij,ij->i", rel, t)[:, None] * t, axis=1)
    scale_up = height / max(high[1] - low[1], 1e-12)
    scale_across = half_width / max(0.5 * (high[2] - low[2]), 1e-12)
    expected = np.hypot(offset[:, 1] * scale_across, offset[:, 0] * scale_up)
    error = np.abs(radius[skin] - expected[skin]) / expected[skin] * 100.0
    length = _polyline_length(centres) / _polyline_length(model_centres) - 1.0
    return {"radius_mean": float(error.mean()), "radius_max": float(error.max()),
            "length": float(length * 100.0)}


def axis_length(model_vertices: np.ndarray, placed_vertices: np.ndarray, bins: int = 24) -> float:
    """Any model: the centroid polyline of `bins` slices by model x, deformed vs undeformed, %."""
    x = model_vertices[:, 0]
    edges = np.linspace(x.min(), x.max(), bins + 1)
    slab = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    used = np.bincount(slab, minlength=bins) > 0
    ones = np.ones(len(x))
    deformed = _group_centres(placed_vertices, slab, bins, ones)[used]
    model = _group_centres(model_vertices, slab, bins, ones)[used]
    return (_polyline_length(deformed) / _polyline_length(model) - 1.0) * 100.0


def edge_stretch(model_vertices: np.ndarray, placed_vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Edge-length ratios deformed / undeformed over the unique edges, divided by their median
    (the overall scale): 5th and 95th percentiles."""
    edges = trimesh.Trimesh(model_vertices, faces, process=False).edges_unique
    before = np.linalg.norm(np.diff(model_vertices[edges], axis=1)[:, 0], axis=1)
    after = np.linalg.norm(np.diff(placed_vertices[edges], axis=1)[:, 0], axis=1)
    ok = before > 0
    ratio = after[ok] / before[ok]
    ratio /= np.median(ratio)
    return {"stretch_p5": float(np.percentile(ratio, 5)), "stretch_p95": float(np.percentile(ratio, 95))}


def piercing_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k, 2) int: the unique edges that cross a triangle of the same mesh not incident to them.

    Each edge is a segment v0 -> v1; Embree's hits along it (all of them) strictly inside the
    segment (relative margin 1e-6) on a triangle sharing no vertex with the edge count.
    """
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    edges = mesh.edges_unique
    start, end = mesh.vertices[edges[:, 0]], mesh.vertices[edges[:, 1]]
    length = np.linalg.norm(end - start, axis=1)
    ok = length > 0
    dirs = (end - start)[ok] / length[ok, None]
    ids = np.flatnonzero(ok)
    loc, index_ray, index_tri = RayMeshIntersector(mesh).intersects_location(
        start[ok], dirs, multiple_hits=True)
    if not len(index_ray):
        return np.zeros((0, 2), np.int64)
    edge = ids[index_ray]
    t = np.einsum("ij,ij->i", loc - start[edge], dirs[index_ray]) / length[edge]
    tri = mesh.faces[index_tri]
    incident = (tri[:, :, None] == edges[edge][:, None, :]).any(axis=(1, 2))
    hit = (t > 1e-6) & (t < 1.0 - 1e-6) & ~incident
    return edges[np.unique(edge[hit])]


def det_jacobian(ffd: dict, uvw: np.ndarray) -> np.ndarray:
    """(n,) float det dF/d(u, v, w) of the exported FFD at (n, 3) parameters, by scipy's
    NdBSpline derivatives (exact partials of each span, an independent evaluation)."""
    knots = (ffd["knots_u"], ffd["knots_v"], ffd["knots_w"])
    spline = NdBSpline(knots, ffd["lattice"], tuple(int(p) for p in ffd["degrees"]))
    uvw = np.clip(np.asarray(uvw, float), 0.0, 1.0)
    columns = [spline(uvw, nu=nu) for nu in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    return np.linalg.det(np.stack(columns, axis=2))


def orientation(model_vertices: np.ndarray | None, uvw: np.ndarray) -> float:
    """+1 or -1: the sign det J of an unfolded FFD has, so that model -> world keeps handedness.

    uvw is affine in the model's coordinates (the box map); its determinant's sign flips the
    expected sign of det dF/duvw. Without the model (or a refined vertex list), the sign of the
    median det J is the best guess.
    """
    if model_vertices is None or len(uvw) < len(model_vertices):
        return 0.0
    n = len(model_vertices)
    basis = np.c_[model_vertices, np.ones(n)]
    solution, *_ = np.linalg.lstsq(basis, uvw[:n], rcond=None)
    return float(np.sign(np.linalg.det(solution[:3].T)))


def folds(ffd: dict, model_vertices: np.ndarray | None = None, per_cell: int = 3) -> dict:
    """Folded vertices (oriented det J <= 0 at the exported uvw) and knot cells holding a folded
    sample (per_cell^3 interior samples per non-empty knot cell), with the folded cells' u range."""
    uvw = np.asarray(ffd["uvw"], float)
    det = det_jacobian(ffd, uvw)
    sign = orientation(model_vertices, uvw) or (np.sign(np.median(det)) or 1.0)
    axes = []
    for name in ("knots_u", "knots_v", "knots_w"):
        k = np.unique(ffd[name])
        axes.append((k[:-1], k[1:]))
    t = (np.arange(per_cell) + 0.5) / per_cell
    samples = [lo[:, None] + (hi - lo)[:, None] * t for lo, hi in axes]  # (cells_axis, per_cell)
    cu, cv, cw = (len(s) for s in samples)
    grid = np.stack(np.meshgrid(samples[0].ravel(), samples[1].ravel(), samples[2].ravel(),
                                indexing="ij"), axis=-1)
    cell_det = det_jacobian(ffd, grid.reshape(-1, 3)).reshape(cu, per_cell, cv, per_cell, cw, per_cell)
    folded_cell = (sign * cell_det <= 0).any(axis=(1, 3, 5))
    u_lo, u_hi = axes[0]
    cells_u = np.flatnonzero(folded_cell.any(axis=(1, 2)))
    return {"folded_vertices": int((sign * det <= 0).sum()), "folded_cells": int(folded_cell.sum()),
            "cells": int(folded_cell.size),
            "folded_u": [float(u_lo[cells_u].min()), float(u_hi[cells_u].max())] if cells_u.size else None}


def measure(model_vertices: np.ndarray, model_faces: np.ndarray, placed_vertices: np.ndarray,
            placed_faces: np.ndarray, terrains: list[Terrain], height: float, half_width: float,
            ffd: dict | None = None, tube: bool = False, samples: int = 20000) -> dict:
    """Every metric of one placement (see the module docstring); `tube` adds the ring metrics.

    model_vertices (n, 3), model_faces (m, 3), placed_vertices (n', 3) whose first n are the
    model's in the same order (refinement appends the vertices it adds), placed_faces (m', 3)
    (the emitted winding), ffd the `--export-ffd` arrays or None. The per-vertex metrics (ring
    radius, length, stretch) use the model's own vertices; the skin metrics use the whole mesh.
    """
    placed = trimesh.Trimesh(placed_vertices, placed_faces, process=False)
    all_placed, placed_vertices = placed_vertices, placed_vertices[: len(model_vertices)]
    out: dict = {}
    bottom = ring_bottoms(model_vertices, height) if tube else (None, None)
    out.update(rest(model_vertices, placed, terrains, height, *bottom))
    out.update(penetration(placed, terrains, height, samples))
    if tube:
        out.update(tube_shape(model_vertices, placed_vertices, half_width, height))
    else:
        out["length"] = axis_length(model_vertices, placed_vertices)
    out.update(edge_stretch(model_vertices, placed_vertices, model_faces))
    if ffd is not None:
        out.update(folds(ffd, model_vertices))
    out["piercing"] = int(len(piercing_edges(all_placed, placed_faces)))
    out["piercing_model"] = int(len(piercing_edges(model_vertices, model_faces)))
    return out
