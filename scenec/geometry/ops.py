"""Array kernels that build and repair triangle meshes: normals, welding, facets, ring strips.

Every function takes and returns plain arrays or `Mesh` values; nothing here does I/O. Winding is
counter-clockwise seen from outside in a right-handed frame: the outward normal of face (a, b, c)
is (b - a) x (c - a).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenec.geometry.mesh import Mesh
from scenec.jit import njit

__all__ = [
    "compact",
    "close_groups",
    "close_pairs",
    "components",
    "concat",
    "corner_angles",
    "crease_normals",
    "drop_degenerate",
    "face_cross",
    "face_normals",
    "facet_mesh",
    "flat_mesh",
    "grid_faces",
    "normalize",
    "ring_strip",
    "smooth_normals",
    "weld",
    "with_material",
]


def normalize(vectors: np.ndarray, fallback: Sequence[float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Unit vectors along (..., 3) float `vectors`; zero-length rows become `fallback`."""
    vectors = np.asarray(vectors, dtype=np.float64)
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    ok = length > 1e-300
    unit = np.divide(vectors, length, out=np.zeros_like(vectors), where=ok)
    return np.where(ok, unit, np.asarray(fallback, dtype=np.float64))


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float: (b - a) x (c - a) per face; its length is twice the face's area."""
    tri = vertices[faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float unit outward face normals (zero-area faces get +y)."""
    return normalize(face_cross(vertices, faces))


def smooth_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3) float area-weighted vertex normals over the faces that index each vertex.

    Only shared indices are averaged: weld first for smoothing across duplicated positions.
    Unreferenced vertices get +y.
    """
    cross = face_cross(vertices, faces)
    corner_vertex = faces.reshape(-1)
    corner_cross = np.repeat(cross, 3, axis=0)
    summed = np.stack(
        [np.bincount(corner_vertex, corner_cross[:, k], minlength=len(vertices)) for k in range(3)],
        axis=1,
    )
    return normalize(summed)


def concat(meshes: Sequence[Mesh]) -> Mesh:
    """One mesh holding all of `meshes` (indices offset; nothing merged). Materials are
    listed in order, the same material (equal values) once."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    parts = None
    materials: list = []
    if any(m.parts is not None for m in meshes):
        chunks = []
        for m in meshes:
            index = []
            for material in m.materials:
                if material not in materials:
                    materials.append(material)
                index.append(materials.index(material))
            lookup = np.array(index + [-1], dtype=np.int64)  # part -1 stays -1
            chunks.append(lookup[m.face_parts()])
        parts = np.concatenate(chunks)
    return Mesh(
        vertices=np.concatenate([m.vertices for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
        normals=np.concatenate([m.normals for m in meshes]),
        parts=parts, materials=tuple(materials),
    )


def with_material(mesh: Mesh, material) -> Mesh:
    """`mesh` with every face in `material` (a geometry.mesh.Material)."""
    return Mesh(mesh.vertices, mesh.faces, mesh.normals, np.zeros(len(mesh.faces), np.int64),
                (material,))


def compact(mesh: Mesh) -> Mesh:
    """`mesh` without the vertices no face references (order of the rest kept)."""
    used = np.zeros(len(mesh.vertices), dtype=bool)
    used[mesh.faces.reshape(-1)] = True
    if used.all():
        return mesh
    new_index = np.cumsum(used) - 1
    return mesh.with_geometry(mesh.vertices[used], new_index[mesh.faces], mesh.normals[used])


def drop_degenerate(mesh: Mesh, eps: float = 1e-12) -> Mesh:
    """`mesh` without zero-area faces, then without unreferenced vertices.

    A face is degenerate when it repeats a vertex index or its area is at most
    `eps` times the squared diagonal of the mesh's bounding box.
    """
    faces = mesh.faces
    if len(faces) == 0:
        return mesh
    repeated = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    )
    used = mesh.vertices[np.unique(faces)]
    diagonal2 = float(np.sum((used.max(axis=0) - used.min(axis=0)) ** 2))
    area = 0.5 * np.linalg.norm(face_cross(mesh.vertices, faces), axis=1)
    keep = ~repeated & (area > eps * diagonal2)
    return compact(mesh.with_geometry(mesh.vertices, faces[keep], mesh.normals, np.flatnonzero(keep)))


@njit(cache=True, inline="always")
def _key_less(keys, i, kx, ky, kz):
    """keys[i] < (kx, ky, kz), lexicographically."""
    if keys[i, 0] != kx:
        return keys[i, 0] < kx
    if keys[i, 1] != ky:
        return keys[i, 1] < ky
    return keys[i, 2] < kz


@njit(cache=True)
def _weld_roots(vertices, order, keys, cell, tol):
    """Union-find over the pairs of points within tol (the root of a group is its smallest
    index). order: the points sorted by their grid cell keys (k, 3) of side `cell` >> tol, so
    a pair lies in one cell or in two neighbouring ones, and only points within tol of a cell
    face look into the cell across it (a few in a thousand)."""
    n = order.size
    parent = np.arange(vertices.shape[0])
    tol2 = tol * tol

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def join(i, j):
        a, b = find(i), find(j)
        if a != b:
            parent[max(a, b)] = min(a, b)

    def close(i, j):
        d = 0.0
        for k in range(3):
            d += (vertices[i, k] - vertices[j, k]) ** 2
        return d <= tol2

    start = 0
    while start < n:  # runs of one cell: every pair inside
        stop = start + 1
        while stop < n and keys[stop, 0] == keys[start, 0] and keys[stop, 1] == keys[start, 1] \
                and keys[stop, 2] == keys[start, 2]:
            stop += 1
        for a in range(start, stop):
            for b in range(a + 1, stop):
                if close(order[a], order[b]):
                    join(order[a], order[b])
        start = stop
    for a in range(n):
        i = order[a]
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        near = False
        for k in range(3):
            frac = vertices[i, k] / cell - np.floor(vertices[i, k] / cell)
            lo[k] = -1 if frac * cell <= 2.0 * tol else 0
            hi[k] = 1 if (1.0 - frac) * cell <= 2.0 * tol else 0
            near = near or lo[k] < 0 or hi[k] > 0
        if not near:
            continue
        for dx in range(lo[0], hi[0] + 1):
            for dy in range(lo[1], hi[1] + 1):
                for dz in range(lo[2], hi[2] + 1):
                    if dx == 0 and dy == 0 and dz == 0:
                        continue
                    kx, ky, kz = keys[a, 0] + dx, keys[a, 1] + dy, keys[a, 2] + dz
                    left, right = 0, n  # first sorted key >= (kx, ky, kz)
                    while left < right:
                        mid = (left + right) // 2
                        if _key_less(keys, mid, kx, ky, kz):
                            left = mid + 1
                        else:
                            right = mid
                    b = left
                    while b < n and keys[b, 0] == kx and keys[b, 1] == ky and keys[b, 2] == kz:
                        if close(i, order[b]):
                            join(i, order[b])
                        b += 1
    for i in range(vertices.shape[0]):
        parent[i] = find(i)
    return parent


@njit(cache=True)
def _number_groups(roots):
    """(index (n,), first (k,)): groups numbered by their first member, in order."""
    n = roots.size
    k = 0
    for i in range(n):
        if roots[i] == i:
            k += 1
    number = np.full(n, -1, np.int32)  # group numbers < n < 2**31; first exactly k long
    first = np.empty(k, np.int64)
    k = 0
    for i in range(n):
        if roots[i] == i:
            number[i] = k
            first[k] = i
            k += 1
    index = np.empty(n, np.int64)
    for i in range(n):
        index[i] = number[roots[i]]
    return index, first


def column_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min (k,), max (k,)) of the columns of (n, k) a, n > 0: a.min(axis=0) and a.max(axis=0)
    by one 1D reduction per column (numpy's reduction down the rows of an (n, 3) array, one
    3-long inner loop per row, took 0.5 s for np.ptp at 2M rows); min and max are exact, so the
    same numbers, bar the sign of a zero that ties with a zero of the other sign."""
    columns = range(a.shape[1])
    return (np.array([a[:, k].min() for k in columns]), np.array([a[:, k].max() for k in columns]))


def _cell_order(keys: np.ndarray) -> np.ndarray:
    """np.lexsort of (n, 3) int64 cell keys by (x, y, z), the same permutation: one stable
    argsort of the keys packed into one int64 when their ranges allow (lexsort took 1-5 s at
    2M points), lexsort itself otherwise."""
    low, high = column_bounds(keys)
    span = [int(x) + 1 for x in high - low]
    if span[0] * span[1] * span[2] >= 2**62:
        return np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))
    packed = ((keys[:, 0] - low[0]) * span[1] + (keys[:, 1] - low[1])) * span[2] + (keys[:, 2] - low[2])
    return np.argsort(packed, kind="stable")


