"""The sheet's elastic energy over the control net (paper §3.2, issue 10): a plate whose curvature
is read from how far each mass lies off the chord of its two neighbours, along its own line.

Masses p_i = P_i + s_i V_i (lattice index i * nv + j) move on their lines. Along a lattice line,
take three consecutive masses a, b, c. With a perspective camera the lines are camera rays from
the eye, p = eye + t rho (t the distance, rho unit); the three points are collinear exactly when

    1 / t_b = mu_a / t_a + mu_c / t_c,      rho_b = mu_a rho_a + mu_c rho_c

(mu by least squares where the three rays are not quite coplanar). So the residual
r_b = q_b - mu_a q_a - mu_c q_c in the inverse distances q = 1 / t is linear, zero for every
straight sheet however its masses are spaced along it, and changes sign with the bend. With
parallel lines (orthographic camera, or masses moving along normals) the same holds with t for
1 / t and mu from the lines' positions across. Moving b by dt off the chord bends the sheet by
kappa_b = 2 dt sin(theta_b) / (l_a l_c) (theta_b between its line and the chord, l the spacings),
dt = t_b^2 r_b (or r_b), so

  plate    E_p = (D / w) / 2 sum kappa_b^2 A_b       ~ (D / w) / 2 int kappa^2 dA
  bending  E_b = (B / w) / 2 sum ((kappa_c - kappa_b) / l_bc)^2 A   ~ (B / w) / 2 int |kappa'|^2 dA
  weight   sum A_i y_i, y_i = P_iy + s_i V_iy (world -y; a line pointing down carries none)

with t_b, theta_b, the spacings and the areas A taken on the unrelaxed net, so E(s) is one
fixed function whose only nonlinearity is q = 1 / (t0 - s): energy() gives its Gauss-Newton
model at an offset (a convex quadratic), energy_value() the energy for the line search.

Why not second differences of p with fixed spacings (the earlier scheme): on a perspective net
they bend a tilted plane (its masses are not evenly spaced along it), and shrinking the net
toward the eye along converging rays shrinks them, so a curved sheet flies toward the camera.
Here a moved-away sheet (t larger) reads a little less curved than it is (q scales with 1 / t):
the only bias left points onto the terrain, never off it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

# beyond this stiffness or bending the sheet is straight to rounding anyway, and 1e309 (inf) must
# not reach the solver
LARGEST = 1e4


def _coefficients(stiffness: float, bending: float, height: float) -> tuple[float, float]:
    """(D / w, B / w): with `stiffness k` a free end k h long droops by h (a cantilever droops
    w l^4 / (8 D), so D / w = k^4 h^3 / 8); bending spreads curvature changes over about kb h."""
    k, kb = min(float(stiffness), LARGEST), min(float(bending), LARGEST)
    return k**4 * height**3 / 8.0, kb**6 * height**5


def _extent(p: np.ndarray, axis: int) -> np.ndarray:
    """(nu, nv) the net's extent along `axis` at each node: half the lengths of its edges."""
    length = np.linalg.norm(np.diff(p, axis=axis), axis=-1)
    pad = [(0, 0), (0, 0)]
    pad[axis] = (1, 0)
    before = np.pad(length, pad)
    pad[axis] = (0, 1)
    return 0.5 * (before + np.pad(length, pad))


def areas(ctrl: np.ndarray) -> np.ndarray:
    """(nu * nv,) the footprint area of each mass, extent along u times extent along v (a
    direction with a single node counts 1)."""
    nu, nv, _ = ctrl.shape
    along_u = _extent(ctrl, 0) if nu > 1 else np.ones((nu, nv))
    along_v = _extent(ctrl, 1) if nv > 1 else np.ones((nu, nv))
    return (along_u * along_v).ravel()


