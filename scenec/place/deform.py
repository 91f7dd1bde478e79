"""Map a model through the FFD (§3.1): its box to [u0, u1] x [0, 1] x [0, 1], then through F.

Model frame: length along +x, across z, up y. x -> u in [u0, u1], z -> v, y -> w (bottom at
w = 0, on the contact surface). `flip_v` maps z to 1 - v when the strip's v runs the other way,
so the model is never mirrored. Normals go through the inverse transpose of the whole map's
Jacobian, d(world)/d(model) = J_F(uvw) A, n' ∝ (J_F A)^-T n, so smooth shading stays right.
"""

from __future__ import annotations

import numpy as np

from ..geometry.mesh import Mesh
from ..geometry.ops import normalize
from ..spline.trivariate import Trivariate, det3

#: Vertices per block of deform_with_jacobians' products.
_BLOCK = 1 << 16
#: Vertices per block of deform_measured's evaluations (each a parallel kernel call: 9 MB of J).
_EVAL_BLOCK = 1 << 17


def model_to_uvw(mesh: Mesh, span: tuple[float, float], flip_v: bool,
                 box: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """uvw (n, 3) of every vertex and A (3, 3) = d(uvw)/d(x, y, z); `box` (lo, hi) is what is
    mapped onto [u0, u1] x [0, 1] x [0, 1] (default the mesh's bounds; a posed model's is its
    gait's, the same in every pose)."""
    low, high = mesh.bounds if box is None else box
    extent = np.where(high - low > 1e-12, high - low, 1.0)
    u0, u1 = span
    scale = np.array([(u1 - u0) / extent[0], 1.0 / extent[1], 1.0 / extent[2]])
    rel = (mesh.vertices - low) * scale
    v = 1.0 - rel[:, 2] if flip_v else rel[:, 2]
    uvw = np.stack([u0 + rel[:, 0], v, rel[:, 1]], axis=1)
    A = np.zeros((3, 3))
    A[0, 0] = scale[0]
    A[1, 2] = -scale[2] if flip_v else scale[2]
    A[2, 1] = scale[1]
    return np.clip(uvw, 0.0, 1.0), A


def normals_through(total: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit n' (n, 3) ∝ T^-T n, det T (n,)) for T = total (n, 3, 3) and normals (n, 3).

    Closed form, batched, no inverse: with T's columns t0, t1, t2, det(T) T^-T has columns
    t1 x t2, t2 x t0, t0 x t1 (the cofactor matrix), so T^-T n = (n0 t1 x t2 + n1 t2 x t0 +
    n2 t0 x t1) / det T. Where |det T| <= 1e-300 the normal falls back to normalize's default.
    """
    t0, t1, t2 = total[:, :, 0], total[:, :, 1], total[:, :, 2]
    c0 = np.cross(t1, t2)
    det = np.einsum("ij,ij->i", t0, c0)
    out = c0 * normals[:, 0:1]
    out += np.cross(t2, t0) * normals[:, 1:2]
    out += np.cross(t0, t1) * normals[:, 2:3]
    out *= np.where(np.abs(det) > 1e-300, np.sign(det), 0.0)[:, None]
    return normalize(out), det


def deform(volume: Trivariate, mesh: Mesh, uvw: np.ndarray, A: np.ndarray) -> Mesh:
    """The model's vertices through F, with normals through (J A)^-T (normals_through)."""
    return deform_with_jacobian(volume, mesh, uvw, A)[0]


def deform_with_jacobian(volume: Trivariate, mesh: Mesh, uvw: np.ndarray,
                         A: np.ndarray) -> tuple[Mesh, np.ndarray]:
    """deform's mesh and the whole map's Jacobian J A (n, 3, 3) = d(world)/d(model) at every
    vertex, from the one evaluation (the checks read it again: a second pass at 1M vertices)."""
    return deform_with_jacobians(volume, mesh, uvw, A)[:2]


def deform_with_jacobians(volume: Trivariate, mesh: Mesh, uvw: np.ndarray,
                          A: np.ndarray) -> tuple[Mesh, np.ndarray, np.ndarray]:
    """deform_with_jacobian's (mesh, J A) and det J_F (n,) at the vertices, from the same
    evaluation (the fold check counts the vertices where it has the wrong sign; the numbers
    Trivariate.det_jacobian gives, without evaluating J again). J A and the normals are made
    _BLOCK vertices at a time, J A over J itself (each row's numbers are its own, so the same
    as one pass; 2M vertices: ~500 MB of (n, 3, 3) and (n, 3) temporaries less)."""
    points, total = volume.evaluate_with_jacobian(uvw)
    det_f = det3(total)
    normals, det = np.empty_like(points), np.empty(len(points))
    for start in range(0, len(points), _BLOCK):  # J A: d(world)/d(model), over J in place
        block = slice(start, start + _BLOCK)
        total[block] = total[block] @ A
        normals[block], det[block] = normals_through(total[block], mesh.normals[block])
    faces = mesh.faces if np.median(det) > 0 else mesh.faces[:, ::-1]
    # faces keep their order: parts too
    return mesh.with_geometry(points, faces, normals), total, det_f


def deform_measured(volume: Trivariate, mesh: Mesh, uvw: np.ndarray, A: np.ndarray,
                    measure) -> tuple[Mesh, np.ndarray, np.ndarray]:
    """deform_with_jacobians' mesh and det J_F (n,), and measure(J A) (n,) in place of J A:
    F and J are evaluated _EVAL_BLOCK vertices at a time, so J (n, 3, 3) is never whole (1M
    vertices: 72 MB of J and J A less at the deformation's and the checks' peaks). Each
    point's F and J are its own whatever its block (the FFD kernel), so the numbers are
    deform_with_jacobians' bit for bit. measure: (k, 3, 3) -> (k,) float, per vertex."""
    n = len(uvw)
    points, normals = np.empty((n, 3)), np.empty((n, 3))
    det_f, det, measured = np.empty(n), np.empty(n), np.empty(n)
    for start in range(0, n, _EVAL_BLOCK):
        block = slice(start, start + _EVAL_BLOCK)
        points[block], jac = volume.evaluate_with_jacobian(uvw[block])
        det_f[block] = det3(jac)
        jac = jac @ A
        normals[block], det[block] = normals_through(jac, mesh.normals[block])
        measured[block] = measure(jac)
    faces = mesh.faces if np.median(det) > 0 else mesh.faces[:, ::-1]
    return mesh.with_geometry(points, faces, normals), measured, det_f