def close_groups(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """weld without normals: (index (n,), first (k,)) of the groups of (n, 3) float vertices
    joined (transitively) by pairs at most tol apart. A hash grid and a union-find, compiled:
    linear in n (cKDTree's pairs and a sparse graph took 1 s at 500k vertices)."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    n = len(vertices)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    low, high = column_bounds(vertices)  # a zero's sign cannot change the cell below
    extent = float((high - low).max()) + float(np.abs(np.concatenate([low, high])).max())
    cell = max(1024.0 * tol, extent * 2.0**-40, 1e-300)
    keys = np.floor(vertices / cell).astype(np.int64)
    order = _cell_order(keys)
    roots = _weld_roots(vertices, order, np.ascontiguousarray(keys[order]), cell, float(tol))
    return _number_groups(roots)


def weld(vertices: np.ndarray, tol: float, normals: np.ndarray | None = None,
         min_cos: float = -1.0) -> tuple[np.ndarray, np.ndarray]:
    """Merge (n, 3) float `vertices` closer than `tol` (transitively); with (n, 3) unit
    `normals`, only pairs whose normals' dot product is at least `min_cos` (a crease keeps its
    two sides apart; a zero normal, a vertex without one, joins any neighbour).

    Returns (index, first): (n,) int64 new index of every old vertex, and (k,) int64 the old
    index of each group's first member (its representative), in order of first appearance.
    """
    if normals is None:
        return close_groups(vertices, tol)
    pairs = close_pairs(vertices, tol)
    if len(pairs):
        a, b = normals[pairs[:, 0]], normals[pairs[:, 1]]
        free = ~(a.any(axis=1) & b.any(axis=1))
        pairs = pairs[free | (np.einsum("ij,ij->i", a, b) >= min_cos)]
    label = components(len(vertices), pairs)
    # Relabel so groups are numbered by their first member: stable and deterministic.
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inverse].astype(np.int64), first[order].astype(np.int64)


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The aranges starts[i] .. starts[i] + counts[i] - 1, concatenated (int64)."""
    before = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + (np.arange(int(counts.sum()), dtype=np.int64) - before)


