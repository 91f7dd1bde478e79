"""Compiled (numba) kernels for trivariate evaluation; private to scenec.spline.

The kernel is generic in the degree: every axis works on M = 4 basis functions, those past the
degree zero, so one compiled kernel serves every degree triple up to (3, 3, 3). The loops have
constant trip counts, so LLVM unrolls them and keeps the contraction in vector registers. The
entry point has an explicit signature and `cache=True`: it is compiled once per install (`./run
setup` warms the cache) and loaded, not compiled, by every later process. Higher degrees (the
scene language allows 5) use trivariate.trivariate_eval, the numpy evaluator. (A second width
M = 6 was tried as a closure factory: closures over dispatchers get a new cache key per process,
and the unrolled M = 6 body took minutes to compile.)

Per point and axis (paper Eq. (3), one factor N_{i,p}(u) at a time): the span s comes from a
look-up table of bins over the domain plus a short scan (instead of P&T A2.1's bisection, whose
unpredictable branches dominated); the M values N_{s-p+r,p}(u) are the span's polynomials in the
local coordinate x = (u - knots[s]) / (knots[s + 1] - knots[s]) in [0, 1], by Horner's rule from
power-basis coefficients (the span's Bezier extraction times the Bernstein-to-power matrix; equal
to Cox-de Boor, A2.2, up to rounding). Then a sum-factorised contraction: the M x 3 values
lattice[i, j, k0 : k0 + M, :] are contiguous, so they are summed over (i, j) as one short vector
(SIMD) and contracted with N_w last. The lattice is padded with zero control points so that the
M-wide window never leaves it. No BLAS, so OpenBLAS threading cannot slow the kernel down.

Axis tables (built by trivariate._axis_tables; a = 0, 1, 2 for u, v, w; s a span index):
    knots[a, :]        knot vector, padded at the end with its last value
    coef[a, s, r, j]   N_{s-p+r,p}(u) = sum_j coef[a, s, r, j] x^j          (zero for r > p)
    dcoef[a, s, r, j]  dN_{s-p+r,p}/du = sum_j dcoef[a, s, r, j] x^j        (1/h folded in)
    inv_h[a, s]        1 / (knots[s + 1] - knots[s])
    lut[a, g]          span containing the left end of bin g of the domain
    ints[a] = (degree, n_ctrl, n_bins)
    reals[a] = (domain start, bins per unit parameter, domain end, tolerance outside it)
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, int64, njit, prange

#: Points per block: one thread's unit of work, and the size below which no thread is woken.
BLOCK = 2048
#: LLVM fast-math flags without nnan / ninf: the domain check relies on NaN comparisons.
FAST = {"contract", "reassoc", "nsz", "arcp"}
#: Basis functions per axis: the kernel serves every degree up to M - 1 = 3.
M = 4

#: evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac) -> bad
_SIG_EVAL = int64(float64[:, :, ::1], float64[:, ::1], float64[:, :, :, ::1], float64[:, :, :, ::1],
                  int64[:, ::1], int64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1],
                  float64[:, ::1], float64[:, :, ::1], boolean)


@njit(cache=True, inline="always", fastmath=FAST)
def _span(t, lut, p, n_ctrl, n_bins, lo, scale, u):
    """Span s with t[s] <= u < t[s + 1]; the right end maps to the last span n_ctrl - 1."""
    g = int((u - lo) * scale)
    g = min(max(g, 0), n_bins - 1)
    s = lut[g]
    while s < n_ctrl - 1 and t[s + 1] <= u:
        s += 1
    while s > p and t[s] > u:
        s -= 1
    return s


@njit(cache=True, inline="always", fastmath=FAST)
def _clamp(a, u, reals):
    """u clamped onto axis a's domain, or NaN if it lies outside by more than the tolerance."""
    lo, hi, tol = reals[a, 0], reals[a, 2], reals[a, 3]
    if not (u >= lo - tol and u <= hi + tol):
        return np.nan
    return min(max(u, lo), hi)


