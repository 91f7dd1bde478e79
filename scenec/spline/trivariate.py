"""The trivariate B-spline FFD F(u, v, w) of the paper's Equation (3), with its Jacobian.

Lattice layout, defined here once for all of scenec:

    lattice : (nu, nv, nw, 3) float64, world-space control points P_ijk
    index   : lattice[i, j, k]  <->  N_{i,pu}(u) N_{j,pv}(v) N_{k,pw}(w)

            w (k, up: height above the contact surface)
            ^
            |   v (j, across the path: the strip from C-(u) to C+(u))
            |  /
            | /
            |/_______> u (i, along the sketched path C(u))
       [0, 0, 0]

    F(u, v, w) = sum_ijk N_{i,pu}(u) N_{j,pv}(v) N_{k,pw}(w) lattice[i, j, k],  (u, v, w) in [0,1]^3

The knots are clamped (the paper's open end condition), so the faces of the lattice are
interpolated: F(u, v, 0) is the contact surface S(u, v) spanned by lattice[:, :, 0].

Parameters outside [0, 1]^3 raise ValueError; values within DOMAIN_TOL of the cube (rounding
from the caller's arithmetic) are clamped onto it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels
from .basis import DOMAIN_TOL
from .knots import clamped_uniform_knots, greville, validate_knots

__all__ = ["Trivariate"]


def _check_uvw(uvw) -> np.ndarray:
    """(n, 3) float64 C-contiguous parameters, clamped onto [0, 1]^3 within DOMAIN_TOL."""
    uvw = np.asarray(uvw, dtype=np.float64)
    if uvw.ndim != 2 or uvw.shape[1] != 3:
        raise ValueError(f"uvw must have shape (n, 3), got {uvw.shape}")
    inside = (uvw >= -DOMAIN_TOL) & (uvw <= 1.0 + DOMAIN_TOL)
    if not np.all(inside):
        row = int(np.argmin(inside.all(axis=1)))
        raise ValueError(f"parameter uvw[{row}] = {uvw[row].tolist()} outside [0, 1]^3")
    return np.ascontiguousarray(np.clip(uvw, 0.0, 1.0))


@dataclass(frozen=True, eq=False)
class Trivariate:
    """A clamped trivariate B-spline F: [0,1]^3 -> R^3 (paper Eq. (3)); layout in the module doc.

    lattice: (nu, nv, nw, 3) float64; knots: (knots_u, knots_v, knots_w), each clamped on [0, 1];
    degrees: (pu, pv, pw), the paper's order o = degree + 1. Arrays are copied and made read-only.
    """

    lattice: np.ndarray
    knots: tuple
    degrees: tuple

    def __post_init__(self):
        lattice = np.array(self.lattice, dtype=np.float64, order="C")
        if lattice.ndim != 4 or lattice.shape[3] != 3:
            raise ValueError(f"lattice must have shape (nu, nv, nw, 3), got {lattice.shape}")
        if not np.all(np.isfinite(lattice)):
            raise ValueError("lattice control points must be finite")
        if len(self.knots) != 3 or len(self.degrees) != 3:
            raise ValueError("knots and degrees need one entry per axis (u, v, w)")
        degrees = tuple(int(p) for p in self.degrees)
        knots = []
        for axis, (t, p, n) in enumerate(zip(self.knots, degrees, lattice.shape[:3],
                                             strict=True)):
            t = np.array(validate_knots(t, p, n), order="C")
            if t[0] != 0.0 or t[-1] != 1.0:
                raise ValueError(f"knots of axis {'uvw'[axis]} must span [0, 1], "
                                 f"got [{t[0]}, {t[-1]}]")
            t.flags.writeable = False
            knots.append(t)
        lattice.flags.writeable = False
        object.__setattr__(self, "lattice", lattice)
        object.__setattr__(self, "knots", tuple(knots))
        object.__setattr__(self, "degrees", degrees)

    @classmethod
    def identity(cls, shape, degrees, box=None) -> Trivariate:
        """Uniform clamped lattice with control points at the Greville abscissae.

        F is then the identity on [0,1]^3 (linear precision), or with box (2, 3) = (low, high)
        the affine map u -> low + u * (high - low). shape: (nu, nv, nw); degrees: (pu, pv, pw).
        """
        knots = tuple(clamped_uniform_knots(n, p) for n, p in zip(shape, degrees, strict=True))
        g = [greville(t, p) for t, p in zip(knots, degrees, strict=True)]
        lattice = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1)
        if box is not None:
            box = np.asarray(box, dtype=np.float64)
            if box.shape != (2, 3):
                raise ValueError(f"box must have shape (2, 3), got {box.shape}")
            lattice = box[0] + lattice * (box[1] - box[0])
        return cls(lattice, knots, tuple(degrees))

    @property
    def shape(self) -> tuple:
        """(nu, nv, nw): control points per axis."""
        return self.lattice.shape[:3]

    def _run(self, uvw, with_jac: bool):
        uvw = _check_uvw(uvw)
        n = uvw.shape[0]
        out = np.empty((n, 3))
        jac = np.empty((n if with_jac else 0, 3, 3))
        tu, tv, tw = self.knots
        pu, pv, pw = self.degrees
        _kernels.trivariate_eval(self.lattice, tu, tv, tw, pu, pv, pw, uvw, out, jac,
                                 with_jac)
        return out, jac

    def evaluate(self, uvw) -> np.ndarray:
        """F(u, v, w) for uvw (n, 3) float in [0,1]^3. Returns (n, 3) float64."""
        return self._run(uvw, False)[0]

    def evaluate_with_jacobian(self, uvw) -> tuple[np.ndarray, np.ndarray]:
        """(F (n, 3), J (n, 3, 3)) in one pass; J[:, :, 0] = dF/du, [..., 1] dF/dv, [..., 2] dF/dw."""
        return self._run(uvw, True)

    def jacobian(self, uvw) -> np.ndarray:
        """J (n, 3, 3) with columns J[:, :, 0] = dF/du, J[:, :, 1] = dF/dv, J[:, :, 2] = dF/dw."""
        return self._run(uvw, True)[1]

    def det_jacobian(self, uvw) -> np.ndarray:
        """det J per point, (n,) float64: the FFD folds over where it changes sign."""
        J = self.jacobian(uvw)
        return (J[:, 0, 0] * (J[:, 1, 1] * J[:, 2, 2] - J[:, 1, 2] * J[:, 2, 1])
                - J[:, 0, 1] * (J[:, 1, 0] * J[:, 2, 2] - J[:, 1, 2] * J[:, 2, 0])
                + J[:, 0, 2] * (J[:, 1, 0] * J[:, 2, 1] - J[:, 1, 1] * J[:, 2, 0]))