#: The 13 of the 26 neighbouring grid cells that come after a cell: each pair of cells once.
_FORWARD = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
            if (i, j, k) > (0, 0, 0)]


def close_pairs(vertices: np.ndarray, tol: float) -> np.ndarray:
    """(p, 2) int64 pairs i < j of (n, 3) float vertices at most tol apart (cKDTree's
    query_pairs, in numpy: small meshes need no scipy.spatial, ~0.1-0.2 s to import). A hash
    grid of cells wider than 2 tol, so a pair lies in one cell or in two neighbouring ones;
    every pair of points in such cells is measured, so clusters stay small or this is slow."""
    vertices = np.asarray(vertices, dtype=np.float64)
    if len(vertices) < 2:
        return np.zeros((0, 2), np.int64)
    low = vertices.min(axis=0)
    cell = max(2.0 * tol, float(np.ptp(vertices, axis=0).max()) * 2.0**-20, 1e-300)
    keys = np.floor((vertices - low) / cell).astype(np.int64) + 1  # 1 .. 2^20 + 1: 21 bits
    packed = (keys[:, 0] << 42) | (keys[:, 1] << 21) | keys[:, 2]
    order = np.argsort(packed, kind="stable")
    cells, start, count = np.unique(packed[order], return_index=True, return_counts=True)
    # pairs inside one cell: each point with the ones after it
    at = np.arange(len(order), dtype=np.int64)
    after = np.repeat(start + count, count) - 1 - at
    first, second = [np.repeat(at, after)], [_ranges(at + 1, after)]
    for di, dj, dk in _FORWARD:  # pairs across neighbouring cells
        target = cells + ((di << 42) + (dj << 21) + dk)
        j = np.minimum(np.searchsorted(cells, target), len(cells) - 1)
        a = np.flatnonzero(cells[j] == target)
        if not len(a):
            continue
        b = j[a]
        points_a = _ranges(start[a], count[a])
        times = np.repeat(count[b], count[a])
        first.append(np.repeat(points_a, times))
        second.append(_ranges(np.repeat(start[b], count[a]), times))
    i, j = order[np.concatenate(first)], order[np.concatenate(second)]
    near = np.einsum("ij,ij->i", vertices[i] - vertices[j], vertices[i] - vertices[j]) <= tol * tol
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)[near]