@njit(cache=True, inline="always", fastmath=FAST)
def _horner(c, s, x, N):
    """N[r] = sum_j c[s, r, j] x^j for r < M."""
    for r in range(M):
        acc = c[s, r, M - 1]
        for j in range(M - 2, -1, -1):
            acc = acc * x + c[s, r, j]
        N[r] = acc


@njit(cache=True, inline="always", fastmath=FAST)
def _locate(a, u, knots, inv_h, lut, ints, reals):
    """(span, local x in [0, 1]) of u on axis a."""
    t = knots[a]
    s = _span(t, lut[a], ints[a, 0], ints[a, 1], ints[a, 2], reals[a, 0], reals[a, 1], u)
    return s, (u - t[s]) * inv_h[a, s]

@njit(cache=True, inline="always", fastmath=FAST)
def _start(q, uvw, reals):
    """Point q's (u, v, w) clamped onto the domain, and whether it lay outside (then the
    domain's corner is returned, to keep the indices valid)."""
    u = _clamp(0, uvw[q, 0], reals)
    v = _clamp(1, uvw[q, 1], reals)
    w = _clamp(2, uvw[q, 2], reals)
    if u != u or v != v or w != w:
        return reals[0, 0], reals[1, 0], reals[2, 0], True
    return u, v, w, False


@njit(cache=True, fastmath=FAST)
def _eval_block(rows, knots, coef, inv_h, lut, ints, reals, uvw, out, start, stop):
    """F at points start..stop; returns how many lie outside the domain. The accumulators are
    scalars (registers): w is contracted first per (i, j), then weighted by N_u N_v."""
    Nu = np.empty(M)
    Nv = np.empty(M)
    Nw = np.empty(M)
    pu, pv, pw = ints[0, 0], ints[1, 0], ints[2, 0]
    bad = 0
    for q in range(start, stop):
        u, v, w, outside = _start(q, uvw, reals)
        bad += outside
        su, xu = _locate(0, u, knots, inv_h, lut, ints, reals)
        sv, xv = _locate(1, v, knots, inv_h, lut, ints, reals)
        sw, xw = _locate(2, w, knots, inv_h, lut, ints, reals)
        _horner(coef[0], su, xu, Nu)
        _horner(coef[1], sv, xv, Nv)
        _horner(coef[2], sw, xw, Nw)
        i0, j0, e0 = su - pu, sv - pv, 3 * (sw - pw)
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for a in range(M):
            for b in range(M):
                x0 = 0.0
                x1 = 0.0
                x2 = 0.0
                for c in range(M):
                    e = e0 + 3 * c
                    x0 += Nw[c] * rows[i0 + a, j0 + b, e]
                    x1 += Nw[c] * rows[i0 + a, j0 + b, e + 1]
                    x2 += Nw[c] * rows[i0 + a, j0 + b, e + 2]
                wab = Nu[a] * Nv[b]
                f0 += wab * x0
                f1 += wab * x1
                f2 += wab * x2
        out[q, 0] = f0
        out[q, 1] = f1
        out[q, 2] = f2
    return bad


