"""Compiled (numba) kernels for trivariate evaluation; private to scenec.spline.

The kernel is generic in the degree: every axis works on M = 4 basis functions, those past the
degree zero, so one compiled kernel serves every degree triple up to (3, 3, 3). The entry point
has an explicit signature and `cache=True`: it is compiled once per install (`./run setup` warms
the cache) and loaded, not compiled, by every later process. Higher degrees (the scene language
allows 5) use trivariate.trivariate_eval, the numpy evaluator.

Per point (paper Eq. (3)), in two parts, run as two passes over each block of BLOCK points (all
points located, their windows and local coordinates kept, then all contracted: the contraction
loop then has no branch for the out-of-order core to stall on; F 45 -> 35 ns a point on one
thread). Between the passes a block may be sorted by u span (a counting sort), so that its
windows are read in address order and the lattice streams through L1 once instead of being
fetched point by point. It pays only on big lattices (rows past SORT_BYTES) and for points in
no order (SORT_JUMPS; measured in bench/spline.py), so a mesh's vertices, in order already, are
left as they are. The order changes which point is computed when, never a point's operations.

- Locate, scalar: per axis the span s from a look-up table of bins over the domain (P&T A2.1's
  bisection had unpredictable branches). A bin lying inside one span gives s with one load; a
  point within 1e-6 of a bin's edge, or in a bin that a knot cuts, takes a short scan instead
  (rare, and exact at knots: s with knots[s] <= u < knots[s + 1], the last span at the end).
- Basis and contraction, four-wide SIMD (`_point`, an LLVM intrinsic: numba leaves LLVM's SLP
  vectoriser off, so the 4-lane code is written as LLVM vector IR). The M values N_{s-p+r,p}(u)
  are the span's polynomials in x = (u - knots[s]) / (knots[s + 1] - knots[s]) in [0, 1],
  one <4 x double> Horner's rule over the span's power-basis coefficients (its Bezier extraction
  times the Bernstein-to-power matrix; Cox-de Boor, A2.2, up to rounding). The lattice is stored
  with a fourth, zero coordinate, so a control point is one vector; the 4 x 4 x 4 window is
  contracted separably in registers: w first, then v, then u,

      x_ab = sum_c Nw[c] P_abc,   y_a = sum_b Nv[b] x_ab,   F = sum_a Nu[a] y_a,

  each sum one fused multiply-add per term in the written order (llvm.fma, no reassociation).
  The Jacobian reuses x_ab and y_a:

      dF/du = sum_a dNu[a] y_a,   dF/dv = sum_a Nu[a] sum_b dNv[b] x_ab,
      dF/dw = sum_a Nu[a] sum_b Nv[b] sum_c dNw[c] P_abc.

A point's bits depend on nothing but the point: not its batch, block, thread or neighbours, and
F is the same with and without the Jacobian. Nothing here has fast-math flags: the previous
kernel's (reassociation) let LLVM vectorise its sums one way when a process compiled the kernel
and another when it loaded it from numba's cache, so a scene's .inc files differed in their last
digits between the first compile after a cache wipe and later ones. No BLAS, so OpenBLAS
threading cannot slow the kernel down.

Axis tables (built by trivariate._axis_tables; a = 0, 1, 2 for u, v, w; s a span index):
    knots[a, :]        knot vector, padded at the end with its last value
    coef[a, s, j, r]   N_{s-p+r,p}(u) = sum_j coef[a, s, j, r] x^j   (lanes r; zero for r > p)
    dcoef[a, s, j, r]  dN_{s-p+r,p}/du = sum_j dcoef[a, s, j, r] x^j (1/h folded in)
    inv_h[a, s]        1 / (knots[s + 1] - knots[s])
    lut[a, g]          span of bin g when the bin lies inside it, else -1 - (span of its left end)
    ints[a] = (degree, n_ctrl, n_bins)
    reals[a] = (domain start, bins per unit parameter, domain end, tolerance outside it)
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import boolean, float64, int64, njit, prange, types
from numba.extending import intrinsic

#: Points per block: one thread's unit of work, and the size below which no thread is woken.
BLOCK = 2048
#: Basis functions per axis: the kernel serves every degree up to M - 1 = 3.
M = 4
#: Sorting a block's points by u span pays (measured: bench/spline.py's sort rows) only where
#: the lattice's rows leave the core's cache and the points jump about: with more than
#: SORT_JUMPS of a block's points more than one u span from the point before, on rows of at
#: least SORT_BYTES (F alone) or SORT_BYTES_JAC bytes (F and J, whose gather back costs more).
SORT_JUMPS = 0.8
SORT_BYTES = 192 << 10
SORT_BYTES_JAC = 384 << 10
#: A point this close to a bin's edge (in bins) is located by the scan, not the table.
EDGE = 1e-6

#: evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac) -> bad
_SIG_EVAL = int64(float64[:, :, :, ::1], float64[:, ::1], float64[:, :, :, ::1],
                  float64[:, :, :, ::1], int64[:, ::1], int64[:, ::1], float64[:, ::1],
                  float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, :, ::1], boolean,
                  int64)

# ---- the 4-lane part, as LLVM IR ---------------------------------------------------------------

_F64 = ir.DoubleType()
_V4 = ir.VectorType(_F64, M)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)


def _fma_fn(module):
    """llvm.fma.v4f64, declared once per module."""
    fn = module.globals.get("llvm.fma.v4f64")
    if fn is None:
        fn = ir.Function(module, ir.FunctionType(_V4, [_V4, _V4, _V4]), name="llvm.fma.v4f64")
    return fn


def _splat(builder, vec, lane: int):
    """<vec[lane] x 4>."""
    mask = ir.Constant(ir.VectorType(_I32, M), [lane] * M)
    return builder.shuffle_vector(vec, ir.Constant(_V4, ir.Undefined), mask)


def _load4(builder, base, offset):
    """<4 x double> at base + offset doubles (base a double*, offset an i64 value or int)."""
    offset = ir.Constant(_I64, offset) if isinstance(offset, int) else offset
    ptr = builder.bitcast(builder.gep(base, [offset]), _V4.as_pointer())
    return builder.load(ptr, align=8)


def _horner(builder, fma, addr, x):
    """<N_0 .. N_3>: the (M, M) coefficients at address addr (row j, lane r), Horner in x."""
    base = builder.inttoptr(addr, _F64.as_pointer())
    xs = _splat(builder, builder.insert_element(ir.Constant(_V4, ir.Undefined), x,
                                               ir.Constant(_I32, 0)), 0)
    acc = _load4(builder, base, (M - 1) * M)
    for j in range(M - 2, -1, -1):
        acc = builder.call(fma, [acc, xs, _load4(builder, base, j * M)])
    return acc


def _sum(builder, fma, weights, vectors):
    """sum_i weights[i] * vectors[i], one fma per term after the first product, in order."""
    acc = builder.fmul(weights[0], vectors[0])
    for w, v in zip(weights[1:], vectors[1:], strict=True):
        acc = builder.call(fma, [w, v, acc])
    return acc


def _store3(builder, vec, addr, offsets):
    """Lanes 0, 1, 2 of vec to the doubles at addr + offsets."""
    base = builder.inttoptr(addr, _F64.as_pointer())
    for lane, offset in enumerate(offsets):
        value = builder.extract_element(vec, ir.Constant(_I32, lane))
        builder.store(value, builder.gep(base, [ir.Constant(_I64, offset)]), align=8)


class _Chain:
    """sum_i w_i v_i as a chain of fmas in the order the terms are added (the first a product).

    eager emits each term's fma as it is added; otherwise all of them when the value is asked
    for. The operations are the same either way; what differs is how many vectors the IR keeps
    live, and so LLVM's schedule: F alone runs faster with whole chains, F with J (twice the
    vectors) with eager ones, which keep it from spilling the 16 x_ab and their dw."""

    def __init__(self, builder, fma, eager: bool):
        self.builder, self.fma, self.eager = builder, fma, eager
        self.acc, self.terms = None, []

    def add(self, weight, vector):
        if not self.eager:
            self.terms.append((weight, vector))
        elif self.acc is None:
            self.acc = self.builder.fmul(weight, vector)
        else:
            self.acc = self.builder.call(self.fma, [weight, vector, self.acc])

    def value(self):
        if not self.eager:
            weights, vectors = zip(*self.terms, strict=True)
            return _sum(self.builder, self.fma, weights, vectors)
        return self.acc


def _contract_ir(builder, args, with_jac: bool):
    """The basis, the separable 4 x 4 x 4 contraction and the stores of one point (module doc);
    the operations and their order do not depend on _Chain's eagerness."""
    base, sa, sb, cu, cv, cw, du, dv, dw, xu, xv, xw, out, jac = args
    fma = _fma_fn(builder.module)
    rows = builder.inttoptr(base, _F64.as_pointer())
    N = [[_splat(builder, _horner(builder, fma, c, x), r) for r in range(M)]
         for c, x in ((cu, xu), (cv, xv), (cw, xw))]
    if with_jac:
        D = [[_splat(builder, _horner(builder, fma, d, x), r) for r in range(M)]
             for d, x in ((du, xu), (dv, xv), (dw, xw))]
    n_out = 4 if with_jac else 1  # F, dF/du, dF/dv, dF/dw
    F = [_Chain(builder, fma, with_jac) for _ in range(n_out)]
    for a in range(M):
        y = [_Chain(builder, fma, with_jac) for _ in range(max(n_out - 1, 1))]  # y_a, dv, dw
        for b in range(M):
            corner = builder.add(builder.mul(sa, ir.Constant(_I64, a)),
                                 builder.mul(sb, ir.Constant(_I64, b)))
            points = [_load4(builder, rows, builder.add(corner, ir.Constant(_I64, M * c)))
                      for c in range(M)]
            x = _sum(builder, fma, N[2], points)
            y[0].add(N[1][b], x)
            if with_jac:
                y[1].add(D[1][b], x)
                y[2].add(N[1][b], _sum(builder, fma, D[2], points))
        ya = y[0].value()
        F[0].add(N[0][a], ya)
        if with_jac:
            F[1].add(D[0][a], ya)
            F[2].add(N[0][a], y[1].value())
            F[3].add(N[0][a], y[2].value())
    _store3(builder, F[0].value(), out, (0, 1, 2))
    if with_jac:
        for axis in range(3):
            _store3(builder, F[1 + axis].value(), jac, (axis, 3 + axis, 6 + axis))