def components(n: int, pairs: np.ndarray) -> np.ndarray:
    """(n,) int64 a label per vertex, equal within each connected component of the graph with
    edges `pairs` (p, 2): the least index met, by label propagation with pointer jumping."""
    label = np.arange(n, dtype=np.int64)
    if not len(pairs):
        return label
    a, b = pairs[:, 0], pairs[:, 1]
    while True:
        least = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, least)
        np.minimum.at(new, b, least)
        while True:  # every label points at a smaller index of its component: follow to the root
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            return label
        label = new


def facet_mesh(vertices: np.ndarray, faces: np.ndarray, facet: np.ndarray) -> Mesh:
    """A flat-shaded mesh: every facet gets its own copy of its vertices and one normal.

    vertices: (n, 3) float; faces: (m, 3) int; facet: (m,) int, the planar facet each face
    belongs to (e.g. the two triangles of a box side share one id). The facet normal is the
    area-weighted mean of its faces' normals.
    """
    facet = np.asarray(facet, dtype=np.int64)
    pairs = np.stack([np.repeat(facet, 3), faces.reshape(-1)], axis=1)
    unique_pairs, inverse = np.unique(pairs, axis=0, return_inverse=True)
    cross = face_cross(vertices, faces)
    n_facets = int(facet.max()) + 1
    facet_cross = np.stack(
        [np.bincount(facet, cross[:, k], minlength=n_facets) for k in range(3)], axis=1
    )
    return Mesh(
        vertices=vertices[unique_pairs[:, 1]],
        faces=inverse.reshape(-1, 3),
        normals=normalize(facet_cross)[unique_pairs[:, 0]],
    )


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """(2 (rows - 1)(cols - 1), 3) int64 triangles of a rows x cols vertex grid, row-major.

    Vertex [i, j] has index i * cols + j. Each cell becomes (p00, p10, p11) and (p00, p11, p01),
    so a face's normal is t_i x t_j (t_i along the row index i, t_j along the column index j).
    """
    index = np.arange(rows * cols, dtype=np.int64).reshape(rows, cols)
    p00, p10 = index[:-1, :-1], index[1:, :-1]
    p01, p11 = index[:-1, 1:], index[1:, 1:]
    first = np.stack([p00, p10, p11], axis=-1).reshape(-1, 3)
    second = np.stack([p00, p11, p01], axis=-1).reshape(-1, 3)
    return np.concatenate([first, second])


