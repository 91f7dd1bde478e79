"""Procedural shapes: the primitives a scene names (`box { ... }`) and the deformable models.

Every builder takes the dict of its parameters (all names present, defaults filled in, vectors as
tuples of floats) and returns a `Mesh` in a right-handed, y-up frame: faces counter-clockwise seen
from outside, unit outward vertex normals, sharp edges by duplicated vertices. Builders raise
`ValueError` for combinations no mesh can satisfy; the resolver turns that into a `SceneError`.

Models (`ShapeSpec.model`) are built in their own frame, the one the placement maps onto the
deformation's parametric box: length along +x from x = 0, width along z centred on z = 0, height
along +y from y = 0. They are tessellated finely along x so that bending them looks smooth.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from scenec.geometry import ops
from scenec.geometry.mesh import Material, Mesh
from scenec.keys import REQUIRED
from scenec.keys import Key as Param  # a shape's parameter is a key of its block

__all__ = ["REQUIRED", "SHAPES", "Param", "ShapeSpec"]


@dataclass(frozen=True)
class ShapeSpec:
    """A named shape: its parameters, its builder, and whether it is a deformable model."""

    name: str
    params: dict[str, Param]
    build: Callable[..., Mesh]
    doc: str = ""
    model: bool = False
    creases: bool = False  # build takes the crease angle: build(params, smooth)

    def make(self, params: dict, smooth: float = 30.0) -> Mesh:
        """The shape with its exact normals; `smooth` (degrees) decides the creases of shapes
        that have polyline outlines (a jar's profile); 0 or less: every face flat."""
        mesh = self.build(params, smooth) if self.creases else self.build(params)
        return ops.flat_mesh(mesh) if smooth <= 0 else mesh


# ---- frames and transforms -----------------------------------------------------------------

# A proper rotation taking local +y (the axis of every surface of revolution) to world +x.
_X_FROM_Y = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _positive(params: dict, *names: str) -> None:
    for name in names:
        if not params[name] > 0:
            raise ValueError(f"`{name}` must be positive, got {params[name]:g}")


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3,) a x b of two (3,) vectors: np.cross's products and differences in its order (so
    its bits), without its ~60 us of axis handling (an ant's pose makes 24 of these)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _world_from_axis(axis: np.ndarray) -> np.ndarray:
    """(3, 3) proper rotation taking local +y to the unit vector along (3,) `axis`.

    Its columns are (e1, w, e3) with e3 = e1 x w, so cross products (and windings) survive.
    """
    w = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = _cross(helper, w)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, w, _cross(e1, w)], axis=1)


def _transform(mesh: Mesh, rotation=None, offset=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)) -> Mesh:
    """`mesh` scaled per axis (positive factors), then rotated, then moved by `offset`.

    Normals go through the inverse transpose: divided by the scale, rotated, renormalized.
    """
    rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)
    return mesh.with_geometry(
        (mesh.vertices * scale) @ rotation.T + np.asarray(offset, dtype=np.float64),
        mesh.faces, ops.normalize((mesh.normals / scale) @ rotation.T))


def _on_ground(mesh: Mesh) -> Mesh:
    """A model moved into its frame: min x = 0, min y = 0, z centred on its bounding box."""
    lo, hi = mesh.bounds
    return _transform(mesh, offset=(-lo[0], -lo[1], -0.5 * (lo[2] + hi[2])))


# ---- surfaces of revolution (local frame: axis +y) ------------------------------------------


def _revolve(radius, height, normal_rh, segments: int, wrap: bool = False) -> Mesh:
    """The surface sweeping a profile (radius, height) around +y, smooth, without seams.

    radius, height: (k,) float profile points; normal_rh: (k, 2) float the outward profile
    normal as (radial, axial) components. The profile must run so that (dy, -dr) is outward:
    upward along the outside of a solid. Rings of radius 0 collapse to a pole or apex (see
    `ops.ring_strip`); wrap joins the last ring to the first (a closed profile, the torus).
    """
    radius = np.asarray(radius, dtype=np.float64)
    height = np.asarray(height, dtype=np.float64)
    normal_rh = np.asarray(normal_rh, dtype=np.float64)
    collapsed = radius <= 1e-12 * max(float(np.abs(radius).max()), 1e-300)
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    # A collapsed ring's point j stands for the wedge between j and j + 1: normal at mid-angle.
    angle = theta[None, :] + np.where(collapsed, np.pi / segments, 0.0)[:, None]
    cos, sin = np.cos(angle), np.sin(angle)
    r = np.where(collapsed, 0.0, radius)[:, None]
    positions = np.stack([r * cos, np.broadcast_to(height[:, None], cos.shape), r * sin], -1)
    nr, ny = normal_rh[:, 0:1], normal_rh[:, 1:2]
    normals = np.stack([nr * cos, np.broadcast_to(ny, cos.shape), nr * sin], axis=-1)
    return ops.ring_strip(positions, normals, collapsed, wrap_rings=wrap)


