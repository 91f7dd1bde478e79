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
from functools import lru_cache
from math import comb

import numpy as np

from ._compiled import kernels as _kernels  # numba or the ahead-of-time build, on first use
from .basis import DOMAIN_TOL, basis_ders, find_span
from .insert import extraction_operators, refine_knots
from .knots import clamped_uniform_knots, greville, validate_knots

__all__ = ["Trivariate", "trivariate_eval"]

#: Points per chunk in the numpy evaluator, bounding its (chunk, pu+1, pv+1, pw+1, d) gather.
_CHUNK = 1 << 14


def _as_uvw(uvw) -> np.ndarray:
    """(n, 3) float64 C-contiguous parameters (the kernel checks and clamps the domain)."""
    uvw = np.ascontiguousarray(uvw, dtype=np.float64)
    if uvw.ndim != 2 or uvw.shape[1] != 3:
        raise ValueError(f"uvw must have shape (n, 3), got {uvw.shape}")
    return uvw


def _outside_error(uvw: np.ndarray) -> ValueError:
    inside = (uvw >= -DOMAIN_TOL) & (uvw <= 1.0 + DOMAIN_TOL)
    row = int(np.argmin(inside.all(axis=1)))
    return ValueError(f"parameter uvw[{row}] = {uvw[row].tolist()} outside [0, 1]^3")


def _power_from_bernstein(p: int) -> np.ndarray:
    """(p + 1, p + 1) matrix T with B_{k,p}(x) = sum_j T[k, j] x^j (Bernstein to power basis)."""
    T = np.zeros((p + 1, p + 1))
    for k in range(p + 1):
        for j in range(k, p + 1):
            T[k, j] = comb(p, k) * comb(p - k, j - k) * (-1.0) ** (j - k)
    return T


#: Most look-up bins per axis (the kernel's lut); below it each bin is at most a quarter span.
_MAX_BINS = 4096


def _bins(t: np.ndarray, p: int, n: int) -> int:
    """Look-up bins for knots t: at least four per shortest span, so that few bins contain a
    knot (their points are located by a scan); uniform knots get bins aligned with the spans."""
    widths = np.diff(t)[p:n]
    widths = widths[widths > 0]
    per_domain = (t[n] - t[p]) / widths.min()
    return int(min(_MAX_BINS, max(2 * widths.size, np.ceil(4 * per_domain - 1e-9))))


def _lut(t: np.ndarray, p: int, n: int, n_bins: int) -> np.ndarray:
    """(n_bins,) int64: bin g's span where the bin (to within the kernel's EDGE) lies inside
    one span, else -1 - the span of its left edge (the kernel then scans from there)."""
    lo, hi = t[p], t[n]
    width = (hi - lo) / n_bins
    edges = lo + width * np.arange(n_bins + 1)
    span = find_span(t, p, np.minimum(edges[:-1] + 0.5 * width, hi))
    margin = 0.5 * _kernels.EDGE * width
    inside = (t[span] <= edges[:-1] + margin) & (t[span + 1] >= edges[1:] - margin)
    return np.where(inside, span, -1 - find_span(t, p, edges[:-1]))


def _axis_tables(knots, degrees, shape, extraction, M: int):
    """Pack the three axes' knots, per-span power-basis polynomials and span look-up for
    _kernels (layout in its docstring); M is the kernel width, basis functions r > p are zero."""
    nmax = max(shape)
    lmax = max(t.size for t in knots)
    n_bins = [_bins(t, p, n) for t, p, n in zip(knots, degrees, shape, strict=True)]
    tab = {
        "knots": np.empty((3, lmax)),
        "coef": np.zeros((3, nmax, M, M)),
        "dcoef": np.zeros((3, nmax, M, M)),
        "lut": np.zeros((3, max(n_bins)), dtype=np.int64),
        "ints": np.zeros((3, 3), dtype=np.int64),
        "inv_h": np.zeros((3, nmax)),
        "reals": np.zeros((3, 4)),
    }
    for a, (t, p, n, nb) in enumerate(zip(knots, degrees, shape, n_bins, strict=True)):
        C, _, spans = extraction[a]
        h = t[spans + 1] - t[spans]
        power = C.transpose(0, 2, 1) @ _power_from_bernstein(p)  # [span, r, j]
        tab["knots"][a, : t.size] = t
        tab["knots"][a, t.size :] = t[-1]
        tab["coef"][a, spans, : p + 1, : p + 1] = power.transpose(0, 2, 1)  # [span, j, r]
        deriv = power[:, :, 1:] * np.arange(1, p + 1) / h[:, None, None]
        tab["dcoef"][a, spans, :p, : p + 1] = deriv.transpose(0, 2, 1)
        tab["inv_h"][a, spans] = 1.0 / h
        lo, hi = t[p], t[n]
        tab["lut"][a, :nb] = _lut(t, p, n, nb)
        tab["ints"][a] = (p, n, nb)
        tab["reals"][a] = (lo, nb / (hi - lo), hi, DOMAIN_TOL * (hi - lo))
    return tuple(tab.values())


def _padded_rows(lattice: np.ndarray, degrees, M: int) -> np.ndarray:
    """(nu', nv', nw', M): the lattice with M - 1 - p zero control points appended along each
    axis (the kernel's M-wide windows then never leave it) and zero coordinates from the fourth
    on (a control point is one M-lane vector)."""
    pad = [(0, M - 1 - p) for p in degrees] + [(0, M - lattice.shape[3])]
    return np.pad(lattice, pad)