def ring_strip(
    positions: np.ndarray,
    normals: np.ndarray,
    collapsed: np.ndarray,
    wrap_rings: bool = False,
) -> Mesh:
    """Triangulate a stack of closed rings into a tube, without degenerate triangles.

    positions, normals: (k, s, 3) float, ring i point j. Seen from outside, the ring index must
    run along the surface tangent t_i and the point index along t_j with t_i x t_j outward.
    collapsed: (k,) bool, rings shrunk to one point (a pole or apex); such a ring's point j
    stands for the wedge between points j and j + 1 of its neighbour ring, so give it the
    normal at that mid-angle. Each band between two open rings becomes quads split in two;
    a band touching a collapsed ring becomes a fan. wrap_rings also joins ring k-1 to ring 0.
    """
    k, s, _ = positions.shape
    index = np.arange(k * s, dtype=np.int64).reshape(k, s)
    ring = np.arange(k if wrap_rings else k - 1)
    nxt = (ring + 1) % k
    j0 = np.arange(s)
    j1 = (j0 + 1) % s
    col = np.asarray(collapsed, dtype=bool)
    a = index[ring][:, j0]
    b = index[nxt][:, j0]
    c = index[ring][:, j1]
    d = index[nxt][:, j1]
    lower = np.where(col[ring][:, None], a, c)  # the wedge vertex when ring i is an apex
    first = np.stack([a, b, c], axis=-1)[~col[ring]]
    second = np.stack([b, d, lower], axis=-1)[~col[nxt]]
    faces = np.concatenate([first.reshape(-1, 3), second.reshape(-1, 3)])
    return compact(Mesh(positions.reshape(-1, 3), faces, normalize(normals.reshape(-1, 3))))


def flat_mesh(mesh: Mesh) -> Mesh:
    """Every face with its own three vertices and its own normal: flat shading (`smooth flat`).

    Vertex 3 i + k is corner k of face i; zero-area faces get +y (POV-Ray drops them)."""
    corners = mesh.faces.reshape(-1)
    normals = np.repeat(face_normals(mesh.vertices, mesh.faces), 3, axis=0)
    faces = np.arange(corners.size, dtype=np.int64).reshape(-1, 3)
    return mesh.with_geometry(mesh.vertices[corners], faces, normals)


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) float: the interior angle of every face at each of its corners (radians), as
    atan2(|e1 x e2|, e1 . e2) of the corner's two edges (no normalising; 0 where degenerate)."""
    tri = vertices[faces]
    e1 = tri[:, [1, 2, 0]] - tri  # corner k -> k + 1
    e2 = tri[:, [2, 0, 1]] - tri  # corner k -> k - 1
    return np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=-1), np.einsum("mkd,mkd->mk", e1, e2))


@njit(cache=True)
def _union_pairs(n, a, b):
    """(n,) the smallest member of each node's group, the nodes joined by pairs (a[i], b[i])."""
    parent = np.arange(n)
    for i in range(a.size):
        x, y = a[i], b[i]
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        while parent[y] != y:
            parent[y] = parent[parent[y]]
            y = parent[y]
        if x != y:
            parent[max(x, y)] = min(x, y)
    for i in range(n):
        parent[i] = parent[parent[i]]  # roots are smaller than their members: one pass
    return parent


@njit(cache=True, inline="always")
def _sides_and_cross(vertices, p, q, r):
    """(a0, a1, a2, b0, b1, b2, c0, c1, c2): the sides a = q - p, b = r - p of a triangle of
    vertices (n, 3) and their cross product c = a x b, in np.cross's products."""
    a0 = vertices[q, 0] - vertices[p, 0]
    a1 = vertices[q, 1] - vertices[p, 1]
    a2 = vertices[q, 2] - vertices[p, 2]
    b0 = vertices[r, 0] - vertices[p, 0]
    b1 = vertices[r, 1] - vertices[p, 1]
    b2 = vertices[r, 2] - vertices[p, 2]
    return a0, a1, a2, b0, b1, b2, a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _corner_angle_kernel(vertices, faces):
    """corner_angles(vertices, faces).reshape(-1) in one pass, the same numbers bit for bit:
    np.cross's products, the norm's sum left to right, einsum's ((0 + x0 y0) + x2 y2) + x1 y1
    (its order, and +0 for a zero-length side) and arctan2 (a test holds it to numpy's)."""
    m = faces.shape[0]
    out = np.empty(3 * m)
    for f in range(m):
        for k in range(3):
            p, q, r = faces[f, k], faces[f, (k + 1) % 3], faces[f, (k + 2) % 3]
            a0, a1, a2, b0, b1, b2, c0, c1, c2 = _sides_and_cross(vertices, p, q, r)
            out[3 * f + k] = np.arctan2(np.sqrt(c0 * c0 + c1 * c1 + c2 * c2),
                                        ((0.0 + a0 * b0) + a2 * b2) + a1 * b1)
    return out