def _disc(radius: float, height: float, segments: int, up: bool) -> Mesh:
    """A flat fan at `height` facing +y (up) or -y, its rim matching `_revolve`'s rings."""
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rim = np.stack([radius * np.cos(theta), np.full(segments, height), radius * np.sin(theta)], 1)
    vertices = np.concatenate([[[0.0, height, 0.0]], rim])
    j0 = np.arange(1, segments + 1)
    j1 = j0 % segments + 1
    centre = np.zeros(segments, dtype=np.int64)
    faces = np.stack([centre, j1, j0] if up else [centre, j0, j1], axis=1)
    normal = np.array([0.0, 1.0 if up else -1.0, 0.0])
    return Mesh(vertices, faces, np.tile(normal, (len(vertices), 1)))


def _profile_normals(radius: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(k, 2) float outward normals (radial, axial) of a polyline profile, from its tangent.

    The tangent at a point is the sum of its two unit segment directions (one at the ends).
    """
    step = np.stack([np.diff(radius), np.diff(height)], axis=1)
    unit = step / np.linalg.norm(step, axis=1, keepdims=True)
    tangent = np.zeros((len(radius), 2))
    tangent[:-1] += unit
    tangent[1:] += unit
    return ops.normalize(np.stack([tangent[:, 1], -tangent[:, 0], np.zeros(len(radius))], 1))[:, :2]


def _frustum(base, cap, base_radius: float, cap_radius: float, segments: int, capped: bool) -> Mesh:
    """A cylinder or cone from point `base` to point `cap`; flat end discs where radius > 0."""
    base = np.asarray(base, dtype=np.float64)
    axis = np.asarray(cap, dtype=np.float64) - base
    length = float(np.linalg.norm(axis))
    if length <= 0:
        raise ValueError("`base` and `cap` are the same point")
    if base_radius <= 0 and cap_radius <= 0:
        raise ValueError("at least one radius must be positive")
    slant = ops.normalize(np.array([length, base_radius - cap_radius, 0.0]))[:2]
    parts = [_revolve([base_radius, cap_radius], [0.0, length], [slant, slant], segments)]
    if capped and base_radius > 0:
        parts.append(_disc(base_radius, 0.0, segments, up=False))
    if capped and cap_radius > 0:
        parts.append(_disc(cap_radius, length, segments, up=True))
    return _transform(ops.concat(parts), _world_from_axis(axis), base)


@lru_cache(maxsize=16)
def _unit_cylinder(radius: float, segments: int) -> tuple[Mesh, np.ndarray]:
    """_frustum's local mesh of a capped cylinder of `radius` and length 1 (axis +y), and the
    (n,) bool vertices at y = 1: for length L those sit at y = L and nothing else changes (the
    slant normal is (1, 0) exactly for any L)."""
    local = ops.concat([_revolve([radius, radius], [0.0, 1.0], [[1.0, 0.0], [1.0, 0.0]], segments),
                        _disc(radius, 0.0, segments, up=False), _disc(radius, 1.0, segments, up=True)])
    for array in (local.vertices, local.faces, local.normals):
        array.flags.writeable = False
    return local, local.vertices[:, 1] == 1.0


def _cylinder(base, cap, radius: float, segments: int) -> Mesh:
    """_frustum(base, cap, radius, radius, segments, True), the same arrays bit for bit, from
    a cached unit cylinder: an ant's twelve leg segments are rebuilt for every pose."""
    base = np.asarray(base, dtype=np.float64)
    axis = np.asarray(cap, dtype=np.float64) - base
    length = float(np.linalg.norm(axis))
    if length <= 0:
        raise ValueError("`base` and `cap` are the same point")
    local, top = _unit_cylinder(float(radius), int(segments))
    vertices = local.vertices.copy()
    vertices[top, 1] = length
    return _transform(Mesh(vertices, local.faces, local.normals), _world_from_axis(axis), base)


def _ellipsoid(centre, semi_axes, rings: int, segments: int) -> Mesh:
    """An ellipsoid with semi-axes (a, b, c) along x, y, z; its rings run along x."""
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, rings)
    unit = _revolve(np.cos(phi), np.sin(phi), np.stack([np.cos(phi), np.sin(phi)], 1), segments)
    return _transform(_transform(unit, _X_FROM_Y), offset=centre, scale=semi_axes)


