"""Checks of a placed model against the terrain, from the emitted mesh itself (DESIGN.md's `check`
stage): how deep its skin cuts into the terrain, how far its bottom floats above it, and how
much an F1 volume shears it. Each figure goes to report.json, and a figure past its limit becomes
a located warning (the scene line, the u-range along the path, the pixel).

The probes are the terrain's own: Raycaster.offset_bounds along the terrain's outward normal
under each sample (the contact grid's route normal at the sample's u), so a point inside a solid
reads as a positive depth and a point above the terrain as minus its gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..geometry.mesh import Mesh
from ..geometry.ops import column_bounds, normalize
from ..jit import njit, prange
from ..raycast import Raycaster

PENETRATION = 0.01  # of the height: deepest skin point inside the terrain
AREA_INSIDE = 0.001  # of the skin's area inside the terrain
REST_MEDIAN, REST_P95 = 0.02, 0.10  # of the height: the bottom's gap where the terrain supports it
TOUCH = 0.05  # of the height: the bottom's least gap, where no part of it lies flat on terrain
SHEAR_DEGREES = 20.0  # F1's lift direction this far from the terrain normal distorts the model
_BOTTOM = 0.02  # of the height: the model's bottom skin
_INSIDE = 1e-3  # of the height: a skin point deeper than this is inside the terrain
_INNER = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6],
                   [1 / 6, 1 / 6, 2 / 3]])
_SUPPORT = 0.5  # of the height: a gap wider than this is not support (a hole, a table's edge)


@dataclass(frozen=True)
class Finding:
    """A figure past its limit: the message's text and where along the path it happens."""

    message: str
    hint: str
    u0: float
    u1: float
    pixel: tuple[float, float] | None

    def text(self) -> str:
        where = f"u {self.u0:.2f}..{self.u1:.2f}"
        if self.pixel is not None:
            where += f", pixel <{self.pixel[0]:.0f}, {self.pixel[1]:.0f}>"
        return f"{self.message} ({where})"

    def as_dict(self) -> dict:
        return {"message": self.text(), "hint": self.hint}



def _outward(grid_u: np.ndarray, grid_normals: np.ndarray, u: np.ndarray) -> np.ndarray:
    return normalize(np.stack([np.interp(u, grid_u, grid_normals[:, k]) for k in range(3)], axis=1))


def _where(camera: Camera, u: np.ndarray, points: np.ndarray, bad: np.ndarray,
           worst: int) -> tuple[float, float, tuple[float, float] | None]:
    pixel, _ = camera.project(points[worst][None])
    px = None if not np.isfinite(pixel).all() else (float(pixel[0, 0]), float(pixel[0, 1]))
    return float(u[bad].min()), float(u[bad].max()), px


#: Probed faces per block of skin_contact's samples (4 each): bounded memory at any size.
_FACE_BLOCK = 1 << 16
#: Faces per partial sum of the areas (the figures' summation order, kept from when the
#: samples of every face were made in blocks of this many).
_AREA_BLOCK = 1 << 16
#: Faces with no terrain face within this many probe offsets (Raycaster.offset_bounds' 1e-7 of
#: the scene) are not probed: the way down reaches 64 offsets past a non-bottom sample.
_CLEAR_OFFSETS = 256.0
#: False probes every face's samples (the tests compare both).
_CULL = True


@njit(cache=True)
def _interp_unit(u, grid_u, grid_normals, out, row):
    """out[row] = the unit route normal at u: np.interp of each component, then normalize."""
    n = grid_u.size
    if u <= grid_u[0]:
        for k in range(3):
            out[row, k] = grid_normals[0, k]
    elif u >= grid_u[n - 1]:
        for k in range(3):
            out[row, k] = grid_normals[n - 1, k]
    else:
        lo, hi = 0, n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if grid_u[mid] <= u:
                lo = mid
            else:
                hi = mid
        for k in range(3):
            slope = (grid_normals[hi, k] - grid_normals[lo, k]) / (grid_u[hi] - grid_u[lo])
            out[row, k] = slope * (u - grid_u[lo]) + grid_normals[lo, k]
    length = np.sqrt(out[row, 0] ** 2 + out[row, 1] ** 2 + out[row, 2] ** 2)
    if length > 1e-300:
        for k in range(3):
            out[row, k] /= length
    else:
        out[row, 0], out[row, 1], out[row, 2] = 0.0, 1.0, 0.0