def _point_intrinsic(with_jac: bool):
    """_point(base, sa, sb, cu, cv, cw, du, dv, dw, xu, xv, xw, out, jac): F (and J) of one point.

    base: address of the window's first control point rows[i0, j0, k0]; sa, sb: the rows' strides
    along u and v in doubles (along w a point is M doubles on); cu..dw: addresses of the three
    spans' (M, M) coefficient blocks of N and dN; xu, xv, xw: local coordinates; out: address
    of F's 3 doubles; jac: of J's 3 x 3 (row d, column axis), unused without the Jacobian.
    """
    def _point(typingctx, base, sa, sb, cu, cv, cw, du, dv, dw, xu, xv, xw, out, jac):
        sig = types.void(*([types.int64] * 9 + [types.float64] * 3 + [types.int64] * 2))

        def codegen(context, builder, signature, args):
            _contract_ir(builder, args, with_jac)
            return context.get_dummy_value()

        return sig, codegen

    _point.__name__ = "_point_fj" if with_jac else "_point_f"
    return intrinsic(_point)


_point_f = _point_intrinsic(False)
_point_fj = _point_intrinsic(True)

# ---- the scalar part ---------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _locate(u, t, lut, p, n_ctrl, n_bins, lo, scale, hi, tol):
    """(span s, u - t[s], inside): u clamped onto the domain (its start if it lies outside by
    more than tol, or is NaN); t[s] <= u < t[s + 1], the right end in the last span n_ctrl - 1."""
    inside = (u >= lo - tol) & (u <= hi + tol)
    u = min(max(u, lo), hi) if inside else lo
    r = (u - lo) * scale
    g = min(max(int(r), 0), n_bins - 1)
    f = r - g
    s = lut[g]
    if not ((s >= 0) & (f > EDGE) & (f < 1.0 - EDGE)):
        s = max(s, -1 - s)
        while s < n_ctrl - 1 and t[s + 1] <= u:
            s += 1
        while s > p and t[s] > u:
            s -= 1
    return s, u - t[s], inside


