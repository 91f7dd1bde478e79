"""The sheet's rest state (paper §3.2, issue 10): a convex quadratic energy of the offsets s of the
control points along their lines, kept out of the terrain at samples of the surface itself.

    min  E(s) = s^T H s / 2 + g^T s   subject to   (C s)_k >= lo_k   for every surface sample k,
                                                    |s_ij| <= cap

C (m, n) maps the offsets of the control points to the offset of the surface sample S(u_k, v_k)
along its line (the tensor-product basis N_i(u_k) N_j(v_k) times V_ij . V_k), lo_k the terrain's
bound along that line (Raycaster.offset_bounds). Control points are not on the surface: a bound on
them (the previous scheme) pushes a control point that lies inside a solid out of it, and a stiff
sheet lifts everywhere with it.

Solved by a semismooth Newton method on the penalised energy E + rho / 2 |(lo - C s)_+|^2 (+ the
caps), a convex piecewise quadratic with a Lipschitz gradient: each iteration solves one banded
symmetric positive definite system (LAPACK's banded Cholesky: the lattice index i * nv + j gives a
bandwidth of a few nv) and a backtracking line search keeps the energy falling, so the iteration
cannot cycle (the primal-dual active-set method it replaces did on perspective nets, whose H is
not an M-matrix). It stops when a full Newton step leaves the set of pressed samples unchanged: the
exact minimum of that piece. The penalty lets a pressed sample sink by its load / rho, rho set so
that this is about 1e-6 of the placement's height.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded
from scipy.sparse.linalg import splu

from ..jit import njit

# past this bandwidth a sparse LU with a fill-reducing order (SuperLU) beats the banded factor:
# the energy's stencils reach past masses crowded on one line of sight, and a 128 x 16 net's band
# grew to 194 (0.29 s per factor against a few ms)
_BAND = 48


def _banded_solver(M: sp.spmatrix):
    """A solve function for the symmetric positive definite M (n, n): banded Cholesky (LAPACK)
    for a narrow band, SuperLU (scipy's splu, minimum-degree order on M^T + M) for a wide one."""
    coo = M.tocoo()
    lower = coo.row >= coo.col
    band = int((coo.row - coo.col)[lower].max()) if lower.any() else 0
    if band > _BAND:
        try:
            lu = splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
        except RuntimeError as exc:  # exactly singular
            raise LinAlgError(str(exc)) from None
        if not np.all(np.isfinite(lu.U.diagonal())) or (lu.U.diagonal() <= 0).any():
            raise LinAlgError("not positive definite")
        return lu.solve
    ab = np.zeros((band + 1, M.shape[0]))
    np.add.at(ab, ((coo.row - coo.col)[lower], coo.col[lower]), coo.data[lower])
    factor = cholesky_banded(ab, lower=True, check_finite=False)
    return lambda rhs: cho_solve_banded((factor, True), rhs, check_finite=False)


# unknowns up to which interior_minimum forms its system dense (_weighted_gram): its (n, n)
# array is then smaller than the work scipy's two sparse products spent on each iteration
_DENSE = 512


@njit(cache=True)
def _weighted_gram(indptr, indices, data, weight, n):
    """(n, n) float: C^T diag(weight) C for C (m, n) CSR (indptr, indices, data), weight (m,).

    The bits of scipy's `C.T.tocsr() @ sp.diags(weight) @ C`: scipy forms (C_ka w_k) per row a
    first, listing each row's columns k last first (its products build a row as a linked list
    from the end), then adds (C_ka w_k) C_kb over that list. So each entry is summed here from
    the last row k to the first, the same products in the same order, and a row whose C_ka w_k
    is 0 adds nothing to row a (scipy drops that entry). Its cost is the sum over rows of their
    entries squared, without scipy's two passes per product and its index arrays."""
    out = np.zeros(n * n)
    for k in range(len(indptr) - 2, -1, -1):
        start, stop, w = indptr[k], indptr[k + 1], weight[k]
        for p in range(start, stop):
            scaled = data[p] * w
            if scaled == 0.0:
                continue
            row = indices[p] * n
            for q in range(start, stop):
                out[row + indices[q]] += scaled * data[q]
    return out.reshape(n, n)


@njit(cache=True)
def _lower_bands(M, widest):
    """(band + 1, n) the lower band of M (n, n) in LAPACK's lower banded storage, ab[d, j] =
    M[j + d, j], band the largest i - j over M's nonzero entries at or below the diagonal (0
    when none); an empty (0, n) array when that band is over `widest`."""
    n = M.shape[0]
    band = 0
    for i in range(n):
        for j in range(i - band):  # only columns that would widen the band
            if M[i, j] != 0.0:
                band = i - j
                break
    if band > widest:
        return np.zeros((0, n))
    ab = np.zeros((band + 1, n))
    for d in range(band + 1):
        for j in range(n - d):
            ab[d, j] = M[j + d, j]
    return ab


@njit(cache=True)
def _min_step(v, dv):
    """min(1, min over dv < 0 of -v / dv), as _to_boundary's numpy formula gives it (1 where a
    quotient is NaN: numpy's min is then NaN, and Python's min(1.0, NaN) is 1.0)."""
    step = 1.0
    found = False
    smallest = 0.0
    for i in range(len(v)):
        if dv[i] < 0:
            t = -v[i] / dv[i]
            if t != t:
                return 1.0
            if not found or t < smallest:
                smallest = t
                found = True
    if found and smallest < step:
        return smallest
    return step


def _dense_solver(M: np.ndarray):
    """_banded_solver of the dense symmetric positive definite M (n, n), the same factor: its
    band from M's nonzero entries, as scipy's sparse sum keeps only those."""
    ab = _lower_bands(M, _BAND)
    if not len(ab):  # wider than _BAND: SuperLU, on the CSC matrix scipy's sum would give
        return _banded_solver(sp.csc_matrix(M))
    factor = cholesky_banded(ab, lower=True, check_finite=False)
    return lambda rhs: cho_solve_banded((factor, True), rhs, check_finite=False)


def _to_boundary(v: np.ndarray, dv: np.ndarray) -> float:
    """The largest step in [0, 1] that keeps v + step dv >= 0 (v > 0)."""
    return float(_min_step(v, dv))


def interior_minimum(H: sp.csr_matrix, g: np.ndarray, C: sp.csr_matrix, lo: np.ndarray,
                     free: np.ndarray, s: np.ndarray, cap: float, height: float, weight: float,
                     max_iter: int) -> tuple[np.ndarray, int, bool]:
    """min E(s) with C s >= lo and |s| <= cap over the `free` offsets; the others keep s.

    H (n, n) symmetric positive semidefinite, g, s (n,) float, free (n,) bool; C (m, n), lo (m,)
    with -inf for a sample with nothing below it (no constraint); height: the placement's h, the
    unit of lengths in the tolerances; weight: the sheet's total weight, the unit of forces (the
    supports carry it). It stops when sum w z, the energy still to gain, is under 1e-4 of weight
    times h (as if the whole sheet were lifted by 1e-4 h); a sample carrying a share f of the
    weight then lies within 1e-4 h / f of the terrain. Mehrotra's predictor-corrector
    interior-point method (Nocedal and Wright, Numerical Optimization, Algorithm 16.4) with
    slacks w = C s - lo >= 0 and contact forces z >= 0: each iteration solves
    (H + C^T diag(z / w) C) dx = r twice with one banded Cholesky factor. Its iteration count does
    not depend on how many contacts change, where an active-set or penalty Newton method on a stiff
    sheet resting on a few supports (a nearly rigid body: which samples carry it is a combinatorial
    question) moves a few contacts per iteration. Returns (s, iterations, converged).
    """
    s = s.astype(np.float64).copy()
    F, B = np.flatnonzero(free), np.flatnonzero(~free)
    if F.size == 0:
        return s, 0, True
    A = H[F][:, F].tocsr()
    b = g[F] + H[F][:, B] @ s[B]
    CF = C[:, F].tocsr()
    rows = np.isfinite(lo) & (np.diff(CF.indptr) > 0)
    held = np.diff(C[:, B].tocsr().indptr)[rows] > 0
    eye = sp.identity(F.size, format="csr")
    # the caps |s| <= cap as two more rows each: s >= -cap and -s >= -cap
    CF = sp.vstack([CF[rows], eye, -eye], format="csr")
    CT = CF.T.tocsr()
    dense = A.toarray() if F.size <= _DENSE else None
    bound = lo[rows] - C[rows][:, B] @ s[B]
    # a sample whose patch is partly held (outside the free set) may be held inside the terrain
    # by the unrelaxed masses there, out of the free ones' reach: it may not sink deeper than it
    # is, so the problem is always feasible
    bound[held] = np.minimum(bound[held], (CF[:bound.size] @ s[F])[held])
    d = np.concatenate([bound, np.full(2 * F.size, -cap)])
    force = max(float(weight), 1e-300) / d.size  # a fair share of the weight per constraint
    stiff = float(A.diagonal().max())
    stiff_or_one = max(stiff, force / height)
    x = s[F]
    w = np.maximum(CF @ x - d, 0.1 * height)
    z = np.full(d.size, force)
    tol_p, tol_d = 1e-9 * height, max(1e-3 * force, 1e-12 * stiff * cap)
    for iteration in range(1, max_iter + 1):  # interior-point iterations, a few dozen
        r_d = A @ x + b - CT @ z
        r_p = CF @ x - w - d
        mu = float(w @ z) / d.size
        gap = mu * d.size <= 1e-4 * height * weight
        if gap and np.abs(r_p).max() <= tol_p and np.abs(r_d).max() <= tol_d:
            return x_into(s, F, x), iteration, True
        D = np.minimum(z / w, 1e12 * stiff_or_one)  # a pressed sample's stiffness, capped for rounding
        try:
            if dense is None:
                solve = _banded_solver(A + CT @ sp.diags(D) @ CF)
            else:  # the same sum, formed dense (_weighted_gram)
                solve = _dense_solver(dense + _weighted_gram(CF.indptr, CF.indices, CF.data, D, F.size))
        except (LinAlgError, ValueError):
            # rounding near the end: good enough when the sheet is on, not in, the terrain
            close = np.abs(r_p).max() <= tol_p and mu * d.size <= 1e-2 * height * weight
            return x_into(s, F, x), iteration, bool(close)

        def direction(rc: np.ndarray, solve=solve, r_d=r_d, r_p=r_p, w=w, z=z, D=D
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            dx = solve(-r_d + CT @ (rc / w - D * r_p))
            dw = CF @ dx + r_p
            return dx, dw, (rc - z * dw) / w

        _, dw, dz = direction(-w * z)  # predictor: the affine-scaling step
        a_p, a_d = _to_boundary(w, dw), _to_boundary(z, dz)
        sigma = (float((w + a_p * dw) @ (z + a_d * dz)) / d.size / mu) ** 3
        dx, dw, dz = direction(-w * z - dw * dz + sigma * mu)  # corrector
        # one step length for both: with a quadratic objective, x and z are coupled by H x - C^T z
        a_p = a_d = 0.995 * min(_to_boundary(w, dw), _to_boundary(z, dz))
        x, w, z = x + a_p * dx, w + a_p * dw, z + a_d * dz
    return x_into(s, F, x), max_iter, False


def x_into(s: np.ndarray, index: np.ndarray, x: np.ndarray) -> np.ndarray:
    """s (n,) with the entries at `index` replaced by x."""
    out = s.copy()
    out[index] = x
    return out


def box_minimum(A: sp.csr_matrix, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray,
                max_iter: int, tol: float) -> tuple[np.ndarray, int, bool]:
    """min x^T A x / 2 + b^T x with lo <= x <= hi (-inf / inf where unbounded), A (n, n)
    symmetric positive definite and banded. Returns (x, iterations, converged).

    Bertsekas' projected Newton method (Projected Newton methods for optimization problems with
    simple constraints, SIAM J. Control Optim. 20, 1982): the bounds that are nearly active and
    pushed against are held, the others take a Newton step on A restricted to them (one banded
    Cholesky factor), and the step is projected onto the box with an Armijo search along the
    projection arc. The energy falls at every iteration, so it cannot cycle, and with the right
    bounds held it takes one exact step: a beam resting on a few supports is solved in a few
    iterations however stiff it is (an interior-point method needs hundreds on a stiff beam, whose
    Hessian spans ten orders of magnitude). Done when a step moves no offset by more than tol."""
    x = np.clip(x.astype(np.float64), lo, hi)
    diag = np.maximum(A.diagonal(), 1e-300)
    dense = A.toarray() if A.shape[0] <= _DENSE else None  # the free block's factor from it

    def energy(y):
        return 0.5 * float(y @ (A @ y)) + float(b @ y)

    f = energy(x)
    for iteration in range(1, max_iter + 1):
        grad = A @ x + b
        reach = min(float(np.abs(x - np.clip(x - grad / diag, lo, hi)).max()), 1e3 * tol)
        held = ((x <= lo + reach) & (grad > 0)) | ((x >= hi - reach) & (grad < 0))
        F = np.flatnonzero(~held)
        d = np.where(held, -grad / diag, 0.0)
        if F.size:
            try:
                solver = (_banded_solver(A[F][:, F]) if dense is None
                          else _dense_solver(dense[np.ix_(F, F)]))
                d[F] = -solver(grad[F])
            except (LinAlgError, ValueError):
                return x, iteration, False
        alpha = 1.0
        while True:  # Armijo along the projection arc
            moved = np.clip(x + alpha * d, lo, hi)
            step = moved - x
            decrease = float(grad[F] @ step[F]) + float(grad[held] @ step[held])
            after = energy(moved)
            if after <= f + 1e-4 * min(decrease, 0.0) or alpha < 1e-12:
                break
            alpha *= 0.5
        change = float(np.abs(moved - x).max())
        x, f = moved, after
        if change <= tol:
            return x, iteration, True
    return x, max_iter, False