@njit(cache=True, parallel=True)
def _face_samples(vertices, uvw, faces, index, inner, grid_u, grid_normals):
    """The samples of faces[index]: for each, its len(inner) points (barycentric rows of
    inner), their u and w and the unit route normal under them (_outward). Faces are
    independent (no sums across them), so they are shared among threads."""
    m, s = index.size, inner.shape[0]
    points = np.empty((m * s, 3))
    u = np.empty(m * s)
    w = np.empty(m * s)
    out = np.empty((m * s, 3))
    for f in prange(m):
        g = index[f]
        a, b, c = faces[g, 0], faces[g, 1], faces[g, 2]
        for q in range(s):
            row = f * s + q
            l0, l1, l2 = inner[q, 0], inner[q, 1], inner[q, 2]
            for k in range(3):
                points[row, k] = l0 * vertices[a, k] + l1 * vertices[b, k] + l2 * vertices[c, k]
            u[row] = l0 * uvw[a, 0] + l1 * uvw[b, 0] + l2 * uvw[c, 0]
            w[row] = l0 * uvw[a, 2] + l1 * uvw[b, 2] + l2 * uvw[c, 2]
            _interp_unit(u[row], grid_u, grid_normals, out, row)
    return points, u, w, out


@njit(cache=True)
def _any_marked(marked, lo, hi):
    """Whether any cell of marked[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] is set (the first
    one found ends the search)."""
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                if marked[i, j, k]:
                    return True
    return False


@njit(cache=True, parallel=True)
def _probed(vertices, uvw, faces, inner, vertex_depth, bottom, marked, origin, cell, margin):
    """((m,) bool, (m,) float): the faces whose samples need probes, and every face's area
    (half the norm of its edges' cross). A face needs no probes when its corners are outside
    the terrain (depth below -margin), none of its samples is on the bottom skin (w <= bottom,
    as _face_samples computes w), and its box grown by margin meets no marked cell (no terrain
    face within margin of it). marked: an empty grid probes every face."""
    m = faces.shape[0]
    probe = np.empty(m, np.bool_)
    area = np.empty(m)
    for f in prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e10, e11, e12 = (vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1],
                         vertices[b, 2] - vertices[a, 2])
        e20, e21, e22 = (vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1],
                         vertices[c, 2] - vertices[a, 2])
        x = e11 * e22 - e12 * e21
        y = e12 * e20 - e10 * e22
        z = e10 * e21 - e11 * e20
        area[f] = 0.5 * np.sqrt(x * x + y * y + z * z)
        if marked.size == 0:
            probe[f] = True
            continue
        need = max(vertex_depth[a], vertex_depth[b], vertex_depth[c]) >= -margin
        for q in range(inner.shape[0]):
            if need:
                break
            need = inner[q, 0] * uvw[a, 2] + inner[q, 1] * uvw[b, 2] + inner[q, 2] * uvw[c, 2] <= bottom
        if not need:
            lo = np.empty(3, np.int64)
            hi = np.empty(3, np.int64)
            for k in range(3):
                low = min(vertices[a, k], vertices[b, k], vertices[c, k]) - margin
                high = max(vertices[a, k], vertices[b, k], vertices[c, k]) + margin
                lo[k] = max(int(np.floor((low - origin[k]) / cell)), 0)
                hi[k] = min(int(np.floor((high - origin[k]) / cell)) + 1, marked.shape[k])
            need = _any_marked(marked, lo, hi)
        probe[f] = need
    return probe, area