@njit(cache=True, inline="always")
def _axis(knots, lut, inv_h, ints, reals, a):
    """Axis a's tables, unpacked once per block: (t, lut, inv_h, p, n_ctrl, n_bins, lo, scale,
    hi, tol)."""
    return (knots[a], lut[a], inv_h[a], ints[a, 0], ints[a, 1], ints[a, 2], reals[a, 0],
            reals[a, 1], reals[a, 2], reals[a, 3])


@njit(cache=True, inline="always")
def _span(u, ax):
    """(span, local coordinate x in [0, 1], inside) of u on axis ax (_axis's tuple)."""
    s, off, inside = _locate(u, ax[0], ax[1], ax[3], ax[4], ax[5], ax[6], ax[7], ax[8], ax[9])
    return s, off * ax[2][s], inside


@njit(cache=True, inline="always")
def _contract(r_at, sa, sb, c, d, win, xs, i, o, j, with_jac):
    """F (and J) of the point whose window is win[i], xs[i], into o and j (addresses)."""
    base = r_at + 8 * win[i, 0]
    if with_jac:
        _point_fj(base, sa, sb, c + win[i, 1], c + win[i, 2], c + win[i, 3], d + win[i, 1],
                  d + win[i, 2], d + win[i, 3], xs[i, 0], xs[i, 1], xs[i, 2], o, j)
    else:
        _point_f(base, sa, sb, c + win[i, 1], c + win[i, 2], c + win[i, 3], 0, 0, 0,
                 xs[i, 0], xs[i, 1], xs[i, 2], o, 0)


