"""The sheet's elastic energy over the control net (paper §3.2, issue 10): a thin plate whose
curvature is read in the image, where every straight sheet is exactly free.

Masses p_i = P_i + s_i V_i (lattice index i * nv + j) move on fixed lines, so each keeps its
place in the image: normalised image coordinates X_i = (x_i, y_i) on a plane across the mean
view direction d (a gnomonic projection, exact for a pinhole). For a pinhole the inverse depth
Q = 1 / z (z along d) of the points of any plane is an affine function of X, and for parallel
lines (orthographic camera, or masses moving along normals) the depth itself is. So the sheet's
bending is the Hessian of Q over the image: zero for every plane, however the masses are spaced
and however the lattice lines curve in the image (the lattice's own curvature, which a chord or
second-difference scheme reads as bending, costs nothing here). At every interior node the
Hessian is the quadratic part of a least-squares fit of Q over its 3 x 3 neighbourhood (ridge
on the quadratic part only, so an affine Q is fitted exactly even where the neighbours are
nearly collinear in the image): linear in Q.

The world curvature of the sheet follows by the chain rule: a normal offset eta moves Q by
-eta (rho . d) / (z^2 cos theta) (rho the unit ray, cos theta = |V . n|), and G = dX / d sigma
maps the sheet's tangent coordinates sigma to the image, so

    Hess_sigma(eta) ~ -(z^2 cos theta / (rho . d)) G^T Hess_X(Q) G,

which gives back y'' for a sheet across the view and the foreshortened cos^3 theta along a
floor seen at a grazing angle. With it

  plate    E_p = (D / w) / 2 sum |Hess_sigma|_F^2 A_b          ~ (D / w) / 2 int |kappa|^2 dA
  bending  E_b = (B / w) / 2 sum |Hess_sigma,b' - Hess_sigma,b|_F^2 / l^2 A
  weight   sum A_i y_i, y_i = P_iy + s_i V_iy   (world -y)

with the tangent plane taken level and z, theta at the unrelaxed net (_geometry: a sheet at
rest under its weight is close to level, and fixed factors make E one function of s, exactly
quadratic for parallel lines). The areas A are fixed too: each mass's image area times its
unrelaxed depth squared, so masses stacked on one line of sight (a wall seen nearly edge-on,
which a bridge skips) weigh little. model() is the Gauss-Newton model of E (its only
nonlinearity is Q = 1 / z along a ray).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

# beyond this stiffness or bending the sheet is straight to rounding anyway, and 1e309 (inf) must
# not reach the solver
LARGEST = 1e4
# a sheet seen edge-on (|V . n| -> 0) reads no bend from a move along its lines; this floor keeps
# some stiffness there, so nothing runs free past its neighbours
_COS_FLOOR = 0.2


def coefficients(stiffness: float, bending: float, height: float) -> tuple[float, float]:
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


def _frame(V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d, e1, e2): the mean viewing direction (away from the eye, -V) and two axes across it."""
    d = -V.mean(axis=0)
    d /= max(float(np.linalg.norm(d)), 1e-300)
    helper = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, d)
    e1 /= np.linalg.norm(e1)
    return d, e1, np.cross(d, e1)