@njit(cache=True, parallel=True)
def _vertex_outward(u, grid_u, grid_normals):
    out = np.empty((u.size, 3))
    for i in prange(u.size):
        _interp_unit(u[i], grid_u, grid_normals, out, i)
    return out


class _SkinTally:
    """What skin_contact keeps of each block of samples: the deepest point, the u-ranges of
    the samples past the limits, the inside area and the bottom's gaps (all it reports)."""

    def __init__(self, height: float, near_crease):
        self.height, self.near_crease = height, near_crease
        self.deepest, self.deepest_point = -np.inf, None
        self.bad_range = [np.inf, -np.inf]  # u of samples deeper than PENETRATION
        self.inside_range = [np.inf, -np.inf]  # u of samples inside at all
        self.area_inside = 0.0
        self.gaps, self.gap_points, self.gap_u = [], [], []
        self.unsupported = 0
        self.touch = np.inf  # the bottom's least gap anywhere, creases and bridges included
        self.touch_point, self.touch_u = None, 0.0

    def add(self, points, u, w, depth):
        h = self.height
        if depth.size and depth.max() > self.deepest:
            worst = int(np.argmax(depth))
            self.deepest, self.deepest_point = float(depth[worst]), points[worst]
        inside = depth > _INSIDE * h  # as deep as this counts as inside, not a rounding hair
        for mask, rng in ((depth > PENETRATION * h, self.bad_range), (inside, self.inside_range)):
            if mask.any():
                rng[0], rng[1] = min(rng[0], float(u[mask].min())), max(rng[1], float(u[mask].max()))
        bottom_skin = w <= _BOTTOM
        bottom = np.flatnonzero(bottom_skin & ~inside)
        if (inside & bottom_skin).any():
            self.touch = 0.0
        elif bottom.size and -depth[bottom].max() < self.touch:
            nearest = bottom[int(np.argmax(depth[bottom]))]  # the first of the nearest
            self.touch, self.touch_point = float(-depth[nearest]), points[nearest]
            self.touch_u = float(u[nearest])
        off, ub = np.zeros(bottom.size, dtype=bool), u[bottom]
        for u0, u1 in (self.near_crease if self.near_crease is not None else ()):
            off |= (ub >= u0) & (ub <= u1)  # a few creases, over the bottom samples only
        bottom = bottom[~off]
        gap = -depth[bottom]
        supported = gap <= _SUPPORT * h
        self.unsupported += int((~supported).sum())
        self.gaps.append(gap[supported])
        self.gap_points.append(points[bottom[supported]])
        self.gap_u.append(u[bottom[supported]])


def _block_depth(raycaster: Raycaster, points: np.ndarray, outward: np.ndarray, w: np.ndarray,
                 height: float) -> np.ndarray:
    """offset_bounds of the samples; the way down reaches only as far as a figure can use it:
    past the support gap for the bottom skin, and just past the point for the rest (whose
    depth counts only when positive): depths that no figure reads may come back -inf."""
    reach = np.where(w <= _BOTTOM, _SUPPORT * height, 0.0)
    bound = raycaster.offset_bounds(points, outward, reach)
    return np.where(np.isfinite(bound), bound, -np.inf)