class SheetEnergy:
    """E(s) of the module docstring for one net: ctrl, dirs (nu, nv, 3) P and unit V; eye (3,)
    the camera's location when the lines are its rays, else None (parallel lines)."""

    def __init__(self, ctrl: np.ndarray, dirs: np.ndarray, stiffness: float, bending: float,
                 height: float, eye: np.ndarray | None):
        nu, nv, _ = ctrl.shape
        self.n = nu * nv
        self.P, self.V = ctrl.reshape(-1, 3), dirs.reshape(-1, 3)
        self.eye = None if eye is None else np.asarray(eye, dtype=np.float64)
        # the distance along each line: from the eye, or (parallel lines) against V
        self.t0 = (-np.einsum("ij,ij->i", self.P, self.V) if self.eye is None
                   else np.linalg.norm(self.P - self.eye, axis=1))
        self.area = areas(ctrl)
        self.gravity = self.area * np.maximum(self.V[:, 1], 0.0)
        plate, smooth = _coefficients(stiffness, bending, height)
        rows, plate_w, bend = [], [], []
        index = np.arange(self.n).reshape(nu, nv)
        offset = 0
        for axis in (0, 1):  # the two lattice directions
            if ctrl.shape[axis] < 3 or plate <= 0 and smooth <= 0:
                continue
            a, b, c, scale, weight, spacing = self._stencils(ctrl, np.moveaxis(index, axis, 0))
            rows.append((a, b, c, scale))
            plate_w.append(plate * weight)
            count, lines = a.shape
            if smooth > 0 and count > 1:
                k = offset + np.arange(count * lines).reshape(count, lines)
                mid = 0.5 * (spacing[:-1] + spacing[1:])
                w = smooth * 0.5 * (weight[:-1] + weight[1:]) / mid**2
                bend.append((k[:-1].ravel(), k[1:].ravel(), np.sqrt(w).ravel()))
            offset += a.size
        if rows:
            self.a = np.concatenate([r[0].ravel() for r in rows])
            self.b = np.concatenate([r[1].ravel() for r in rows])
            self.c = np.concatenate([r[2].ravel() for r in rows])
            self.mu_a, self.mu_c, self.scale = (np.concatenate([r[3][i].ravel() for r in rows])
                                                for i in range(3))
            self.plate_root = np.sqrt(np.concatenate([w.ravel() for w in plate_w]))
        else:
            self.a = self.b = self.c = np.zeros(0, dtype=np.intp)
            self.mu_a = self.mu_c = self.scale = self.plate_root = np.zeros(0)
        m = self.a.size
        if bend:
            first, second, root = (np.concatenate([x[i] for x in bend]) for i in range(3))
            self.bend = sp.csr_matrix((np.concatenate([-root, root]),
                                       (np.tile(np.arange(first.size), 2), np.concatenate([first, second]))),
                                      shape=(first.size, m))
        else:
            self.bend = sp.csr_matrix((0, m))

    def _stencils(self, ctrl: np.ndarray, node: np.ndarray):
        """For the lattice lines along one direction (node (size, lines) flat indices): the
        triples a, b, c (count, lines), (mu_a, mu_c, scale) with kappa_b = scale * r_b, the plate
        weight A_b per triple and the spacing l_ac / 2 at b."""
        a, b, c = node[:-2], node[1:-1], node[2:]
        P = self.P
        pa, pb, pc = P[a], P[b], P[c]
        la = np.linalg.norm(pb - pa, axis=-1)
        lc = np.linalg.norm(pc - pb, axis=-1)
        typical = max(float(np.concatenate([la.ravel(), lc.ravel()]).mean()), 1e-300)
        la, lc = np.maximum(la, 1e-3 * typical), np.maximum(lc, 1e-3 * typical)
        if self.eye is not None:
            ra, rb, rc = ((P[x] - self.eye) / self.t0[x][..., None] for x in (a, b, c))
        else:
            ra, rb, rc = pa, pb, pc  # parallel lines: positions across them, as coordinates
        # rho_b ~ mu_a rho_a + mu_c rho_c by least squares (parallel: p_b's foot from p_a's, p_c's)
        if self.eye is None:
            V = self.V[b]
            ra, rb, rc = (x - np.einsum("...k,...k->...", x, V)[..., None] * V for x in (ra, rb, rc))
            across = np.einsum("...k,...k->...", rc - ra, rc - ra)
            mu_c = np.einsum("...k,...k->...", rb - ra, rc - ra) / np.maximum(across, 1e-300)
            # masses stacked on one line of sight (a cliff, seen edge-on) have no chord to be off
            # of across the lines: split them evenly; a net folded back in the view is clipped
            mu_c = np.where(across > 1e-6 * typical**2, np.clip(mu_c, 0.0, 1.0), 0.5)
            mu_a = 1.0 - mu_c
        else:
            g11 = np.einsum("...k,...k->...", ra, ra)
            g12 = np.einsum("...k,...k->...", ra, rc)
            g22 = np.einsum("...k,...k->...", rc, rc)
            h1 = np.einsum("...k,...k->...", ra, rb)
            h2 = np.einsum("...k,...k->...", rc, rb)
            det = g11 * g22 - g12**2  # sin^2 of the angle between rays a and c
            angle = (typical / np.maximum(self.t0[b], 1e-300)) ** 2
            good = det > 1e-6 * angle
            safe = np.where(good, det, 1.0)
            mu_a = np.where(good, np.clip((h1 * g22 - h2 * g12) / safe, 0.0, 1.0), 0.5)
            mu_c = np.where(good, np.clip((h2 * g11 - h1 * g12) / safe, 0.0, 1.0), 0.5)
        chord = pc - pa
        chord /= np.maximum(np.linalg.norm(chord, axis=-1, keepdims=True), 1e-300)
        # a chord along the line (masses stacked on a cliff seen edge-on) reads no bend from a
        # move along it, and nothing would stop b running past its neighbours: the floor keeps
        # a quarter of the across-chord stiffness there
        sin = np.maximum(np.linalg.norm(np.cross(chord, self.V[b]), axis=-1), 0.25)
        dt = self.t0[b] ** 2 if self.eye is not None else np.ones_like(la)
        scale = 2.0 * dt * sin / (la * lc)
        return a, b, c, (mu_a, mu_c, scale), self.area[b], 0.5 * (la + lc)

    def _q(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq/ds) per mass: 1 / t with t = t0 - s (s moves toward the eye), or t itself."""
        if self.eye is None:
            return self.t0 - s, -np.ones_like(s)
        t = np.maximum(self.t0 - s, 1e-9 * self.t0)
        return 1.0 / t, 1.0 / t**2

    def _kappa(self, s: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """(kappa (m,), d kappa / ds (m, n)) at the offsets s (n,)."""
        q, dq = self._q(s)
        kappa = self.scale * (q[self.b] - self.mu_a * q[self.a] - self.mu_c * q[self.c])
        m = kappa.size
        rows = np.tile(np.arange(m), 3)
        cols = np.concatenate([self.b, self.a, self.c])
        vals = np.tile(self.scale, 3) * np.concatenate([dq[self.b], -self.mu_a * dq[self.a],
                                                        -self.mu_c * dq[self.c]])
        return kappa, sp.csr_matrix((vals, (rows, cols)), shape=(m, self.n))

    def value(self, s: np.ndarray) -> float:
        """E(s), s (n,)."""
        kappa, _ = self._kappa(s)
        plate = self.plate_root * kappa
        bend = self.bend @ kappa
        return float(0.5 * (plate @ plate + bend @ bend) + self.gravity @ s)

    def model(self, s: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """(H, g): E(x) ~ x^T H x / 2 + g^T x + const near x = s (Gauss-Newton, H >= 0)."""
        kappa, dk = self._kappa(s)
        H = sp.csr_matrix((self.n, self.n))
        g = self.gravity.copy()
        for R, J in ((self.plate_root * kappa, sp.diags(self.plate_root) @ dk),
                     (self.bend @ kappa, self.bend @ dk)):
            J = sp.csr_matrix(J)
            H = H + J.T @ J
            g = g + J.T @ (R - J @ s)
        return H.tocsr(), g


def energy(ctrl: np.ndarray, dirs: np.ndarray, stiffness: float, bending: float, height: float,
           eye: np.ndarray | None = None, offset: np.ndarray | None = None
           ) -> tuple[sp.csr_matrix, np.ndarray]:
    """(H, g) of SheetEnergy's Gauss-Newton model at `offset` (default 0), shapes as there."""
    s = np.zeros(ctrl.shape[0] * ctrl.shape[1]) if offset is None else np.asarray(offset, float).ravel()
    return SheetEnergy(ctrl, dirs, stiffness, bending, height, eye).model(s)


def energy_value(ctrl: np.ndarray, dirs: np.ndarray, stiffness: float, bending: float, height: float,
                 eye: np.ndarray | None, offset: np.ndarray) -> float:
    """E at the offsets `offset` (nu * nv,), shapes as SheetEnergy."""
    return SheetEnergy(ctrl, dirs, stiffness, bending, height, eye).value(np.asarray(offset, float).ravel())