# ---- flat-faced solids -----------------------------------------------------------------------

# The box's six sides: (fixed axis, at hi?, in-plane axis a, in-plane axis b) with a x b outward.
_BOX_SIDES = ((0, False, 2, 1), (0, True, 1, 2), (1, False, 0, 2),
              (1, True, 2, 0), (2, False, 1, 0), (2, True, 0, 1))


def _grid_box(lo, hi, counts=(1, 1, 1)) -> Mesh:
    """A closed axis-aligned box whose sides are counts[a] x counts[b] grids, flat-shaded.

    Shared edges use the same coordinates on both sides, so the box is watertight by position.
    """
    coords = [np.linspace(lo[k], hi[k], counts[k] + 1) for k in range(3)]
    parts = []
    for fixed, at_hi, a, b in _BOX_SIDES:
        ca, cb = coords[a], coords[b]
        points = np.empty((len(ca), len(cb), 3))
        points[..., fixed] = hi[fixed] if at_hi else lo[fixed]
        points[..., a] = ca[:, None]
        points[..., b] = cb[None, :]
        normal = np.zeros(3)
        normal[fixed] = 1.0 if at_hi else -1.0
        vertices = points.reshape(-1, 3)
        parts.append(Mesh(vertices, ops.grid_faces(len(ca), len(cb)),
                          np.tile(normal, (len(vertices), 1))))
    return ops.concat(parts)


def _prism(polygon: np.ndarray, z0: float, z1: float, fan_from: int) -> Mesh:
    """A flat-shaded prism: counter-clockwise xy `polygon` (m, 2) extruded over z in [z0, z1].

    The end caps are fans from vertex `fan_from`, which must see the whole polygon (star-shaped).
    """
    m = len(polygon)
    vertices = np.concatenate([np.column_stack([polygon, np.full(m, z)]) for z in (z0, z1)])
    k = (fan_from + 1 + np.arange(m - 2)) % m
    fan = np.stack([np.full(m - 2, fan_from), k, (k + 1) % m], axis=1)
    e0 = np.arange(m)
    e1 = (e0 + 1) % m
    sides = np.concatenate([np.stack([e0, e1, e1 + m], 1), np.stack([e0, e1 + m, e0 + m], 1)])
    faces = np.concatenate([fan + m, fan[:, ::-1], sides])
    facet = np.concatenate([np.zeros(m - 2), np.ones(m - 2), 2 + np.tile(e0, 2)]).astype(np.int64)
    return ops.facet_mesh(vertices, faces, facet)


# ---- rigid shapes ----------------------------------------------------------------------------


def _build_plane(p: dict) -> Mesh:
    _positive(p, "size")
    n = p["divisions"] + 1
    coord = np.linspace(-0.5 * p["size"], 0.5 * p["size"], n)
    z, x = np.meshgrid(coord, coord, indexing="ij")  # rows along z, columns along x: z x x = +y
    vertices = np.stack([x, np.full_like(x, p["y"]), z], axis=-1).reshape(-1, 3)
    return Mesh(vertices, ops.grid_faces(n, n), np.tile([0.0, 1.0, 0.0], (n * n, 1)))


def _build_box(p: dict) -> Mesh:
    c1, c2 = np.asarray(p["corner1"]), np.asarray(p["corner2"])
    lo, hi = np.minimum(c1, c2), np.maximum(c1, c2)
    if np.any(hi - lo <= 0):
        raise ValueError("the corners must differ in x, y and z")
    return _grid_box(lo, hi)