def _probed_faces(vertices: np.ndarray, uvw: np.ndarray, faces: np.ndarray,
                  vertex_depth: np.ndarray, raycaster: Raycaster) -> tuple[np.ndarray, np.ndarray]:
    """((m,) bool, (m,) float): the faces whose inside samples skin_contact probes (_probed),
    and the faces' areas. The rest are
    clear of the terrain: no terrain face comes within _CLEAR_OFFSETS probe offsets of them
    (a grid of cells over the model, Raycaster.surface_cells), so they cross no surface, lie
    wholly on their corners' side of it (outside), and their samples' probes, on the way up
    and a few offsets down, would meet no back face and nothing within reach: depth -inf,
    which no figure reads. Every face is probed when the grid cannot be built cheaply."""
    margin = _CLEAR_OFFSETS * 1e-7 * max(1.0, raycaster.size)
    low, high = column_bounds(vertices) if len(vertices) else (np.zeros(3), np.zeros(3))
    low, high = low - margin, high + margin
    extent = high - low
    target = float(np.clip(2 * len(faces), 1 << 16, 1 << 23))
    cell = max(float(np.prod(np.maximum(extent, 1e-300))) ** (1.0 / 3.0) / target ** (1.0 / 3.0),
               float(extent.max()) / 4096.0, margin)
    shape = np.maximum(1, np.ceil(extent / cell)).astype(np.int64)
    while shape.prod() > 2 * target:
        cell *= 1.25
        shape = np.maximum(1, np.ceil(extent / cell)).astype(np.int64)
    marked = None
    if _CULL and len(faces) and np.isfinite(extent).all():
        marked = raycaster.surface_cells(low, cell, tuple(shape), margin, int(16 * target))
    if marked is None:
        marked = np.zeros((0, 0, 0), dtype=bool)
    return _probed(vertices, uvw, faces, _INNER, vertex_depth, _BOTTOM, marked, low, cell, margin)


def _area_inside(area: np.ndarray, index: np.ndarray, inside: np.ndarray) -> float:
    """The area the inside samples stand for (a quarter of their face's each): inside (k, 4)
    bool of the samples of faces index (k,), summed per _AREA_BLOCK faces in order over all
    the block's samples, as when each block's samples were all probed (the same float)."""
    s = len(_INNER)
    total = 0.0
    block = index // _AREA_BLOCK
    for b in np.unique(block):
        start = b * _AREA_BLOCK
        stop = min(area.size, start + _AREA_BLOCK)
        full = np.zeros(s * (stop - start), dtype=bool)
        rows = (index[block == b] - start)[:, None] * s + np.arange(s)
        full[rows.ravel()] = inside[block == b].ravel()
        total += float((np.repeat(area[start:stop] / s, s) * full).sum())
    return total