def _blocked_corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """corner_angles(vertices, faces).reshape(-1), compiled: no (m, 3, 3) temporaries (300 MB
    at 1M triangles)."""
    return _corner_angle_kernel(np.ascontiguousarray(vertices, dtype=np.float64),
                                np.ascontiguousarray(faces, dtype=np.int64))


def crease_normals(mesh: Mesh, angle: float, weld_tol: float = 1e-9) -> Mesh:
    """Normals by crease angle (Blender's auto smooth): `mesh`'s faces shaded smoothly across
    every edge whose dihedral angle is at most `angle` degrees, and split (vertices duplicated)
    across sharper ones, at boundaries, at non-manifold edges and between faces wound
    against each other. The given normals are ignored: geometry decides.

    Positions within weld_tol x the bounding-box diagonal are one vertex first, so a file that
    repeats a corner (for UVs) is still smoothed. Around each welded vertex, the face corners
    joined through smooth edges become one output vertex whose normal is the corner-angle
    weighted mean of those faces' normals (independent of how a face is triangulated); vertices
    come out in order of first use. Compiled passes over the faces (_face_units,
    _smooth_corners, _corner_sums), the same numbers bit for bit as the numpy formulation
    _crease_normals_numpy (np.cross, the norm's sum, einsum's order, bincount's), which a test
    holds them to, with (m,) and (3m,) arrays only: 1M triangles 1.4 -> 0.5 s.
    """
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    m = len(faces)
    if m == 0:
        return mesh
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    low, high = column_bounds(vertices)
    diagonal = float(np.linalg.norm(high - low))  # np.ptp(axis=0)'s numbers
    welded, _ = weld(vertices, weld_tol * max(diagonal, 1e-300))
    area2, unit = _face_units(vertices, faces)
    ends = np.empty(faces.shape, np.int32)  # welded ids < 2**31: half the bytes, in blocks
    for start in range(0, m, 1 << 18):
        ends[start : start + (1 << 18)] = welded[faces[start : start + (1 << 18)]]
    parent = _smooth_corners(ends, int(welded.max()) + 1, area2, unit,
                             float(np.cos(np.radians(angle)) - 1e-12))
    del ends
    del area2
    vertex_of_corner, first_corner = _number_groups(parent)
    del parent
    summed = _corner_sums(vertex_of_corner, first_corner.size, unit,
                          _corner_angle_kernel(vertices, faces))
    source = faces.reshape(-1)[first_corner]  # each output vertex's first corner
    return mesh.with_geometry(vertices[source], vertex_of_corner.reshape(-1, 3), summed)


@njit(cache=True)
def _face_units(vertices, faces):
    """(area2 (m,), unit (m, 3)): |(b - a) x (c - a)| and the unit face normal (0 where the
    length is not above 1e-300), as np.cross, np.linalg.norm's sum in axis order and
    normalize's division compute them."""
    m = faces.shape[0]
    area2 = np.empty(m)
    unit = np.empty((m, 3))
    for f in range(m):
        c0, c1, c2 = _sides_and_cross(vertices, faces[f, 0], faces[f, 1], faces[f, 2])[6:]
        length = np.sqrt((c0 * c0 + c1 * c1) + c2 * c2)
        area2[f] = length
        if length > 1e-300:
            unit[f, 0], unit[f, 1], unit[f, 2] = c0 / length, c1 / length, c2 / length
        else:
            unit[f, 0], unit[f, 1], unit[f, 2] = 0.0, 0.0, 0.0
    return area2, unit


