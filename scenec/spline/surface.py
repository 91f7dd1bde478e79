"""Tensor-product B-spline surfaces S(u, v), e.g. the contact surface S(u, v) = F(u, v, 0).

Control net layout (nu, nv, d): ctrl[i, j] multiplies N_{i,pu}(u) N_{j,pv}(v). P&T A3.5 / A3.6.
"""

from __future__ import annotations

import numpy as np

from .basis import basis_ders, find_span
from .curve import _as_ctrl, _as_params
from .knots import validate_knots

__all__ = ["surface_eval", "surface_normals"]


def surface_eval(ctrl, knots_u, knots_v, degree_u: int, degree_v: int, u, v,
                 du: int = 0, dv: int = 0) -> np.ndarray:
    """Point or partial derivative d^(du+dv) S / du^du dv^dv (P&T A3.5, A3.6).

    ctrl: (nu, nv, d) float; u, v: (m,) in the knot domains. Returns (m, d) float64.
    """
    ctrl = _as_ctrl(ctrl, 2)
    nu, nv = ctrl.shape[:2]
    knots_u = validate_knots(knots_u, degree_u, nu)
    knots_v = validate_knots(knots_v, degree_v, nv)
    u, v = _as_params(u, "u"), _as_params(v, "v")
    if u.shape != v.shape:
        raise ValueError(f"u and v must have the same shape, got {u.shape} and {v.shape}")
    if du < 0 or dv < 0:
        raise ValueError(f"derivative orders must be >= 0, got du={du}, dv={dv}")
    su = find_span(knots_u, degree_u, u)
    sv = find_span(knots_v, degree_v, v)
    Nu = basis_ders(knots_u, degree_u, u, su, du)[:, du, :]
    Nv = basis_ders(knots_v, degree_v, v, sv, dv)[:, dv, :]
    iu = (su[:, None] - degree_u + np.arange(degree_u + 1))[:, :, None]
    iv = (sv[:, None] - degree_v + np.arange(degree_v + 1))[:, None, :]
    return np.einsum("ma,mb,mabd->md", Nu, Nv, ctrl[iu, iv])


def surface_normals(ctrl, knots_u, knots_v, degree_u: int, degree_v: int, u, v) -> np.ndarray:
    """Unit normals normalize(S_u x S_v) of a surface in 3-space.

    ctrl: (nu, nv, 3). Returns (m, 3) float64; where S_u x S_v vanishes (a degenerate point)
    the normal is the zero vector, so callers can mask on its norm.
    """
    ctrl = _as_ctrl(ctrl, 2)
    if ctrl.shape[2] != 3:
        raise ValueError(f"normals need 3-D control points, got shape {ctrl.shape}")
    args = (ctrl, knots_u, knots_v, degree_u, degree_v, u, v)
    n = np.cross(surface_eval(*args, du=1), surface_eval(*args, dv=1))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)