def skin_contact(mesh: Mesh, uvw: np.ndarray, grid_u: np.ndarray, grid_normals: np.ndarray,
                 raycaster: Raycaster, camera: Camera, height: float,
                 near_crease: np.ndarray | None = None,
                 must_touch: bool = True) -> tuple[dict, list[Finding]]:
    """Penetration and rest of the emitted mesh (vertices (n, 3) with their uvw (n, 3), faces
    (m, 3)) against the terrain; returns report.json's figures and the findings past limits.

    Samples are the vertices and four points inside each face, each standing for a quarter of
    its area (the centroid and three towards the corners: a long triangle cuts into the terrain
    between its corners); the rest is measured on the bottom skin (w <= 2%) where the terrain
    below is within half the height and flat: not within a height of a crease, where a model
    cannot lie flat (near_crease: (k, 2) u-intervals to leave out). `touch` is the bottom's least
    gap anywhere, creases included: a stiff plank on stair noses touches them along a line and
    lies nowhere flat, so it has no rest figures, but it must still touch (`must_touch`; the
    stage lets springs that bridged part of the strip answer for that with their own check that
    the beam rests on a support: a tapered snake's bottom band lies where its body is thickest,
    over the gap). A face's inside samples are probed only where they could read anything
    (_probed_faces: the bottom skin, faces near the terrain or with a corner in it; at 1M
    triangles on stairs ~1 in 8), with the figures of probing all. The faces' samples are made
    and probed _FACE_BLOCK faces at a time (compiled), so memory does not grow with the model."""
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    uvw = np.ascontiguousarray(uvw, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    grid_u = np.ascontiguousarray(grid_u, dtype=np.float64)
    grid_normals = np.ascontiguousarray(grid_normals, dtype=np.float64)
    tally = _SkinTally(height, near_crease)
    vertex_depth = _block_depth(raycaster, vertices,
                                _vertex_outward(uvw[:, 0], grid_u, grid_normals), uvw[:, 2], height)
    tally.add(vertices, uvw[:, 0], uvw[:, 2], vertex_depth)
    probed, area = _probed_faces(vertices, uvw, faces, vertex_depth, raycaster)
    del vertex_depth
    probed = np.flatnonzero(probed)
    inside_faces, inside_samples = [], []
    for start in range(0, probed.size, _FACE_BLOCK):  # blocks of probed faces, not faces
        index = probed[start : start + _FACE_BLOCK]
        points, u, w, outward = _face_samples(vertices, uvw, faces, index, _INNER, grid_u,
                                              grid_normals)
        depth = _block_depth(raycaster, points, outward, w, height)
        tally.add(points, u, w, depth)
        inside = (depth > _INSIDE * height).reshape(-1, len(_INNER))
        some = inside.any(axis=1)
        if some.any():
            inside_faces.append(index[some]), inside_samples.append(inside[some])
    total_area = 0.0
    for start in range(0, len(faces), _AREA_BLOCK):
        total_area += float(area[start : start + _AREA_BLOCK].sum())
    if inside_faces:
        tally.area_inside = _area_inside(area, np.concatenate(inside_faces),
                                         np.concatenate(inside_samples))
    rest = np.concatenate(tally.gaps)
    area_inside = tally.area_inside / total_area if total_area > 0 else 0.0
    deepest = max(0.0, tally.deepest) if np.isfinite(tally.deepest) else 0.0
    figures = {
        "penetration": deepest, "area_inside": area_inside,
        "rest_median": float(np.median(rest)) if rest.size else None,
        "rest_p95": float(np.percentile(rest, 95)) if rest.size else None,
        "bottom_samples": int(rest.size + tally.unsupported), "bottom_unsupported": tally.unsupported,
        "touch": float(max(tally.touch, 0.0)) if np.isfinite(tally.touch) else None,
    }
    findings = []
    if deepest > PENETRATION * height or area_inside > AREA_INSIDE:
        u0, u1 = tally.bad_range if np.isfinite(tally.bad_range[0]) else tally.inside_range
        findings.append(Finding(
            f"the model cuts {deepest:.3g} into the terrain ({100 * deepest / height:.1f}% of its "
            f"height; {100 * area_inside:.2f}% of its skin inside)",
            "add `refine { tolerance ... }` so long triangles bend with the terrain, or lower "
            "`clearance`", u0, u1, _pixel(camera, tally.deepest_point)))
    if rest.size:
        median, p95 = figures["rest_median"], figures["rest_p95"]
        if median > REST_MEDIAN * height or p95 > REST_P95 * height:
            bottom_u = np.concatenate(tally.gap_u)
            bad = rest > REST_MEDIAN * height
            worst = int(np.argmax(rest))
            findings.append(Finding(
                f"the model floats above the terrain: its bottom is {median:.3g} above it in the "
                f"median, {p95:.3g} at the 95th percentile ({100 * median / height:.1f}% and "
                f"{100 * p95 / height:.1f}% of its height)",
                "the terrain bends more sharply than the lattice can follow: raise `lattice` or "
                "`samples` along u", float(bottom_u[bad].min()), float(bottom_u[bad].max()),
                _pixel(camera, np.concatenate(tally.gap_points)[worst])))
    elif must_touch and figures["touch"] is not None and figures["touch"] > TOUCH * height:
        # no part of the bottom lies on terrain (all of it over creases or where springs lifted
        # it), and none comes within 5% of h of it: nothing holds the model up
        findings.append(Finding(
            f"the model touches the terrain nowhere: its bottom comes no nearer to it than "
            f"{figures['touch']:.3g} ({100 * figures['touch'] / height:.1f}% of its height)",
            "lower `stiffness` if springs hold it up, or sketch the path over the terrain",
            tally.touch_u, tally.touch_u, _pixel(camera, tally.touch_point)))
    return figures, findings


def _pixel(camera: Camera, point: np.ndarray) -> tuple[float, float] | None:
    pixel, _ = camera.project(np.asarray(point, dtype=np.float64)[None])
    return None if not np.isfinite(pixel).all() else (float(pixel[0, 0]), float(pixel[0, 1]))


def extrude_shear(volume, grid_u: np.ndarray, grid_normals: np.ndarray, span: tuple[float, float],
                  camera: Camera) -> tuple[float, Finding | None]:
    """The largest angle (degrees) between F1's lift F_w and the terrain normal over the span."""
    u = np.linspace(span[0], span[1], 65)
    uvw = np.stack([u, np.full_like(u, 0.5), np.zeros_like(u)], axis=1)
    points, jac = volume.evaluate_with_jacobian(uvw)
    lift = normalize(jac[:, :, 2])
    normal = _outward(grid_u, grid_normals, u)
    angle = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", lift, normal)), 0.0, 1.0)))
    worst = int(np.argmax(angle))
    if angle[worst] <= SHEAR_DEGREES:
        return float(angle[worst]), None
    bad = angle > SHEAR_DEGREES
    u0, u1, px = _where(camera, u, points, bad, worst)
    return float(angle[worst]), Finding(
        f"`volume extrude` lifts the model along the camera ray, {angle[worst]:.0f} degrees from "
        "the terrain's normal: it is sheared and leans toward the camera",
        "use `volume offset` (the default), which stands the model up along the terrain's normal",
        u0, u1, px)


CROSS_MEAN, CROSS_MAX = 0.03, 0.15  # the model's cross-section: mean and largest distortion


@njit(cache=True, inline="always")
def _unit3(x0, x1, x2):
    """normalize's unit vector: the norm's sum in axis order, +y below 1e-300."""
    length = np.sqrt((x0 * x0 + x1 * x1) + x2 * x2)
    if length > 1e-300:
        return x0 / length, x1 / length, x2 / length
    return 0.0, 1.0, 0.0


@njit(cache=True, inline="always")
def _abs_dot(a0, a1, a2, b0, b1, b2):
    """|einsum('ij,ij->i')| of one row, in einsum's order: ((0 + a0 b0) + a2 b2) + a1 b1."""
    return abs(((0.0 + a0 * b0) + a2 * b2) + a1 * b1)


@njit(cache=True, inline="always")
def _tilt(c):
    """1 - sqrt(clip(1 - c^2, 0, 1)), NaN kept as np.clip keeps it."""
    x = 1.0 - c * c
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    return 1.0 - np.sqrt(x)


@njit(cache=True, inline="always")
def _max_nan(a, b):
    """np.maximum of two numbers (NaN wins)."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@njit(cache=True, parallel=True)
def _distortion(total, scale_y, scale_z):
    """(n,) cross_section's distortion per vertex from total (n, 3, 3) = J A, the numpy
    formulation's numbers one vertex at a time (normalize, np.linalg.norm, einsum's order,
    np.clip, np.maximum.reduce over the five figures in order), without its (n, 3) temporaries."""
    n = total.shape[0]
    out = np.empty(n)
    for i in prange(n):
        l0, l1, l2 = _unit3(total[i, 0, 0], total[i, 1, 0], total[i, 2, 0])
        p0, p1, p2 = total[i, 0, 1], total[i, 1, 1], total[i, 2, 1]
        q0, q1, q2 = total[i, 0, 2], total[i, 1, 2], total[i, 2, 2]
        length_up = np.sqrt((p0 * p0 + p1 * p1) + p2 * p2)
        length_across = np.sqrt((q0 * q0 + q1 * q1) + q2 * q2)
        u0, u1, u2 = _unit3(p0, p1, p2)
        a0, a1, a2 = _unit3(q0, q1, q2)
        d = _max_nan(abs(length_up / scale_y - 1.0), abs(length_across / scale_z - 1.0))
        d = _max_nan(d, _abs_dot(u0, u1, u2, a0, a1, a2))
        d = _max_nan(d, _tilt(_abs_dot(l0, l1, l2, u0, u1, u2)))
        out[i] = _max_nan(d, _tilt(_abs_dot(l0, l1, l2, a0, a1, a2)))
    return out


def _distortion_numpy(total: np.ndarray, scale_y: float, scale_z: float) -> np.ndarray:
    """_distortion in numpy: the reference a test holds the compiled pass to."""
    along, up, across = normalize(total[:, :, 0]), total[:, :, 1], total[:, :, 2]
    length_up, length_across = np.linalg.norm(up, axis=1), np.linalg.norm(across, axis=1)
    up_unit, across_unit = normalize(up), normalize(across)

    def cos(a, b):
        return np.abs(np.einsum("ij,ij->i", a, b))

    def tilt(c):  # a ring tilted by theta (sin theta = c) against its axis: radius error 1 - cos theta
        return 1.0 - np.sqrt(np.clip(1.0 - c * c, 0.0, 1.0))

    # lengths against the asked ones, the section's squareness, and its tilt against the length
    return np.maximum.reduce([np.abs(length_up / scale_y - 1.0), np.abs(length_across / scale_z - 1.0),
                              cos(up_unit, across_unit), tilt(cos(along, up_unit)),
                              tilt(cos(along, across_unit))])


def section_scales(height: float, half_width: float, extent: np.ndarray) -> tuple[float, float]:
    """(scale_y, scale_z) of cross_section: the world lengths per model unit that `height` and
    the strip's half-width ask of the model's y and z extents (extent (3,))."""
    return (float(height / max(extent[1], 1e-12)),
            float(2.0 * half_width / max(extent[2], 1e-12)))


def section_distortion(total: np.ndarray, scale_y: float, scale_z: float) -> np.ndarray:
    """(n,) cross_section's distortion per vertex from total (n, 3, 3) = J A."""
    return _distortion(np.ascontiguousarray(total, dtype=np.float64), float(scale_y),
                       float(scale_z))