def trivariate_eval(lattice, knots, degrees, uvw, der=(0, 0, 0)) -> np.ndarray:
    """Any-dimension trivariate B-spline or partial derivative, in numpy (P&T A2.3 per axis).

    lattice: (nu, nv, nw, d) float, layout as in the module docstring; knots: three clamped knot
    vectors; degrees: (pu, pv, pw); uvw: (n, 3) inside the knots' domains; der: (du, dv, dw)
    derivative orders. Returns (n, d) float64 d^(du+dv+dw) F / du^du dv^dv dw^dw.
    """
    lattice = np.asarray(lattice, dtype=np.float64)
    if lattice.ndim != 4:
        raise ValueError(f"lattice must have shape (nu, nv, nw, d), got {lattice.shape}")
    uvw = np.asarray(uvw, dtype=np.float64)
    if uvw.ndim != 2 or uvw.shape[1] != 3:
        raise ValueError(f"uvw must have shape (n, 3), got {uvw.shape}")
    knots = [validate_knots(t, p, n) for t, p, n in zip(knots, degrees, lattice.shape[:3],
                                                          strict=True)]
    out = np.empty((uvw.shape[0], lattice.shape[3]))
    for start in range(0, uvw.shape[0], _CHUNK):
        part = uvw[start : start + _CHUNK]
        basis, index = [], []
        for a in range(3):
            p, t = degrees[a], knots[a]
            span = find_span(t, p, part[:, a])
            basis.append(basis_ders(t, p, part[:, a], span, der[a])[:, der[a], :])
            index.append(span[:, None] - p + np.arange(p + 1))
        i, j, k = index
        local = lattice[i[:, :, None, None], j[:, None, :, None], k[:, None, None, :]]
        out[start : start + _CHUNK] = np.einsum("ma,mb,mc,mabcd->md", *basis, local,
                                                optimize=True)
    return out


def _extraction(knots: np.ndarray, degree: int) -> tuple:
    """insert.extraction_operators(knots, degree), read-only, cached by the knots' values: a
    placement builds many Trivariates on the same knots (each round of the offset's fold limit
    builds one; snake_slide's 52 cost 0.3 s in their extraction alone)."""
    return _extraction_of(np.ascontiguousarray(knots, dtype=np.float64).tobytes(), int(degree))


@lru_cache(maxsize=64)
def _extraction_of(knots: bytes, degree: int) -> tuple:
    operators = extraction_operators(np.frombuffer(knots, dtype=np.float64), degree)
    for array in operators:
        array.flags.writeable = False
    return operators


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
        extraction = tuple(_extraction(t, p) for t, p in zip(knots, degrees, strict=True))
        object.__setattr__(self, "_extraction", extraction)
        compiled = _kernels.supports(degrees)
        object.__setattr__(self, "_compiled", compiled)
        if compiled:
            object.__setattr__(self, "_rows", _padded_rows(lattice, degrees, _kernels.M))
            object.__setattr__(self, "_tables", _axis_tables(self.knots, degrees, lattice.shape[:3],
                                                             extraction, _kernels.M))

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

    def _run(self, uvw, with_jac: bool, sort: int | None = None):
        """(F, J) at uvw; sort: the kernel's point order (_kernels.evaluate), by default
        _kernels.sort_mode's. The order changes no bit of the results."""
        uvw = _as_uvw(uvw)
        if not self._compiled:
            return self._run_numpy(uvw, with_jac)
        n = uvw.shape[0]
        out = np.empty((n, 3))
        jac = np.empty((n if with_jac else 0, 3, 3))
        if sort is None:
            sort = _kernels.sort_mode(self._rows, with_jac)
        if _kernels.evaluate(self._rows, *self._tables, uvw, out, jac, with_jac, sort):
            raise _outside_error(uvw)
        return out, jac

    def _run_numpy(self, uvw, with_jac: bool):
        """The numpy evaluator, for degrees the compiled kernel does not serve (any past 3)."""
        if not np.all((uvw >= -DOMAIN_TOL) & (uvw <= 1.0 + DOMAIN_TOL)):
            raise _outside_error(uvw)
        uvw = np.clip(uvw, 0.0, 1.0)
        args = (self.lattice, self.knots, self.degrees, uvw)
        out = trivariate_eval(*args)
        if not with_jac:
            return out, np.empty((0, 3, 3))
        jac = np.stack([trivariate_eval(*args, der=tuple(int(a == b) for b in range(3)))
                        for a in range(3)], axis=2)
        return out, jac

    def extraction(self, axis: int):
        """insert.extraction_operators of one axis (0, 1, 2 = u, v, w), computed once."""
        return self._extraction[axis]

    def refine(self, axis: int, new_knots) -> Trivariate:
        """The same map with new_knots inserted along axis 0, 1 or 2 (u, v, w; P&T A5.4)."""
        lattice, t = refine_knots(self.lattice, self.knots[axis], self.degrees[axis], new_knots,
                                  axis)
        knots = tuple(t if a == axis else self.knots[a] for a in range(3))
        return Trivariate(lattice, knots, self.degrees)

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
        return det3(self.jacobian(uvw))


def det3(J: np.ndarray) -> np.ndarray:
    """(n,) determinants of J (n, 3, 3) by cofactors along the first row (det_jacobian's)."""
    return (J[:, 0, 0] * (J[:, 1, 1] * J[:, 2, 2] - J[:, 1, 2] * J[:, 2, 1])
            - J[:, 0, 1] * (J[:, 1, 0] * J[:, 2, 2] - J[:, 1, 2] * J[:, 2, 0])
            + J[:, 0, 2] * (J[:, 1, 0] * J[:, 2, 1] - J[:, 1, 1] * J[:, 2, 0]))