@njit(cache=True, fastmath=FAST)
def _eval_jac_block(rows, knots, coef, dcoef, inv_h, lut, ints, reals, uvw, out, jac, start,
                    stop):
    """F and J = [dF/du dF/dv dF/dw] at points start..stop; as _eval_block, with N_w and dN_w
    contracted per (i, j) and weighted by N_u N_v, dN_u N_v, N_u dN_v."""
    Nu = np.empty(M)
    Nv = np.empty(M)
    Nw = np.empty(M)
    dNu = np.empty(M)
    dNv = np.empty(M)
    dNw = np.empty(M)
    pu, pv, pw = ints[0, 0], ints[1, 0], ints[2, 0]
    bad = 0
    for q in range(start, stop):
        u, v, w, outside = _start(q, uvw, reals)
        bad += outside
        su, xu = _locate(0, u, knots, inv_h, lut, ints, reals)
        sv, xv = _locate(1, v, knots, inv_h, lut, ints, reals)
        sw, xw = _locate(2, w, knots, inv_h, lut, ints, reals)
        _horner(coef[0], su, xu, Nu)
        _horner(coef[1], sv, xv, Nv)
        _horner(coef[2], sw, xw, Nw)
        _horner(dcoef[0], su, xu, dNu)
        _horner(dcoef[1], sv, xv, dNv)
        _horner(dcoef[2], sw, xw, dNw)
        i0, j0, e0 = su - pu, sv - pv, 3 * (sw - pw)
        f0 = f1 = f2 = 0.0
        u0 = u1 = u2 = 0.0
        v0 = v1 = v2 = 0.0
        w0 = w1 = w2 = 0.0
        for a in range(M):
            for b in range(M):
                x0 = x1 = x2 = 0.0
                d0 = d1 = d2 = 0.0
                for c in range(M):
                    e = e0 + 3 * c
                    p0 = rows[i0 + a, j0 + b, e]
                    p1 = rows[i0 + a, j0 + b, e + 1]
                    p2 = rows[i0 + a, j0 + b, e + 2]
                    x0 += Nw[c] * p0
                    x1 += Nw[c] * p1
                    x2 += Nw[c] * p2
                    d0 += dNw[c] * p0
                    d1 += dNw[c] * p1
                    d2 += dNw[c] * p2
                wab = Nu[a] * Nv[b]
                wu = dNu[a] * Nv[b]
                wv = Nu[a] * dNv[b]
                f0 += wab * x0
                f1 += wab * x1
                f2 += wab * x2
                u0 += wu * x0
                u1 += wu * x1
                u2 += wu * x2
                v0 += wv * x0
                v1 += wv * x1
                v2 += wv * x2
                w0 += wab * d0
                w1 += wab * d1
                w2 += wab * d2
        out[q, 0] = f0
        out[q, 1] = f1
        out[q, 2] = f2
        jac[q, 0, 0] = u0
        jac[q, 1, 0] = u1
        jac[q, 2, 0] = u2
        jac[q, 0, 1] = v0
        jac[q, 1, 1] = v1
        jac[q, 2, 1] = v2
        jac[q, 0, 2] = w0
        jac[q, 1, 2] = w1
        jac[q, 2, 2] = w2
    return bad


@njit(_SIG_EVAL, parallel=True, cache=True)
def evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac):
    """Fill out (n, 3) with F(uvw) and, if with_jac, jac (n, 3, 3) with [dF/du dF/dv dF/dw].

    Parameters within the tolerance of the domain are clamped onto it; returns the number of
    points outside (their outputs are F at the domain's corner, for the caller to discard).
    rows: the zero-padded lattice (nu + M - 1 - pu, nv + M - 1 - pv, (nw + M - 1 - pw) * 3).
    One block runs on the calling thread; more are spread over the thread pool.
    """
    n = uvw.shape[0]
    if n <= BLOCK:
        if with_jac:
            return _eval_jac_block(rows, knots, coef, dcoef, inv_h, lut, ints, reals, uvw, out,
                                  jac, 0, n)
        return _eval_block(rows, knots, coef, inv_h, lut, ints, reals, uvw, out, 0, n)
    n_blocks = (n + BLOCK - 1) // BLOCK
    bad = 0
    for blk in prange(n_blocks):
        start = blk * BLOCK
        stop = min(n, start + BLOCK)
        if with_jac:
            bad += _eval_jac_block(rows, knots, coef, dcoef, inv_h, lut, ints, reals, uvw, out,
                                  jac, start, stop)
        else:
            bad += _eval_block(rows, knots, coef, inv_h, lut, ints, reals, uvw, out, start,
                              stop)
    return bad


def supports(degrees) -> bool:
    """Whether the compiled kernel serves this degree triple (each degree < M)."""
    return max(degrees) < M
