"""Interpolating B-spline curves with not-a-knot ends, the same floats as scipy's
`make_interp_spline(x, y, k)` and `BSpline.__call__` (scipy 1.17), without importing
scipy.interpolate (0.2-0.3 s of CPU at start-up: it pulls in scipy.optimize, fft, special and
spatial; the sketch of every placement needs only this curve).

Each step repeats scipy's own arithmetic in the same order, vectorised over the parameters, so
that the results match bit for bit (tests/spline/test_interp.py holds them to scipy's):
knots by de Boor's not-a-knot rule (XIII(12), scipy's `_not_a_knot`); the span search of
scipy's `_find_interval`; the basis values and their derivatives by scipy's `_deBoor_D`
recursion; the collocation system in LAPACK's band storage solved by LAPACK's `dgbsv`, the
routine scipy calls (scipy.linalg.lapack: numba's start-up imports scipy.linalg anyway); the
curve as the sum over the k + 1 basis values in increasing order.

Symbols: k = degree, t = knots (n + k + 1,), c = coefficients (n, d).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["InterpCurve", "deboor", "find_interval", "interpolate", "not_a_knot", "pchip"]


def not_a_knot(x: np.ndarray, k: int) -> np.ndarray:
    """Knots (n + k + 1,) for interpolation at the increasing sites x (n,): x itself with
    the k // 2 sites after the ends dropped (odd k), or the midpoints of the sites (even k),
    the ends repeated k + 1 times (scipy's `_not_a_knot`)."""
    x = np.asarray(x, dtype=np.float64)
    if k % 2 == 1:
        half, inner = (k + 1) // 2, x.copy()
    else:
        half, inner = k // 2, (x[1:] + x[:-1]) / 2
    inner = inner[half:-half]
    return np.concatenate([np.full(k + 1, x[0]), inner, np.full(k + 1, x[-1])])


def find_interval(t: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    """(m,) int64 l with t[l] <= x < t[l + 1], held to [k, n - 1] (n = t.size - k - 1), so that
    parameters outside the domain extrapolate from the end spans (scipy's `_find_interval`)."""
    n = t.size - k - 1
    return np.clip(np.searchsorted(t, x, side="right") - 1, k, n - 1).astype(np.int64)


def deboor(t: np.ndarray, k: int, x: np.ndarray, ell: np.ndarray, nu: int = 0) -> np.ndarray:
    """(m, k + 1): the nu-th derivatives of the k + 1 basis functions B_{ell-k..ell, k} that do
    not vanish at x (m,) in the spans ell (m,): scipy's `_deBoor_D`, k - nu value recursions
    then nu derivative ones, in the same order of operations (so the same floats)."""
    m = x.size
    h = np.zeros((m, k + 1))
    h[:, 0] = 0.0 if nu > k else 1.0  # nu > k: scipy's derivative loop starts at j = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(1, k + 1):
            value = j <= k - nu
            saved = np.zeros(m)
            for n in range(1, j + 1):
                xb, xa = t[ell + n], t[ell + n - j]
                empty = xb == xa  # a zero-length span: its term is dropped, as scipy does
                if value:
                    w = h[:, n - 1] / (xb - xa)
                    term, after = saved + w * (xb - x), w * (x - xa)
                else:
                    w = j * h[:, n - 1] / (xb - xa)
                    term, after = saved - w, w
                h[:, n - 1] = np.where(empty, saved, term)
                saved = np.where(empty, 0.0, after)
            h[:, j] = saved
    return h


def interpolate(x, y, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(t, c): the degree-k B-spline through (x[i], y[i]) with not-a-knot ends (k = 1: the
    polyline). x: (n,) strictly increasing, y: (n, d), n > k. As make_interp_spline(x, y, k)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if k == 1:
        return np.concatenate([x[:1], x, x[-1:]]), np.ascontiguousarray(y)
    from scipy.linalg.lapack import dgbsv  # scipy's own solve; scipy.linalg is loaded anyway

    t = not_a_knot(x, k)
    n = t.size - k - 1
    ab = np.zeros((3 * k + 1, n), dtype=np.float64, order="F")  # LAPACK band storage, kl = ku = k
    ell = find_interval(t, k, x)
    values = deboor(t, k, x, ell)
    column = ell[:, None] - k + np.arange(k + 1)
    ab[2 * k + np.arange(n)[:, None] - column, column] = values
    rhs = np.empty((n, int(np.prod(y.shape[1:]))), dtype=np.float64)
    rhs[:] = y.reshape(n, -1)
    ab, rhs = np.asarray_chkfinite(ab), np.asarray_chkfinite(rhs)
    _, _, c, info = dgbsv(k, k, ab, rhs, overwrite_ab=True, overwrite_b=True)
    if info != 0:
        raise ValueError(f"the interpolation system is singular (dgbsv info {info})")
    return t, np.ascontiguousarray(c.reshape((n,) + y.shape[1:]))


@dataclass(frozen=True)
class InterpCurve:
    """C(x) = sum_i c_i B_{i,k}(x) for x (m,): `curve(x, nu)` is (m, d), the nu-th derivative
    (BSpline(t, c, k)(x, nu), extrapolating outside [t[k], t[n]])."""

    knots: np.ndarray
    coefs: np.ndarray
    degree: int

    @classmethod
    def through(cls, x, y, k: int) -> InterpCurve:
        return cls(*interpolate(x, y, k), k)

    def __call__(self, x, nu: int = 0) -> np.ndarray:
        x = np.ascontiguousarray(np.asarray(x, dtype=np.float64).ravel())
        k, c = self.degree, self.coefs.reshape(self.coefs.shape[0], -1)
        ell = find_interval(self.knots, k, x)
        basis = deboor(self.knots, k, x, ell, nu)
        out = np.zeros((x.size, c.shape[1]))
        for a in range(k + 1):
            out += c[ell + a - k] * basis[:, a : a + 1]
        out[np.isnan(x)] = np.nan
        return out.reshape(x.shape + self.coefs.shape[1:])


def _pchip_end_slope(h0, h1, m0, m1):
    """The end derivative of PCHIP: a one-sided three-point estimate, set to 0 or 3 m0 where
    it would break monotonicity (Moler, Numerical Computing with MATLAB, pchiptx)."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    wrong_sign = np.sign(d) != np.sign(m0)
    steep = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
    d[wrong_sign] = 0.0
    d[~wrong_sign & steep] = 3.0 * m0[~wrong_sign & steep]
    return d


def pchip(x, y, at) -> np.ndarray:
    """(m, d): the monotone piecewise cubic Hermite interpolant (Fritsch & Butland) through
    (x[i], y[i]) at `at` (m,), extrapolating from the end pieces: scipy's
    PchipInterpolator(x, y, axis=0)(at), the same floats. x (n >= 2,) increasing, y (n, d)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).reshape(len(x), -1)
    h = (x[1:] - x[:-1])[:, None]
    slope = (y[1:] - y[:-1]) / h
    if len(x) == 2:
        dydx = np.concatenate([slope, slope])
    else:
        sign = np.sign(slope)
        flat = (sign[1:] != sign[:-1]) | (slope[1:] == 0) | (slope[:-1] == 0)
        w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            harmonic = (w1 / slope[:-1] + w2 / slope[1:]) / (w1 + w2)
            inner = np.where(flat, 0.0, 1.0 / harmonic)
        dydx = np.concatenate([_pchip_end_slope(h[0], h[1], slope[0], slope[1])[None], inner,
                               _pchip_end_slope(h[-1], h[-2], slope[-1], slope[-2])[None]])
    # the Hermite cubic of each piece in powers of s = t - x[i] (scipy's CubicHermiteSpline)
    secant = np.diff(y, axis=0) / h
    t = (dydx[:-1] + dydx[1:] - 2 * secant) / h
    c = (t / h, (secant - dydx[:-1]) / h - t, dydx[:-1], y[:-1])
    at = np.ascontiguousarray(np.asarray(at, dtype=np.float64).ravel())
    i = np.clip(np.searchsorted(x, at, side="right") - 1, 0, len(x) - 2)
    s = (at - x[i])[:, None]
    # summed from the constant term up with s, s^2, s^3 as scipy's evaluate_poly1 does
    out, power = 0.0 + c[3][i], s
    out = out + c[2][i] * power
    power = power * s
    out = out + c[1][i] * power
    power = power * s
    return out + c[0][i] * power