@njit(cache=True)
def _by_span(key, n_keys):
    """(order, rank), (n,) int64 each: order lists the indices of key (n,) in [0, n_keys) by
    ascending key, stable (a counting sort: one histogram, one scatter); rank[order[k]] = k."""
    count = np.zeros(n_keys + 1, dtype=np.int64)
    for i in range(key.size):
        count[key[i] + 1] += 1
    for k in range(n_keys):
        count[k + 1] += count[k]
    order = np.empty(key.size, dtype=np.int64)
    rank = np.empty(key.size, dtype=np.int64)
    for i in range(key.size):
        r = count[key[i]]
        order[r] = i
        rank[i] = r
        count[key[i]] = r + 1
    return order, rank


@njit(cache=True)
def _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac,
                sort, start, stop):
    """F (and J) at points start..stop; returns how many lie outside the domain.

    Two passes: locate every point (its window and local coordinates), then contract them, in
    order of their u span when sort is 1 (or 2, and the points jump between u spans)."""
    ax0 = _axis(knots, lut, inv_h, ints, reals, 0)
    ax1 = _axis(knots, lut, inv_h, ints, reals, 1)
    ax2 = _axis(knots, lut, inv_h, ints, reals, 2)
    sa, sb, sc = rows.strides[0] // 8, rows.strides[1] // 8, rows.strides[2] // 8
    c_axis, c_span = coef.strides[0], coef.strides[1]
    n = stop - start
    win = np.empty((n, 4), dtype=np.int64)
    xs = np.empty((n, 3))
    key = np.empty(n, dtype=np.int64)
    bad = 0
    jumps = 0
    prev = -1
    for i in range(n):
        su, xu, ok_u = _span(uvw[start + i, 0], ax0)
        sv, xv, ok_v = _span(uvw[start + i, 1], ax1)
        sw, xw, ok_w = _span(uvw[start + i, 2], ax2)
        bad += not (ok_u & ok_v & ok_w)
        win[i, 0] = (su - ax0[3]) * sa + (sv - ax1[3]) * sb + (sw - ax2[3]) * sc
        win[i, 1] = su * c_span
        win[i, 2] = c_axis + sv * c_span
        win[i, 3] = 2 * c_axis + sw * c_span
        xs[i, 0], xs[i, 1], xs[i, 2] = xu, xv, xw
        key[i] = su - ax0[3]
        jumps += abs(su - prev) > 1
        prev = su
    r_at, c, d = rows.ctypes.data, coef.ctypes.data, dcoef.ctypes.data
    o, j = out.ctypes.data + 24 * start, jac.ctypes.data + 72 * start
    if not (sort == 1 or (sort == 2 and jumps > SORT_JUMPS * n)):
        for i in range(n):
            _contract(r_at, sa, sb, c, d, win, xs, i, o + 24 * i, j + 72 * i, with_jac)
        return bad
    # in order of u span: the windows and coordinates are permuted into that order and the
    # results written in it (tight passes whose loads are independent; the contraction's own
    # loop then reads and writes sequentially: scattered accesses there measured slower than
    # the sort gained) and gathered back into the points' order
    order, rank = _by_span(key, ax0[4] - ax0[3])
    win_s = np.empty_like(win)
    xs_s = np.empty_like(xs)
    for k in range(n):
        q = order[k]
        for e in range(4):
            win_s[k, e] = win[q, e]
        for e in range(3):
            xs_s[k, e] = xs[q, e]
    out_s = np.empty((n, 3))
    jac_s = np.empty((n if with_jac else 0, 3, 3))
    o_s, j_s = out_s.ctypes.data, jac_s.ctypes.data
    for k in range(n):
        _contract(r_at, sa, sb, c, d, win_s, xs_s, k, o_s + 24 * k, j_s + 72 * k, with_jac)
    for i in range(n):
        r = rank[i]
        for e in range(3):
            out[start + i, e] = out_s[r, e]
        if with_jac:
            for e in range(3):
                for f in range(3):
                    jac[start + i, e, f] = jac_s[r, e, f]
    return bad