def _reach(X: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(before, after) (nu, nv) int: along `axis` of the image positions X (nu, nv, 2), the
    nearest index on each side whose image arc length from the node is at least half the median
    step. Masses stacked on one line of sight (a wall seen edge-on) have no spacing in the image;
    a stencil over them would read no curvature, so it reaches past them."""
    step = np.linalg.norm(np.diff(X, axis=axis), axis=-1)
    positive = step[step > 0]
    delta = 0.5 * (float(np.median(positive)) if positive.size else 1.0)
    start = np.zeros_like(np.take(step, [0], axis=axis))
    arc = np.concatenate([start, np.cumsum(step, axis=axis)], axis=axis)
    arc = np.moveaxis(arc, axis, 0)  # (count, lines)
    count, lines = arc.shape
    before = np.empty((count, lines), int)
    after = np.empty((count, lines), int)
    for line in range(lines):  # the lattice lines: a handful to a few hundred
        a = arc[:, line]
        after[:, line] = np.searchsorted(a, a + delta, side="left")
        before[:, line] = np.searchsorted(a, a - delta, side="right") - 1
    return np.moveaxis(before, 0, axis), np.moveaxis(after, 0, axis)


def _blocks(X: np.ndarray) -> np.ndarray:
    """(m, 9) flat indices of the 3 x 3 stencil of every node that has one: (before, self,
    after) along u times the same along v (_reach), nodes with a distinct neighbour on both
    sides in both directions; a direction with a single node uses it three times."""
    nu, nv, _ = X.shape
    index = np.arange(nu * nv).reshape(nu, nv)
    I, J = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    if nu >= 3:
        ub, ua = _reach(X, 0)
    else:
        ub, ua = np.full((nu, nv), -1), np.full((nu, nv), nu)
    vb, va = _reach(X, 1) if nv >= 3 else (J.copy(), J.copy())
    ok = (ub >= 0) & (ua < nu) & (vb >= 0) & (va < nv)
    iu = np.stack([ub[ok], I[ok], ua[ok]], axis=1)
    jv = np.stack([vb[ok], J[ok], va[ok]], axis=1)
    return index[iu[:, :, None], jv[:, None, :]].reshape(-1, 9)  # [:, 4] is the node itself


def _hessian_rows(X: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hess (m, 3, 9), rest (m, 9, 9)): per node, the weights on its 9 neighbours' Q that give
    (Q_xx, Q_xy, Q_yy) of the least-squares quadratic through them, and the residual of that
    fit divided by the block's size squared (X (n, 2) the image coordinates). The residual is
    penalised too: without it the 3 patterns of 9 values that no quadratic reads (a zigzag)
    would cost nothing, and the sheet's edge rows would drape freely while its middle bridged."""
    centre = X[block[:, 4]]
    local = X[block] - centre[:, None, :]  # (m, 9, 2)
    scale = np.sqrt((local**2).sum(axis=(1, 2)) / 9.0)
    scale = np.where(scale > 0, scale, 1.0)
    x, y = local[..., 0] / scale[:, None], local[..., 1] / scale[:, None]
    A = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)  # (m, 9, 6)
    normal = np.einsum("mki,mkj->mij", A, A)
    # a small ridge on the quadratic part only: an affine Q stays exact, a direction the
    # neighbours do not span reads no curvature
    normal[:, 3:, 3:] += 1e-6 * np.eye(3)
    normal[:, :3, :3] += 1e-12 * np.eye(3)
    rows = np.linalg.solve(normal, np.transpose(A, (0, 2, 1)))  # (m, 6, 9)
    hess = np.stack([2.0 * rows[:, 3], rows[:, 4], 2.0 * rows[:, 5]], axis=1)
    rest = np.eye(9)[None] - np.einsum("mki,mij->mkj", A, rows)
    return hess / (scale**2)[:, None, None], 2.0 * rest / (scale**2)[:, None, None]