def cross_section(volume, uvw: np.ndarray, A: np.ndarray, scale_y: float, scale_z: float,
                  camera: Camera, points: np.ndarray | None = None,
                  total: np.ndarray | None = None,
                  distortion: np.ndarray | None = None) -> tuple[dict, Finding | None]:
    """How much the deformation distorts the model's cross-section (its y-z plane): at every
    vertex (uvw (n, 3); A (3, 3) = d(uvw)/d(model)), the world images of the model's y and z axes
    against the lengths the `height` and `width` ask for (scale_y, scale_z), the cosine of the
    angle between them, and how far the section tilts against the image of the x axis (1 - cos
    of the tilt). A ring of a tube stays round and square to its axis exactly when all are 0; the
    largest is its radius error to first order. points (n, 3) = F(uvw) and total (n, 3, 3) =
    J A, when the deformation already has them (deform_with_jacobian), are not evaluated again;
    nor is J with distortion (n,), section_distortion's figures (deform.deform_measured's)."""
    if distortion is None:
        if points is None or total is None:
            points, jac = volume.evaluate_with_jacobian(uvw)
            total = jac @ A
        distortion = section_distortion(total, scale_y, scale_z)
    elif points is None:
        points = volume.evaluate(uvw)
    figures = {"mean": float(distortion.mean()), "max": float(distortion.max())} if len(uvw) else {}
    if not len(uvw) or (figures["mean"] <= CROSS_MEAN and figures["max"] <= CROSS_MAX):
        return figures, None
    bad = distortion > CROSS_MAX
    bad = bad if bad.any() else distortion > CROSS_MEAN
    u0, u1, px = _where(camera, uvw[:, 0], points, bad, int(np.argmax(distortion)))
    return figures, Finding(
        f"the model's cross-section is distorted by {100 * figures['max']:.0f}% at most "
        f"({100 * figures['mean']:.1f}% on average): its width and height there are not the ones "
        "asked for", "the terrain bends across or under the model more tightly than it can follow: "
        "lower `height`, narrow `width`, or sketch the path over gentler terrain", u0, u1, px)
