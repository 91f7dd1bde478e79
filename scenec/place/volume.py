"""The deformation volume F(u, v, w) over the contact surface S (§3.1, Equations 5 and 6).

Both volumes keep S's control net as the layer k = 0 (open end conditions, so F(u, v, 0) = S)
and raise layer k by the Greville abscissa w_k of the w knots times the height h, so that F is
exactly linear in w: with the default NW = 2 and degree 1 in w, w = 1 is the top of the volume.

  F1, `extrude` (Eq. 5): P_ijk = P_ij0 + w_k h V_ij. For a perspective camera V_ij is the unit
      vector from P_ij0 back to the eye, i.e. along the camera ray through that control point;
      for an orthographic camera it is the reversed view direction. Seen from the camera the
      volume then covers exactly the strip, whatever its height.
  F2, `offset` (Eq. 6): P_ijk = P_ij0 + w_k h n_ij, n_ij the unit normal of S at the nodal
      (Greville) parameters of P_ij0, turned to face the camera. The model stands up from the
      terrain, as a physical object would.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..spline.knots import clamped_uniform_knots, greville
from ..spline.surface import surface_normals
from ..spline.trivariate import Trivariate


def lift_directions(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
                    camera: Camera, kind: str) -> np.ndarray:
    """(nu, nv, 3) unit V_ij per control point: toward the eye (F1) or the normal (F2)."""
    toward_eye = camera.toward_eye(ctrl)
    if kind == "extrude":
        return toward_eye
    gu, gv = np.meshgrid(greville(knots_u, pu), greville(knots_v, pv), indexing="ij")
    normals = surface_normals(ctrl, knots_u, knots_v, pu, pv, gu.ravel(), gv.ravel())
    normals = normals.reshape(ctrl.shape)
    flip = np.einsum("ijk,ijk->ij", normals, toward_eye) < 0
    normals[flip] *= -1
    degenerate = np.linalg.norm(normals, axis=-1) == 0
    normals[degenerate] = toward_eye[degenerate]
    return normals


def build_volume(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, degree: int,
                 camera: Camera, height: float, kind: str, nw: int = 2) -> Trivariate:
    """ctrl (nu, nv, 3) float: the contact surface's control net. Returns F as a Trivariate."""
    nu, nv, _ = ctrl.shape
    pu, pv = min(degree, nu - 1), min(degree, nv - 1)
    pw = min(degree, nw - 1)
    knots_w = clamped_uniform_knots(nw, pw)
    w = greville(knots_w, pw)
    lift = lift_directions(ctrl, knots_u, knots_v, pu, pv, camera, kind)
    lattice = ctrl[:, :, None, :] + (w[None, None, :, None] * height) * lift[:, :, None, :]
    return Trivariate(lattice, (knots_u, knots_v, knots_w), (pu, pv, pw))
