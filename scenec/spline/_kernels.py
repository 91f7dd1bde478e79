"""Compiled (numba) kernels for trivariate evaluation; private to scenec.spline.

One point per iteration: span search (A2.1 by bisection), Cox-de Boor values and first
derivatives (A2.2 plus the derivative of A2.3 for k = 1), then a sum-factorised contraction over
w, v, u in scalar registers. Points are cut into blocks so each thread allocates its scratch once.
No BLAS, so OpenBLAS threading cannot slow it down.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

BLOCK = 2048


@njit(cache=True, inline="always")
def _span(t, p, n_ctrl, u):
    """Span index i with t[i] <= u < t[i+1]; the right end maps to the last span (A2.1)."""
    if u >= t[n_ctrl]:
        return n_ctrl - 1
    lo = p
    hi = n_ctrl
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if u < t[mid]:
            hi = mid
        else:
            lo = mid
    return lo


@njit(cache=True, inline="always")
def _basis_d1(t, p, span, u, N, dN, Nm, left, right):
    """N[r] = N_{span-p+r,p}(u) and dN[r] its derivative, from the degree p-1 values Nm."""
    N[0] = 1.0
    if p == 1:
        Nm[0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - t[span + 1 - j]
        right[j] = t[span + j] - u
        saved = 0.0
        for r in range(j):
            temp = N[r] / (right[r + 1] + left[j - r])
            N[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        N[j] = saved
        if j == p - 1:
            for r in range(p):
                Nm[r] = N[r]
    for r in range(p + 1):
        d = 0.0
        if r >= 1:
            d += Nm[r - 1] / (t[span + r] - t[span - p + r])
        if r <= p - 1:
            d -= Nm[r] / (t[span + r + 1] - t[span - p + r + 1])
        dN[r] = p * d


@njit(cache=True)
def _eval_block(lat, tu, tv, tw, pu, pv, pw, uvw, out, start, stop):
    nu, nv, nw = lat.shape[0], lat.shape[1], lat.shape[2]
    m = max(pu, pv, pw) + 2
    Nu = np.empty(m)
    Nv = np.empty(m)
    Nw = np.empty(m)
    dN = np.empty(m)
    Nm = np.empty(m)
    left = np.empty(m)
    right = np.empty(m)
    for q in range(start, stop):
        u = uvw[q, 0]
        v = uvw[q, 1]
        w = uvw[q, 2]
        su = _span(tu, pu, nu, u)
        sv = _span(tv, pv, nv, v)
        sw = _span(tw, pw, nw, w)
        _basis_d1(tu, pu, su, u, Nu, dN, Nm, left, right)
        _basis_d1(tv, pv, sv, v, Nv, dN, Nm, left, right)
        _basis_d1(tw, pw, sw, w, Nw, dN, Nm, left, right)
        i0 = su - pu
        j0 = sv - pv
        k0 = sw - pw
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for a in range(pu + 1):
            ax = 0.0
            ay = 0.0
            az = 0.0
            for b in range(pv + 1):
                cx = 0.0
                cy = 0.0
                cz = 0.0
                for c in range(pw + 1):
                    nwc = Nw[c]
                    cx += nwc * lat[i0 + a, j0 + b, k0 + c, 0]
                    cy += nwc * lat[i0 + a, j0 + b, k0 + c, 1]
                    cz += nwc * lat[i0 + a, j0 + b, k0 + c, 2]
                nvb = Nv[b]
                ax += nvb * cx
                ay += nvb * cy
                az += nvb * cz
            nua = Nu[a]
            fx += nua * ax
            fy += nua * ay
            fz += nua * az
        out[q, 0] = fx
        out[q, 1] = fy
        out[q, 2] = fz


@njit(cache=True)
def _eval_jac_block(lat, tu, tv, tw, pu, pv, pw, uvw, out, jac, start, stop):
    nu, nv, nw = lat.shape[0], lat.shape[1], lat.shape[2]
    m = max(pu, pv, pw) + 2
    Nu = np.empty(m)
    Nv = np.empty(m)
    Nw = np.empty(m)
    dNu = np.empty(m)
    dNv = np.empty(m)
    dNw = np.empty(m)
    Nm = np.empty(m)
    left = np.empty(m)
    right = np.empty(m)
    f = np.empty(3)
    fu = np.empty(3)
    fv = np.empty(3)
    fw = np.empty(3)
    for q in range(start, stop):
        u = uvw[q, 0]
        v = uvw[q, 1]
        w = uvw[q, 2]
        su = _span(tu, pu, nu, u)
        sv = _span(tv, pv, nv, v)
        sw = _span(tw, pw, nw, w)
        _basis_d1(tu, pu, su, u, Nu, dNu, Nm, left, right)
        _basis_d1(tv, pv, sv, v, Nv, dNv, Nm, left, right)
        _basis_d1(tw, pw, sw, w, Nw, dNw, Nm, left, right)
        i0 = su - pu
        j0 = sv - pv
        k0 = sw - pw
        for d in range(3):
            f[d] = 0.0
            fu[d] = 0.0
            fv[d] = 0.0
            fw[d] = 0.0
        for d in range(3):
            for a in range(pu + 1):
                s = 0.0  # sum_b Nv sum_c Nw P
                sdv = 0.0  # sum_b dNv sum_c Nw P
                sdw = 0.0  # sum_b Nv sum_c dNw P
                for b in range(pv + 1):
                    c0 = 0.0
                    c1 = 0.0
                    for c in range(pw + 1):
                        x = lat[i0 + a, j0 + b, k0 + c, d]
                        c0 += Nw[c] * x
                        c1 += dNw[c] * x
                    s += Nv[b] * c0
                    sdv += dNv[b] * c0
                    sdw += Nv[b] * c1
                f[d] += Nu[a] * s
                fu[d] += dNu[a] * s
                fv[d] += Nu[a] * sdv
                fw[d] += Nu[a] * sdw
        for d in range(3):
            out[q, d] = f[d]
            jac[q, d, 0] = fu[d]
            jac[q, d, 1] = fv[d]
            jac[q, d, 2] = fw[d]


@njit(parallel=True, cache=True)
def trivariate_eval(lat, tu, tv, tw, pu, pv, pw, uvw, out, jac, with_jac):
    """Fill out (n, 3) with F(uvw) and, if with_jac, jac (n, 3, 3) with [dF/du dF/dv dF/dw]."""
    n = uvw.shape[0]
    n_blocks = (n + BLOCK - 1) // BLOCK
    for b in prange(n_blocks):
        start = b * BLOCK
        stop = min(n, start + BLOCK)
        if with_jac:
            _eval_jac_block(lat, tu, tv, tw, pu, pv, pw, uvw, out, jac, start, stop)
        else:
            _eval_block(lat, tu, tv, tw, pu, pv, pw, uvw, out, start, stop)