@njit(_SIG_EVAL, parallel=True, cache=True)
def evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac, sort):
    """Fill out (n, 3) with F(uvw) and, if with_jac, jac (n, 3, 3) with [dF/du dF/dv dF/dw].

    Parameters within the tolerance of the domain are clamped onto it; returns the number of
    points outside (their outputs are F on the domain's faces, for the caller to discard).
    rows: the zero-padded lattice (nu + M - 1 - pu, nv + M - 1 - pv, nw + M - 1 - pw, M), its
    fourth coordinate zero. sort: 0 visit the points in their order, 1 by u span in each block,
    2 by u span in the blocks where they jump between spans. One block runs on the calling
    thread; more are spread over the pool. The order changes no bit of any point's result.
    """
    n = uvw.shape[0]
    if n <= BLOCK:
        return _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac,
                           with_jac, sort, 0, n)
    n_blocks = (n + BLOCK - 1) // BLOCK
    bad = 0
    for blk in prange(n_blocks):
        start = blk * BLOCK
        bad += _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac,
                           with_jac, sort, start, min(n, start + BLOCK))
    return bad


def sort_mode(rows, with_jac: bool) -> int:
    """evaluate's sort argument for a lattice's padded rows: 2 (sort the blocks whose points
    jump about) where the rows are big enough for sorting to pay, else 0."""
    return 2 if rows.nbytes >= (SORT_BYTES_JAC if with_jac else SORT_BYTES) else 0


def supports(degrees) -> bool:
    """Whether the compiled kernel serves this degree triple (each degree < M)."""
    return max(degrees) < M