class SheetEnergy:
    """E(s) of the module docstring for one net: ctrl, dirs (nu, nv, 3) P and unit V; eye (3,)
    the camera's location when the lines are its rays, else None (parallel lines)."""

    def __init__(self, ctrl: np.ndarray, dirs: np.ndarray, stiffness: float, bending: float,
                 height: float, eye: np.ndarray | None):
        self.nu, self.nv, _ = ctrl.shape
        self.n = self.nu * self.nv
        self.P, self.V = ctrl.reshape(-1, 3).astype(np.float64), dirs.reshape(-1, 3).astype(np.float64)
        self.eye = None if eye is None else np.asarray(eye, dtype=np.float64)
        self.d, self.e1, self.e2 = _frame(self.V)
        rel = self.P - (self.eye if self.eye is not None else 0.0)
        if self.eye is not None:
            self.t0 = np.linalg.norm(rel, axis=1)
            rho = rel / self.t0[:, None]
            self.cos_axis = np.maximum(rho @ self.d, 1e-6)
            X = np.stack([rho @ self.e1, rho @ self.e2], axis=1) / self.cos_axis[:, None]
            z0 = self.t0 * self.cos_axis
        else:
            self.t0 = -np.einsum("ij,ij->i", self.P, self.V)
            X = np.stack([self.P @ self.e1, self.P @ self.e2], axis=1)
            z0 = np.ones(self.n)
        self.X = X
        # fixed areas: image area at the unrelaxed depth (see the module docstring)
        image = np.concatenate([X, np.zeros((self.n, 1))], axis=1).reshape(self.nu, self.nv, 3)
        self.area = areas(image) * z0**2
        self.gravity = self.area * np.maximum(self.V[:, 1], 0.0)
        # stacked masses weigh next to nothing, but their stencils must still tie them to the
        # sheet: the plate's weights have a floor
        self.stencil_area = np.maximum(self.area, 0.05 * float(np.median(self.area)))
        self.plate, self.smooth = coefficients(stiffness, bending, height)
        self.active = (self.plate > 0 or self.smooth > 0) and self.nu >= 3
        if not self.active:
            return
        self.block = _blocks(X.reshape(self.nu, self.nv, 2))
        m = self.block.shape[0]
        self.active = m > 0
        if not self.active:
            return
        hess, rest = _hessian_rows(X, self.block)  # (m, 3, 9), (m, 9, 9)
        rows = np.repeat(np.arange(3 * m).reshape(m, 3), 9, axis=1).reshape(m, 3, 9)
        cols = np.broadcast_to(self.block[:, None, :], (m, 3, 9))
        self.hess_X = sp.csr_matrix((hess.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * m, self.n))
        rows = np.repeat(np.arange(9 * m).reshape(m, 9), 9, axis=1).reshape(m, 9, 9)
        cols = np.broadcast_to(self.block[:, None, :], (m, 9, 9))
        self.rest_X = sp.csr_matrix((rest.ravel(), (rows.ravel(), cols.ravel())), shape=(9 * m, self.n))
        self.node = self.block[:, 4]
        self._bending_edges(m)
        self.op = self._operators()

    def _bending_edges(self, m: int) -> None:
        """Pairs of Hessian nodes that are lattice neighbours (along u and along v), for the
        bending term."""
        where = np.full(self.n, -1)
        where[self.node] = np.arange(m)
        grid = where.reshape(self.nu, self.nv)
        pairs = [(grid[:-1], grid[1:]), (grid[:, :-1], grid[:, 1:])]
        first = np.concatenate([a[(a >= 0) & (b >= 0)] for a, b in pairs])
        second = np.concatenate([b[(a >= 0) & (b >= 0)] for a, b in pairs])
        self.pairs = (first, second)

    def _geometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M (m, 3, 3), iso (m,), l (pairs,)): per Hessian node, the map from (Q_xx, Q_xy, Q_yy)
        to the world curvature (S_00, sqrt2 S_01, S_11) times sqrt(A), and its mean gain (for
        the fit's residual); the distance between the nodes of each bending pair.

        The sheet's tangent plane is taken level (normal world y) at the unrelaxed depth: the
        energy is then one fixed function of the offsets (quadratic for parallel lines), where
        factors from the net being relaxed made Levenberg-Marquardt reject its own steps (a sheet
        hanging down a wall, seen edge-on, gained a factor 25 of stiffness on its way up)."""
        node = self.node
        p = self.P.reshape(self.nu, self.nv, 3)
        tu = np.gradient(p, axis=0).reshape(-1, 3)[node]
        up = np.array([0.0, 1.0, 0.0])
        t1 = tu - np.outer(tu @ up, up)
        fallback = self.e1 - (self.e1 @ up) * up
        fallback = fallback if np.linalg.norm(fallback) > 1e-6 else np.array([1.0, 0.0, 0.0])
        short = np.linalg.norm(t1, axis=1) < 1e-9 * max(float(np.linalg.norm(tu, axis=1).max()), 1e-300)
        t1[short] = fallback
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(up, t1)
        cos = np.maximum(np.abs(self.V[node] @ up), _COS_FLOOR)
        pn = self.P[node]
        if self.eye is not None:
            rel = pn - self.eye
            z = rel @ self.d
            Xn = self.X[node]
            a1 = self.e1[None] - Xn[:, :1] * self.d[None]
            a2 = self.e2[None] - Xn[:, 1:] * self.d[None]
            G = np.stack([np.stack([np.einsum("ij,ij->i", a, t) for t in (t1, t2)], -1)
                          for a in (a1, a2)], axis=1) / z[:, None, None]
            rho_d = z / np.linalg.norm(rel, axis=1)
            scale = z**2 * cos / rho_d
        else:
            G = np.stack([np.stack([t @ self.e1 for t in (t1, t2)], -1),
                          np.stack([t @ self.e2 for t in (t1, t2)], -1)], axis=1)
            scale = cos
        g00, g01, g10, g11 = G[:, 0, 0], G[:, 0, 1], G[:, 1, 0], G[:, 1, 1]
        r2 = np.sqrt(2.0)
        gain = scale * np.sqrt(self.stencil_area[node])
        M = np.stack([
            np.stack([g00**2, 2 * g00 * g10, g10**2], -1),
            r2 * np.stack([g00 * g01, g00 * g11 + g10 * g01, g10 * g11], -1),
            np.stack([g01**2, 2 * g01 * g11, g11**2], -1),
        ], axis=1) * gain[:, None, None]
        iso = gain * 0.5 * (G**2).sum(axis=(1, 2))
        first, second = self.pairs
        level = pn - np.outer(pn @ up, up)
        length = np.linalg.norm(level[second] - level[first], axis=1)
        typical = max(float(np.median(length)) if length.size else 1.0, 1e-300)
        return M, iso, np.maximum(length, 0.25 * typical)

    def _Q(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Q, dQ / ds) per mass: the inverse depth along d (s moves toward the eye), or the
        position along the line (P . V + s) for parallel lines."""
        if self.eye is None:
            return -self.t0 + s, np.ones_like(s)
        t = np.maximum(self.t0 - s, 1e-9 * self.t0)
        return 1.0 / (t * self.cos_axis), 1.0 / (t**2 * self.cos_axis)

    def _operators(self) -> sp.csr_matrix:
        """(rows, n): the plate residuals (world curvature times sqrt(A D / w) per node) and the
        bending residuals stacked, linear in Q."""
        M, iso, length = self._geometry()
        m = M.shape[0]
        rows = np.repeat(np.arange(3 * m).reshape(m, 3), 3, axis=1).ravel()
        cols = np.tile(np.arange(3 * m).reshape(m, 1, 3), (1, 3, 1)).ravel()
        W = sp.csr_matrix((M.ravel(), (rows, cols)), shape=(3 * m, 3 * m))
        K = W @ self.hess_X
        parts = []
        if self.plate > 0:
            parts.append(np.sqrt(self.plate) * K)
            parts.append(np.sqrt(self.plate) * (sp.diags(np.repeat(iso, 9)) @ self.rest_X))
        if self.smooth > 0 and self.pairs[0].size:
            first, second = self.pairs
            e = first.size
            # differences of sqrt(A)-weighted curvatures over the pair's distance
            w = np.sqrt(self.smooth) / length
            r = np.repeat(np.arange(3 * e).reshape(e, 3), 2, axis=1).ravel()
            c = np.stack([3 * first[:, None] + np.arange(3), 3 * second[:, None] + np.arange(3)], -1).ravel()
            v = np.stack([-np.repeat(w, 3).reshape(e, 3), np.repeat(w, 3).reshape(e, 3)], -1).ravel()
            Dp = sp.csr_matrix((v, (r, c)), shape=(3 * e, 3 * m))
            parts.append(Dp @ K)
        return sp.vstack(parts, format="csr")

    def value(self, s: np.ndarray) -> float:
        """E(s), s (n,)."""
        weight = float(self.gravity @ s)
        if not self.active:
            return weight
        R = self.op @ self._Q(s)[0]
        return float(0.5 * (R @ R)) + weight

    def model(self, s: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """(H, g): E(x) ~ x^T H x / 2 + g^T x + const near x = s (Gauss-Newton, H >= 0)."""
        if not self.active:
            return sp.csr_matrix((self.n, self.n)), self.gravity.copy()
        Q, dQ = self._Q(s)
        op = self.op
        R = op @ Q
        J = (op @ sp.diags(dQ)).tocsr()
        H = (J.T @ J).tocsr()
        g = self.gravity + J.T @ (R - J @ s)
        return H, g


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