@njit(cache=True)
def _edge_buckets(ends, n):
    """(start (n + 1,), edges (3m,)): the directed edges 3f + k (corner k -> k + 1 of face f)
    grouped by their smaller welded end, each group in increasing order (a counting sort)."""
    m = ends.shape[0]
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        for k in range(3):
            start[min(ends[f, k], ends[f, (k + 1) % 3]) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    edges = np.empty(3 * m, np.int32)  # 3m < 2**31
    for e in range(3 * m):
        f, k = e // 3, e % 3
        v = min(ends[f, k], ends[f, (k + 1) % 3])
        edges[fill[v]] = e
        fill[v] += 1
    return start, edges


@njit(cache=True)
def _smooth_corners(ends, n, area2, unit, min_cos):
    """(3m,) the smallest face corner each corner is joined to through smooth edges: an edge
    of exactly two face sides (manifold), wound oppositely, between faces of nonzero area whose
    normals' dot product (einsum's order: ((0 + x0 y0) + x2 y2) + x1 y1) is at least min_cos.
    Across such an edge, corner e1 (its start on one side) meets the next corner of the other
    side, and vice versa. The groups do not depend on the order in which pairs are joined."""
    m = ends.shape[0]
    start, edges = _edge_buckets(ends, n)
    parent = np.arange(3 * m).astype(np.int32)  # corners and welded ids < 2**31
    other = np.empty(3 * m, np.int32)  # each edge's larger end
    for v in range(n):
        lo, hi = start[v], start[v + 1]
        for a in range(lo, hi):
            e = edges[a]
            other[a] = max(ends[e // 3, e % 3], ends[e // 3, (e % 3 + 1) % 3])
        _sort_by_other(edges, other, lo, hi)
        a = lo
        while a < hi:  # runs of one undirected edge; e1 < e2 (the sort is stable)
            b = a + 1
            while b < hi and other[b] == other[a]:
                b += 1
            if b - a == 2:
                _join_if_smooth(np.int64(edges[a]), np.int64(edges[a + 1]), ends, area2, unit,
                                min_cos, parent)
            a = b
    for i in range(3 * m):
        root = i
        while parent[root] != root:
            root = parent[root]
        parent[i] = root
    return parent


@njit(cache=True, inline="always")
def _sort_by_other(edges, other, lo, hi):
    """Sort edges[lo:hi] and other[lo:hi] by other, stably: insertion for the few edges of
    an ordinary vertex, a merge sort for a fan's hub."""
    if hi - lo > 32:
        order = np.argsort(other[lo:hi], kind="mergesort")
        edges[lo:hi] = edges[lo:hi][order]
        other[lo:hi] = other[lo:hi][order]
        return
    for a in range(lo + 1, hi):
        e, o = edges[a], other[a]
        b = a
        while b > lo and other[b - 1] > o:
            edges[b], other[b] = edges[b - 1], other[b - 1]
            b -= 1
        edges[b], other[b] = e, o


@njit(cache=True, inline="always")
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True, inline="always")
def _join_if_smooth(e1, e2, ends, area2, unit, min_cos, parent):
    """Join corners across the edge (e1, e2) (e1 < e2) where it is smooth (_smooth_corners)."""
    f1, k1, f2, k2 = e1 // 3, e1 % 3, e2 // 3, e2 % 3
    if ends[f1, k1] != ends[f2, (k2 + 1) % 3] or f1 == f2:  # wound alike, or one face twice
        return
    if not (area2[f1] > 0 and area2[f2] > 0):
        return
    cos = ((0.0 + unit[f1, 0] * unit[f2, 0]) + unit[f1, 2] * unit[f2, 2]) \
        + unit[f1, 1] * unit[f2, 1]
    if not cos >= min_cos:
        return
    nxt1, nxt2 = 3 * f1 + (k1 + 1) % 3, 3 * f2 + (k2 + 1) % 3
    for x, y in ((e1, nxt2), (nxt1, e2)):
        rx, ry = _find(parent, x), _find(parent, y)
        if rx != ry:
            parent[max(rx, ry)] = min(rx, ry)


@njit(cache=True)
def _corner_sums(vertex_of_corner, k, unit, weight):
    """(k, 3) unit vertex normals: the corner-angle weighted sums of the corners' face normals,
    added in corner order from 0 (as np.bincount adds), then normalised as normalize does
    (sum in axis order, division; +y for a zero sum)."""
    summed = np.zeros((k, 3))
    for c in range(vertex_of_corner.size):
        v, f = vertex_of_corner[c], c // 3
        for d in range(3):
            summed[v, d] += unit[f, d] * weight[c]
    for v in range(k):
        s0, s1, s2 = summed[v, 0], summed[v, 1], summed[v, 2]
        length = np.sqrt((s0 * s0 + s1 * s1) + s2 * s2)
        if length > 1e-300:
            summed[v, 0], summed[v, 1], summed[v, 2] = s0 / length, s1 / length, s2 / length
        else:
            summed[v, 0], summed[v, 1], summed[v, 2] = 0.0, 1.0, 0.0
    return summed


def _crease_normals_numpy(mesh: Mesh, angle: float, weld_tol: float = 1e-9) -> Mesh:
    """crease_normals in numpy (argsort of edge keys, bincount): the reference the compiled
    passes are held to."""
    faces = mesh.faces
    m = len(faces)
    if m == 0:
        return mesh
    vertices = mesh.vertices
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    welded, _ = weld(vertices, weld_tol * max(diagonal, 1e-300))
    ends = welded[faces]
    cross = face_cross(vertices, faces)
    area2 = np.linalg.norm(cross, axis=1)
    unit = normalize(cross, (0.0, 0.0, 0.0))
    del cross
    # Directed edge (f, k) runs from corner k to corner k + 1 of face f.
    start, end = ends.reshape(-1), ends[:, [1, 2, 0]].reshape(-1)
    del ends
    n = int(welded.max()) + 1
    key = np.minimum(start, end) * n + np.maximum(start, end)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    del key
    first = np.flatnonzero(np.concatenate([[True], sorted_key[1:] != sorted_key[:-1]]))
    count = np.diff(np.append(first, sorted_key.size))  # np.unique's, on keys already sorted
    del sorted_key
    pair = first[count == 2]  # manifold edges: exactly two face sides
    e1, e2 = order[pair], order[pair + 1]
    del order, first, count, pair
    f1, f2 = e1 // 3, e2 // 3
    opposite = start[e1] == end[e2]  # consistently wound neighbours
    del start, end
    cos = np.einsum("ij,ij->i", unit[f1], unit[f2])
    ok = (area2[f1] > 0) & (area2[f2] > 0)
    smooth = opposite & ok & (cos >= np.cos(np.radians(angle)) - 1e-12) & (f1 != f2)
    e1, e2 = e1[smooth], e2[smooth]
    # Corner e1 (vertex a) of one side meets corner next(e2) of the other, and vice versa.
    nxt = (e1 // 3) * 3 + (e1 % 3 + 1) % 3
    nxt2 = (e2 // 3) * 3 + (e2 % 3 + 1) % 3
    # groups of corners joined through smooth edges, numbered by their first corner
    vertex_of_corner, first_corner = _number_groups(_union_pairs(3 * m, np.concatenate([e1, nxt]),
                                                                 np.concatenate([nxt2, e2])))
    k = first_corner.size
    summed = np.empty((k, 3))
    weight = _blocked_corner_angles(vertices, faces)
    for d in range(3):  # one component at a time: (3m,) temporaries, not (3m, 3)
        contribution = np.repeat(unit[:, d], 3) * weight
        summed[:, d] = np.bincount(vertex_of_corner, contribution, minlength=k)
    source = faces.reshape(-1)[first_corner]  # each output vertex's first corner
    return mesh.with_geometry(vertices[source], vertex_of_corner.reshape(-1, 3), normalize(summed))


@njit(cache=True)
def rows_box(v):
    """[min, max] (2, k) of the rows of (n, k) float64 v, n > 0; NaN in a column with a NaN."""
    box = np.empty((2, v.shape[1]))
    box[0] = v[0]
    box[1] = v[0]
    for i in range(1, v.shape[0]):
        for k in range(v.shape[1]):
            x = v[i, k]
            if x != x:  # NaN stays (comparisons with it are false): the caller asks numpy
                box[0, k] = box[1, k] = x
            elif x < box[0, k]:
                box[0, k] = x
            if x > box[1, k]:
                box[1, k] = x
    return box