def _build_sphere(p: dict) -> Mesh:
    _positive(p, "radius")
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, max(2, p["segments"] // 2) + 1)
    cos, sin = np.cos(phi), np.sin(phi)
    unit = _revolve(cos, sin, np.stack([cos, sin], 1), p["segments"])
    return _transform(unit, offset=p["center"], scale=(p["radius"],) * 3)


def _build_cylinder(p: dict) -> Mesh:
    _positive(p, "radius")
    r = p["radius"]
    return _frustum(p["base"], p["cap"], r, r, p["segments"], p["capped"])


def _build_cone(p: dict) -> Mesh:
    if p["base_radius"] < 0 or p["cap_radius"] < 0:
        raise ValueError("radii must not be negative")
    return _frustum(p["base"], p["cap"], p["base_radius"], p["cap_radius"], p["segments"], True)


def _build_torus(p: dict) -> Mesh:
    _positive(p, "major", "minor")
    if p["minor"] >= p["major"]:
        raise ValueError(f"`minor` ({p['minor']:g}) must be less than `major` ({p['major']:g})")
    psi = np.linspace(0.0, 2.0 * np.pi, p["sides"], endpoint=False)
    cos, sin = np.cos(psi), np.sin(psi)
    radius = p["major"] + p["minor"] * cos
    return _revolve(radius, p["minor"] * sin, np.stack([cos, sin], 1), p["segments"], wrap=True)


def _build_stairs(p: dict) -> Mesh:
    _positive(p, "width", "depth", "rise")
    n, d, r = p["steps"], p["depth"], p["rise"]
    i = np.arange(n - 1, 0, -1)
    nosings = np.stack([np.stack([i * d, (i + 1) * r], 1), np.stack([i * d, i * r], 1)], 1)
    polygon = np.concatenate([[[0.0, 0.0], [n * d, 0.0], [n * d, n * r]],
                              nosings.reshape(-1, 2), [[0.0, r]]])
    # The region under a non-decreasing step function is star-shaped from its bottom-right corner.
    half = 0.5 * p["width"]
    return _prism(polygon, -half, half, fan_from=1)


def _build_dodecahedron(p: dict) -> Mesh:
    _positive(p, "radius")
    g = (1.0 + 5.0**0.5) / 2.0
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    ring = np.array([[0.0, a / g, b * g] for a in (-1, 1) for b in (-1, 1)])
    points = np.concatenate([cube, ring, np.roll(ring, 1, axis=1), np.roll(ring, 2, axis=1)])
    points *= p["radius"] / 3.0**0.5
    from scipy.spatial import ConvexHull  # imported here: only the dodecahedron needs scipy.spatial

    faces = ConvexHull(points).simplices.astype(np.int64)
    cross = ops.face_cross(points, faces)
    inward = np.einsum("ij,ij->i", cross, points[faces].mean(axis=1)) < 0
    faces[inward] = faces[inward][:, ::-1]
    _, facet = np.unique(np.round(ops.face_normals(points, faces), 6), axis=0, return_inverse=True)
    return _transform(ops.facet_mesh(points, faces, facet.reshape(-1)), offset=p["center"])


def _profile_runs(radius: np.ndarray, height: np.ndarray, smooth: float) -> list[slice]:
    """The profile cut at its corners: points where the polyline turns by more than `smooth`
    degrees. Each run is shaded smoothly; runs meet at a corner ring, which each has its own
    copy of (a crease, as a lathe's corner in POV-Ray's `lathe` or Blender's auto smooth)."""
    step = np.stack([np.diff(radius), np.diff(height)], axis=1)
    unit = step / np.linalg.norm(step, axis=1, keepdims=True)
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", unit[:-1], unit[1:]), -1.0, 1.0)))
    corners = 1 + np.flatnonzero(turn > smooth)
    bounds = [0, *corners.tolist(), len(radius) - 1]
    return [slice(a, b + 1) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def _build_jar(p: dict, smooth: float = 30.0) -> Mesh:
    profile = np.asarray(p["profile"], dtype=np.float64).reshape(-1, 2)
    if len(profile) < 2:
        raise ValueError("a jar's `profile` needs at least 2 points <radius, height>")
    radius, height = profile[:, 0], profile[:, 1]
    if np.any(radius < 0):
        raise ValueError("profile radii must not be negative")
    if np.any(radius[1:-1] == 0):
        raise ValueError("only the first and last profile points may lie on the axis (radius 0)")
    if np.any(np.hypot(np.diff(radius), np.diff(height)) == 0):
        raise ValueError("the profile repeats a point")
    if np.all(radius == 0):
        raise ValueError("the profile lies on the axis")
    # Shoelace area of the profile closed along the axis: negative means it runs inside out.
    r_closed = np.concatenate([[0.0], radius, [0.0]])
    y_closed = np.concatenate([[height[0]], height, [height[-1]]])
    area = np.sum(r_closed * np.roll(y_closed, -1) - np.roll(r_closed, -1) * y_closed)
    if area < 0:
        radius, height = radius[::-1], height[::-1]
    s = p["segments"]
    parts = [_revolve(radius[run], height[run], _profile_normals(radius[run], height[run]), s)
             for run in _profile_runs(radius, height, smooth)]
    # Closing the counter-clockwise profile along the axis, the first end's disc is traversed
    # outward from the axis (normal -y) and the last one back to it (normal +y).
    if p["closed"] and radius[0] > 0:
        parts.append(_disc(radius[0], height[0], s, up=False))
    if p["closed"] and radius[-1] > 0:
        parts.append(_disc(radius[-1], height[-1], s, up=True))
    return ops.drop_degenerate(ops.concat(parts))


def _value_noise(u: np.ndarray, v: np.ndarray, octaves: int, seed: int) -> np.ndarray:
    """Smooth fractal value noise in [0, 1) at (u, v) in [0, 1]^2, from a seeded Generator.

    Octave o has a (4 * 2^o + 1)^2 lattice of uniform values blended with the quintic fade
    6t^5 - 15t^4 + 10t^3 (C2, Perlin 2002) and weight 2^-o.
    """
    rng = np.random.default_rng(seed)
    total = np.zeros(np.broadcast(u, v).shape)
    weights = 0.0
    for octave in range(octaves):
        cells = 4 * 2**octave
        lattice = rng.random((cells + 1, cells + 1))
        fu, fv = u * cells, v * cells
        iu = np.minimum(fu.astype(np.int64), cells - 1)
        iv = np.minimum(fv.astype(np.int64), cells - 1)
        tu, tv = fu - iu, fv - iv
        su = tu**3 * (tu * (6 * tu - 15) + 10)
        sv = tv**3 * (tv * (6 * tv - 15) + 10)
        top = lattice[iu, iv] * (1 - sv) + lattice[iu, iv + 1] * sv
        bottom = lattice[iu + 1, iv] * (1 - sv) + lattice[iu + 1, iv + 1] * sv
        weight = 0.5**octave
        total += weight * (top * (1 - su) + bottom * su)
        weights += weight
    return total / weights


def _bilinear(grid: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(rows, cols) `grid` sampled bilinearly at u (along rows), v (along columns) in [0, 1]."""
    rows, cols = grid.shape
    fu, fv = u * (rows - 1), v * (cols - 1)
    iu = np.minimum(fu.astype(np.int64), rows - 2)
    iv = np.minimum(fv.astype(np.int64), cols - 2)
    tu, tv = fu - iu, fv - iv
    top = grid[iu, iv] * (1 - tv) + grid[iu, iv + 1] * tv
    bottom = grid[iu + 1, iv] * (1 - tv) + grid[iu + 1, iv + 1] * tv
    return top * (1 - tu) + bottom * tu


def _build_heightfield(p: dict) -> Mesh:
    size_x, size_z = p["size"]
    if size_x <= 0 or size_z <= 0:
        raise ValueError("`size` must be positive in both directions")
    n = p["resolution"] + 1
    t = np.linspace(0.0, 1.0, n)
    u, v = np.meshgrid(t, t, indexing="ij")  # u along z (rows), v along x (columns)
    if p["heights"] is None:
        h = p["amplitude"] * _value_noise(u, v, p["octaves"], p["seed"])
    else:
        rows = p["heights"]
        if len(rows) < 2 or len({len(r) for r in rows}) != 1 or len(rows[0]) < 2:
            raise ValueError("`heights` must be at least 2 rows of the same length (at least 2)")
        h = p["amplitude"] * _bilinear(np.asarray(rows, dtype=np.float64), u, v)
    x = (v - 0.5) * size_x
    z = (u - 0.5) * size_z
    dh_dz, dh_dx = np.gradient(h, size_z / (n - 1), size_x / (n - 1))
    normals = ops.normalize(np.stack([-dh_dx, np.ones_like(h), -dh_dz], axis=-1))
    vertices = np.stack([x, h, z], axis=-1).reshape(-1, 3)
    return Mesh(vertices, ops.grid_faces(n, n), normals.reshape(-1, 3))


def _build_teapot(p: dict, smooth: float = 30.0) -> Mesh:
    from scenec.geometry.teapot import teapot

    _positive(p, "size")
    return teapot(p["size"], p["subdivisions"], smooth)


# ---- deformable models -----------------------------------------------------------------------


def _snake_radius(x: np.ndarray, p: dict) -> np.ndarray:
    """The snake's radius along its axis: a tail taper, a head bulge and a rounded snout."""
    length, radius, head = p["length"], p["radius"], p["head"]
    cap = head * radius  # the snout is a half-ellipsoid as long as the head is wide
    head_x = length - cap
    tail_x = p["tail"] * length
    if head_x <= tail_x:
        raise ValueError("the snake is too short for its tail and head; raise `length`")
    taper = np.clip(x / tail_x, 0.0, 1.0) ** 0.6
    neck = np.exp(-(((x - head_x) / (2.5 * cap)) ** 2))
    bulge = 1.0 + (head - 1.0) * np.where(x < head_x, neck, 1.0)
    snout = np.sqrt(np.clip(1.0 - ((x - head_x) / cap) ** 2, 0.0, 1.0))
    # The tip must be exactly on the axis, or it becomes a needle-thin open ring.
    return np.where(x >= length, 0.0, radius * taper * bulge * np.where(x > head_x, snout, 1.0))


def _build_snake(p: dict) -> Mesh:
    _positive(p, "length", "radius", "head", "tail")
    x = np.linspace(0.0, p["length"], p["rings"])
    r = _snake_radius(x, p)
    tube = _revolve(r, x, _profile_normals(r, x), p["segments"])
    return _on_ground(ops.drop_degenerate(_transform(tube, _X_FROM_Y)))


def _build_rug(p: dict) -> Mesh:
    _positive(p, "length", "width", "thickness")
    n = p["divisions"]
    across = max(1, round(n * p["width"] / p["length"]))
    half = 0.5 * p["width"]
    return _grid_box((0.0, 0.0, -half), (p["length"], p["thickness"], half), (n, 1, across))


#: The built-in models' own materials: their other parts take the object's pigment.
ANT_LEGS_MATERIAL = Material("legs", (0.08, 0.05, 0.03))
CAR_TYRES = Material("tyres", (0.04, 0.04, 0.045))


# (hip x, foot x) of the hind, middle and front legs as fractions of the ant's length; the
# legs are listed side z < 0 first, hind to front, then side z > 0 (the order of a gait's feet).
ANT_LEGS = ((0.48, 0.22), (0.55, 0.55), (0.62, 0.86))


def ant_legs(p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hips, knees, feet), each (6, 3) float: the rest pose's joints in the builder's frame
    (before `_on_ground`), legs in ANT_LEGS order."""
    s = p["length"]
    y, leg = 0.2 * s, 0.012 * s
    rows = [((hx * s, y, side * 0.04 * s), ((0.3 * hx + 0.7 * fx) * s, y + 0.1 * s, side * 0.25 * s),
             (fx * s, leg, side * 0.38 * s)) for side in (-1.0, 1.0) for hx, fx in ANT_LEGS]
    hips, knees, feet = (np.array([r[i] for r in rows]) for i in range(3))
    return hips, knees, feet


def knees_for(hips: np.ndarray, knees: np.ndarray, feet: np.ndarray,
              moved: np.ndarray) -> np.ndarray:
    """(6, 3) knees that keep each leg's thigh and shin lengths with its foot at `moved`: the
    two-bone inverse kinematics in the plane of hip, foot and the rest knee's bend (the knee
    bends the way it did at rest). A foot out of reach straightens the leg toward it."""
    thigh = np.linalg.norm(knees - hips, axis=1)
    shin = np.linalg.norm(feet - knees, axis=1)
    reach = moved - hips
    dist = np.linalg.norm(reach, axis=1)
    along = reach / dist[:, None]
    bend = knees - hips
    bend -= np.einsum("ij,ij->i", bend, along)[:, None] * along
    bend = ops.normalize(bend)
    a = np.clip((thigh**2 - shin**2 + dist**2) / (2.0 * dist), -thigh, thigh)
    h = np.sqrt(np.maximum(thigh**2 - a**2, 0.0))
    return hips + a[:, None] * along + h[:, None] * bend


def ant_reach(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """((6, 3) hips, (6,) longest hip-to-foot distance): thigh plus shin of each leg."""
    hips, knees, feet = ant_legs(p)
    return hips, np.linalg.norm(knees - hips, axis=1) + np.linalg.norm(feet - knees, axis=1)


@lru_cache(maxsize=16)
def _ant_fixed(s: float) -> tuple[tuple[Mesh, ...], tuple[Mesh, ...]]:
    """The parts of an ant of length `s` that no pose moves: its three body ellipsoids and its
    two antennae (in the legs' material), built once per length (ant_row poses 69 ants; these
    were two thirds of each pose's parts). Their arrays are read-only: every pose shares them."""
    y = 0.2 * s  # body axis height
    body = (
        _ellipsoid((0.21 * s, y + 0.01 * s, 0.0), (0.21 * s, 0.13 * s, 0.13 * s), 24, 16),
        _ellipsoid((0.55 * s, y, 0.0), (0.15 * s, 0.07 * s, 0.07 * s), 16, 12),
        _ellipsoid((0.79 * s, y + 0.02 * s, 0.0), (0.11 * s, 0.09 * s, 0.09 * s), 16, 12),
    )
    leg = 0.012 * s
    antennae = tuple(ops.with_material(_cylinder((0.86 * s, y + 0.07 * s, side * 0.03 * s),
                                                 (s, y + 0.2 * s, side * 0.14 * s), 0.6 * leg, 6),
                                       ANT_LEGS_MATERIAL) for side in (-1.0, 1.0))
    for part in body + antennae:
        for array in (part.vertices, part.faces, part.normals, part.parts):
            if array is not None:
                array.flags.writeable = False
    return body, antennae


def ant_mesh(p: dict, feet: np.ndarray | None = None) -> Mesh:
    """The ant in the builder's frame, its feet at `feet` (6, 3) (None: the rest pose); the
    knees follow by `knees_for`, the body and antennae stay (_ant_fixed)."""
    _positive(p, "length")
    s = p["length"]
    body, antennae = _ant_fixed(s)
    parts = list(body)
    leg = 0.012 * s
    hips, knees, rest_feet = ant_legs(p)
    if feet is None:
        feet = rest_feet
    else:
        knees = knees_for(hips, knees, rest_feet, feet)
    for k in range(2):  # the two sides
        for i in range(3 * k, 3 * k + 3):
            # The thigh runs one radius past the knee: the joint closes, and no two parts'
            # vertices coincide (a shared cap centre would make the union non-manifold).
            thigh_end = knees[i] + leg * ops.normalize(knees[i] - hips[i])
            parts += [ops.with_material(_cylinder(hips[i], thigh_end, leg, 8), ANT_LEGS_MATERIAL),
                      ops.with_material(_cylinder(knees[i], feet[i], leg, 8), ANT_LEGS_MATERIAL)]
        parts.append(antennae[k])
    return ops.drop_degenerate(ops.concat(parts))


def ground_offset(mesh: Mesh) -> np.ndarray:
    """(3,) the move `_on_ground` gives `mesh`: a posed model takes its rest pose's, so a
    lifted foot does not lower the body."""
    lo, hi = mesh.bounds
    return np.array([-lo[0], -lo[1], -0.5 * (lo[2] + hi[2])])


def _build_ant(p: dict) -> Mesh:
    return _on_ground(ant_mesh(p))


def _build_car(p: dict) -> Mesh:
    _positive(p, "length", "width", "height")
    length, width, height = p["length"], p["width"], p["height"]
    n = (p["divisions"],) * 3
    wheel = min(0.09 * length, 0.3 * height)
    half = 0.5 * width
    body_top = 0.55 * height  # the cabin starts below it, so the two boxes overlap
    parts = [
        _grid_box((0.0, 0.6 * wheel, -half), (length, body_top, half), n),
        _grid_box((0.25 * length, 0.5 * height, -0.9 * half),
                  (0.75 * length, height, 0.9 * half), n),
    ]
    if p["wheels"]:
        tread = 0.12 * width
        for x in (0.2 * length, 0.8 * length):
            for side in (-1.0, 1.0):
                outer, inner = (x, wheel, side * half), (x, wheel, side * (half - tread))
                parts.append(ops.with_material(_frustum(inner, outer, wheel, wheel, 12, True),
                                               CAR_TYRES))
    return _on_ground(ops.drop_degenerate(ops.concat(parts)))


# ---- the registry ----------------------------------------------------------------------------

_SEGMENTS = Param("int", 48, 3, 1024, "points around each ring")


def _spec(name: str, build, doc: str, model: bool = False, creases: bool = False,
          **params: Param) -> ShapeSpec:
    return ShapeSpec(name, dict(params), build, doc, model, creases)


SHAPES: dict[str, ShapeSpec] = {
    spec.name: spec
    for spec in (
        _spec("plane", _build_plane, "a finite square floor facing +y, centred on the y axis",
              size=Param("float", 20.0, 0, doc="side length"),
              y=Param("float", 0.0, doc="height"),
              divisions=Param("int", 8, 1, 4096, "grid cells per side")),
        _spec("box", _build_box, "an axis-aligned box between two corners",
              corner1=Param("vec3", (-1.0, 0.0, -1.0), doc="one corner"),
              corner2=Param("vec3", (1.0, 1.0, 1.0), doc="the opposite corner")),
        _spec("sphere", _build_sphere, "a UV sphere",
              center=Param("vec3", (0.0, 1.0, 0.0), doc="centre"),
              radius=Param("float", 1.0, 0, doc="radius"),
              segments=_SEGMENTS),
        _spec("cylinder", _build_cylinder, "a cylinder between two points",
              base=Param("vec3", (0.0, 0.0, 0.0), doc="centre of the first end"),
              cap=Param("vec3", (0.0, 1.0, 0.0), doc="centre of the second end"),
              radius=Param("float", 0.5, 0, doc="radius"),
              segments=_SEGMENTS,
              capped=Param("bool", True, doc="close the ends with flat discs")),
        _spec("cone", _build_cone, "a cone or frustum between two points",
              base=Param("vec3", (0.0, 0.0, 0.0), doc="centre of the base"),
              base_radius=Param("float", 1.0, 0, doc="radius at the base"),
              cap=Param("vec3", (0.0, 1.0, 0.0), doc="centre of the top"),
              cap_radius=Param("float", 0.0, 0, doc="radius at the top (0: a point)"),
              segments=_SEGMENTS),
        _spec("torus", _build_torus, "a torus in the xz plane centred at the origin",
              major=Param("float", 1.0, 0, doc="radius of the centre circle"),
              minor=Param("float", 0.25, 0, doc="radius of the tube"),
              segments=_SEGMENTS,
              sides=Param("int", 24, 3, 1024, "points around the tube")),
        _spec("stairs", _build_stairs, "a solid staircase rising along +x, centred in z",
              steps=Param("int", 5, 1, 10000, "number of steps"),
              width=Param("float", 2.0, 0, doc="extent along z"),
              depth=Param("float", 0.5, 0, doc="tread depth along x"),
              rise=Param("float", 0.25, 0, doc="height of each step")),
        _spec("dodecahedron", _build_dodecahedron, "a regular dodecahedron",
              center=Param("vec3", (0.0, 1.0, 0.0), doc="centre"),
              radius=Param("float", 1.0, 0, doc="circumradius")),
        _spec("jar", _build_jar, "a surface of revolution about the y axis", creases=True,
              profile=Param("vec2s", doc="points <radius, height>, at least 2"),
              segments=_SEGMENTS,
              closed=Param("bool", True, doc="close ends off the axis with flat discs")),
        _spec("heightfield", _build_heightfield, "a terrain over the xz plane, centred",
              size=Param("vec2", (10.0, 10.0), doc="extent <x, z>"),
              resolution=Param("int", 64, 1, 4096, "grid cells per side"),
              amplitude=Param("float", 1.0, doc="height scale (noise peak, or factor on heights)"),
              seed=Param("int", 1, 0, doc="noise seed"),
              octaves=Param("int", 4, 1, 12, "noise octaves"),
              heights=Param("vecs", None, doc="rows of heights (row 0 at -z, column 0 at -x)")),
        _spec("teapot", _build_teapot, "the Utah teapot standing on y = 0", creases=True,
              size=Param("float", 1.0, 0, doc="height"),
              subdivisions=Param("int", 12, 1, 256, "grid cells per patch side")),
        _spec("snake", _build_snake, "a tapered tube with a head at +x", model=True,
              length=Param("float", 4.0, 0, doc="length along x"),
              radius=Param("float", 0.15, 0, doc="body radius"),
              rings=Param("int", 96, 8, 100000, "rings along the body"),
              segments=Param("int", 16, 3, 1024, "points around each ring"),
              head=Param("float", 1.4, 0, doc="head radius as a multiple of the body's"),
              tail=Param("float", 0.25, 0, 0.9, "fraction of the length that tapers")),
        _spec("rug", _build_rug, "a thin gridded slab", model=True,
              length=Param("float", 2.0, 0, doc="extent along x"),
              width=Param("float", 1.0, 0, doc="extent along z"),
              thickness=Param("float", 0.02, 0, doc="extent along y"),
              divisions=Param("int", 32, 1, 4096, "grid cells along x")),
        _spec("ant", _build_ant, "an ant of ellipsoids and cylinder legs", model=True,
              length=Param("float", 1.0, 0, doc="length along x")),
        _spec("car", _build_car, "a coarse car of boxes and wheels, for adaptive refinement",
              model=True,
              length=Param("float", 4.0, 0, doc="extent along x"),
              width=Param("float", 1.8, 0, doc="extent along z"),
              height=Param("float", 1.4, 0, doc="extent along y"),
              wheels=Param("bool", True, doc="add four wheels"),
              divisions=Param("int", 1, 1, 64, "grid cells per box edge (1: 12 triangles)")),
    )
}
