"""Compiled (numba) kernels for trivariate evaluation; private to scenec.spline.

Per point and axis: the span comes from a lookup table of bins over the domain plus a short scan
(replacing A2.1's bisection, whose unpredictable branches dominated); the p + 1 non-zero basis
values are the span's Bezier extraction matrix applied to the Bernstein polynomials of the local
coordinate x in [0, 1] (no divisions, and equal to Cox-de Boor, A2.2, up to rounding). Then a
sum-factorised contraction over w, v, u in scalar registers. Points are cut into blocks so each
thread allocates its scratch once. No BLAS, so OpenBLAS threading cannot slow it down. Fast-math
lets LLVM fuse and reorder the sums (results differ from A2.2 order by rounding only).

Axis tables (built by trivariate._axis_tables, axis a = 0, 1, 2 for u, v, w; s a span index):
    knots[a, :]        knot vector, padded at the end with its last value
    bern[a, s, r, k]   N_{s-p+r,p}(u) = sum_k bern[a, s, r, k] B_{k,p}(x)
    dbern[a, s, r, k]  dN_{s-p+r,p}/du = sum_k dbern[a, s, r, k] B_{k,p-1}(x)
    inv_h[a, s]        1 / (knots[s + 1] - knots[s]); x = (u - knots[s]) * inv_h[s]
    lut[a, g]          span containing the left end of bin g of the domain
    ints[a] = (degree, n_ctrl, n_bins)
    reals[a] = (domain start, bins per unit parameter, domain end, tolerance outside it)
The degrees are also passed separately as compile-time constants.
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit, prange

BLOCK = 2048
#: LLVM fast-math flags without nnan / ninf: the domain check relies on NaN comparisons.
FAST = {"contract", "reassoc", "nsz", "arcp"}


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
def _basis(a, p, u, knots, bern, dbern, inv_h, lut, ints, reals, N, dN, B, Bm, with_der):
    """Fill N[0..p] (and dN if with_der) for axis a at u in the domain; returns the first
    control index."""
    t = knots[a]
    s = _span(t, lut[a], p, ints[a, 1], ints[a, 2], reals[a, 0], reals[a, 1], u)
    x = (u - t[s]) * inv_h[a, s]
    y = 1.0 - x
    B[0] = 1.0
    Bm[0] = 1.0
    for j in range(1, p + 1):
        saved = 0.0
        for k in range(j):
            tmp = B[k]
            B[k] = saved + y * tmp
            saved = x * tmp
        B[j] = saved
        if with_der and j == p - 1:
            for k in range(p):
                Bm[k] = B[k]
    for r in range(p + 1):
        acc = 0.0
        for k in range(p + 1):
            acc += bern[a, s, r, k] * B[k]
        N[r] = acc
    if with_der:
        for r in range(p + 1):
            acc = 0.0
            for k in range(p):
                acc += dbern[a, s, r, k] * Bm[k]
            dN[r] = acc
    return s - p


@njit(cache=True, fastmath=FAST)
def _eval_block(rows, tables, uvw, out, start, stop, pu, pv, pw):
    """F at points start..stop; rows is the lattice viewed as (nu, nv, nw * 3)."""
    knots, bern, dbern, inv_h, lut, ints, reals = tables
    m = max(pu, pv, pw) + 1
    Nu = np.empty(m)
    Nv = np.empty(m)
    Nw = np.empty(m)
    dN = np.empty(m)
    B = np.empty(m)
    Bm = np.empty(m)
    ne = 3 * (pw + 1)
    row = np.empty(ne)
    bad = 0
    for q in range(start, stop):
        u = _clamp(0, uvw[q, 0], reals)
        v = _clamp(1, uvw[q, 1], reals)
        w = _clamp(2, uvw[q, 2], reals)
        if u != u or v != v or w != w:
            bad += 1
            u, v, w = reals[0, 0], reals[1, 0], reals[2, 0]
        i0 = _basis(0, pu, u, knots, bern, dbern, inv_h, lut, ints, reals, Nu, dN, B,
                    Bm, False)
        j0 = _basis(1, pv, v, knots, bern, dbern, inv_h, lut, ints, reals, Nv, dN, B,
                    Bm, False)
        k0 = _basis(2, pw, w, knots, bern, dbern, inv_h, lut, ints, reals, Nw, dN, B,
                    Bm, False)
        # The (pw + 1) x 3 values lattice[i, j, k0:k0+pw+1, :] are contiguous: sum them over
        # (i, j) as one short vector (SIMD), then contract with Nw.
        e0 = 3 * k0
        for e in range(ne):
            row[e] = 0.0
        for a in range(pu + 1):
            for b in range(pv + 1):
                wab = Nu[a] * Nv[b]
                for e in range(ne):
                    row[e] += wab * rows[i0 + a, j0 + b, e0 + e]
        for d in range(3):
            f = 0.0
            for c in range(pw + 1):
                f += Nw[c] * row[3 * c + d]
            out[q, d] = f
    return bad


@njit(cache=True, fastmath=FAST)
def _eval_jac_block(rows, tables, uvw, out, jac, start, stop, pu, pv, pw):
    """F and its Jacobian at points start..stop; as _eval_block with three weighted rows."""
    knots, bern, dbern, inv_h, lut, ints, reals = tables
    m = max(pu, pv, pw) + 1
    Nu = np.empty(m)
    Nv = np.empty(m)
    Nw = np.empty(m)
    dNu = np.empty(m)
    dNv = np.empty(m)
    dNw = np.empty(m)
    B = np.empty(m)
    Bm = np.empty(m)
    ne = 3 * (pw + 1)
    row = np.empty(ne)  # sum Nu Nv P
    row_u = np.empty(ne)  # sum dNu Nv P
    row_v = np.empty(ne)  # sum Nu dNv P
    bad = 0
    for q in range(start, stop):
        u = _clamp(0, uvw[q, 0], reals)
        v = _clamp(1, uvw[q, 1], reals)
        w = _clamp(2, uvw[q, 2], reals)
        if u != u or v != v or w != w:
            bad += 1
            u, v, w = reals[0, 0], reals[1, 0], reals[2, 0]
        i0 = _basis(0, pu, u, knots, bern, dbern, inv_h, lut, ints, reals, Nu, dNu, B,
                    Bm, True)
        j0 = _basis(1, pv, v, knots, bern, dbern, inv_h, lut, ints, reals, Nv, dNv, B,
                    Bm, True)
        k0 = _basis(2, pw, w, knots, bern, dbern, inv_h, lut, ints, reals, Nw, dNw, B,
                    Bm, True)
        e0 = 3 * k0
        for e in range(ne):
            row[e] = 0.0
            row_u[e] = 0.0
            row_v[e] = 0.0
        for a in range(pu + 1):
            for b in range(pv + 1):
                w0 = Nu[a] * Nv[b]
                wu = dNu[a] * Nv[b]
                wv = Nu[a] * dNv[b]
                for e in range(ne):
                    x = rows[i0 + a, j0 + b, e0 + e]
                    row[e] += w0 * x
                    row_u[e] += wu * x
                    row_v[e] += wv * x
        for d in range(3):
            f = 0.0
            fu = 0.0
            fv = 0.0
            fw = 0.0
            for c in range(pw + 1):
                f += Nw[c] * row[3 * c + d]
                fu += Nw[c] * row_u[3 * c + d]
                fv += Nw[c] * row_v[3 * c + d]
                fw += dNw[c] * row[3 * c + d]
            out[q, d] = f
            jac[q, d, 0] = fu
            jac[q, d, 1] = fv
            jac[q, d, 2] = fw
    return bad


@njit(parallel=True, cache=True)
def trivariate_eval(rows, tables, uvw, out, jac, with_jac, pu, pv, pw):
    """Fill out (n, 3) with F(uvw) and, if with_jac, jac (n, 3, 3) with [dF/du dF/dv dF/dw].

    Parameters within the tolerance of the domain are clamped onto it; returns the number of
    points outside (their outputs are F at the domain's corner, to be discarded by the caller).

    rows: lattice (nu, nv, nw, 3) reshaped to (nu, nv, nw * 3); tables: the axis tables above.
    The degrees are compile-time constants (numba.literally), so the short loops over them
    unroll: one compiled (and cached) specialisation per degree triple, about 1.5x faster.
    """
    literally(pu)
    literally(pv)
    literally(pw)
    n = uvw.shape[0]
    n_blocks = (n + BLOCK - 1) // BLOCK
    bad = 0
    for blk in prange(n_blocks):
        start = blk * BLOCK
        stop = min(n, start + BLOCK)
        if with_jac:
            bad += _eval_jac_block(rows, tables, uvw, out, jac, start, stop, pu, pv, pw)
        else:
            bad += _eval_block(rows, tables, uvw, out, start, stop, pu, pv, pw)
    return bad
