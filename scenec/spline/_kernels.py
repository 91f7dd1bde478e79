"""Compiled (numba) kernels for trivariate evaluation; private to scenec.spline.

The kernel is generic in the degree: every axis works on M = 4 basis functions, those past the
degree zero, so one compiled kernel serves every degree triple up to (3, 3, 3). The entry point
has an explicit signature and `cache=True`: it is compiled once per install (`./run setup` warms
the cache) and loaded, not compiled, by every later process. Higher degrees (the scene language
allows 5) use trivariate.trivariate_eval, the numpy evaluator.

Per point (paper Eq. (3)), in two parts:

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

from llvmlite import ir
from numba import boolean, float64, int64, njit, prange, types
from numba.extending import intrinsic

#: Points per block: one thread's unit of work, and the size below which no thread is woken.
BLOCK = 2048
#: Basis functions per axis: the kernel serves every degree up to M - 1 = 3.
M = 4
#: A point this close to a bin's edge (in bins) is located by the scan, not the table.
EDGE = 1e-6

#: evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac) -> bad
_SIG_EVAL = int64(float64[:, :, :, ::1], float64[:, ::1], float64[:, :, :, ::1],
                  float64[:, :, :, ::1], int64[:, ::1], int64[:, ::1], float64[:, ::1],
                  float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, :, ::1], boolean)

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


def _contract_ir(builder, args, with_jac: bool):
    """The basis, the separable 4 x 4 x 4 contraction and the stores of one point (module doc)."""
    base, sa, sb, cu, cv, cw, du, dv, dw, xu, xv, xw, out, jac = args
    fma = _fma_fn(builder.module)
    rows = builder.inttoptr(base, _F64.as_pointer())
    nu, nv, nw = (_horner(builder, fma, c, x) for c, x in ((cu, xu), (cv, xv), (cw, xw)))
    Nu, Nv, Nw = ([_splat(builder, n, r) for r in range(M)] for n in (nu, nv, nw))
    if with_jac:
        dNu, dNv, dNw = ([_splat(builder, _horner(builder, fma, d, x), r) for r in range(M)]
                         for d, x in ((du, xu), (dv, xv), (dw, xw)))
    ys, yvs, yws = [], [], []
    for a in range(M):
        xs, dxs = [], []
        for b in range(M):
            corner = builder.add(builder.mul(sa, ir.Constant(_I64, a)),
                                 builder.mul(sb, ir.Constant(_I64, b)))
            points = [_load4(builder, rows, builder.add(corner, ir.Constant(_I64, M * c)))
                      for c in range(M)]
            xs.append(_sum(builder, fma, Nw, points))
            if with_jac:
                dxs.append(_sum(builder, fma, dNw, points))
        ys.append(_sum(builder, fma, Nv, xs))
        if with_jac:
            yvs.append(_sum(builder, fma, dNv, xs))
            yws.append(_sum(builder, fma, Nv, dxs))
    _store3(builder, _sum(builder, fma, Nu, ys), out, (0, 1, 2))
    if with_jac:
        for axis, vec in enumerate((_sum(builder, fma, dNu, ys), _sum(builder, fma, Nu, yvs),
                                    _sum(builder, fma, Nu, yws))):
            _store3(builder, vec, jac, (axis, 3 + axis, 6 + axis))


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


@njit(cache=True)
def _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac,
                start, stop):
    """F (and J) at points start..stop; returns how many lie outside the domain."""
    t0, t1, t2 = knots[0], knots[1], knots[2]
    l0, l1, l2 = lut[0], lut[1], lut[2]
    h0, h1, h2 = inv_h[0], inv_h[1], inv_h[2]
    p0, n0, b0 = ints[0, 0], ints[0, 1], ints[0, 2]
    p1, n1, b1 = ints[1, 0], ints[1, 1], ints[1, 2]
    p2, n2, b2 = ints[2, 0], ints[2, 1], ints[2, 2]
    lo0, sc0, hi0, tol0 = reals[0, 0], reals[0, 1], reals[0, 2], reals[0, 3]
    lo1, sc1, hi1, tol1 = reals[1, 0], reals[1, 1], reals[1, 2], reals[1, 3]
    lo2, sc2, hi2, tol2 = reals[2, 0], reals[2, 1], reals[2, 2], reals[2, 3]
    rows_at = rows.ctypes.data
    sa, sb, sc = rows.strides[0] // 8, rows.strides[1] // 8, rows.strides[2] // 8
    c_at, d_at = coef.ctypes.data, dcoef.ctypes.data
    c_axis, c_span = coef.strides[0], coef.strides[1]
    out_at, jac_at = out.ctypes.data, jac.ctypes.data
    bad = 0
    for q in range(start, stop):
        su, off_u, ok_u = _locate(uvw[q, 0], t0, l0, p0, n0, b0, lo0, sc0, hi0, tol0)
        sv, off_v, ok_v = _locate(uvw[q, 1], t1, l1, p1, n1, b1, lo1, sc1, hi1, tol1)
        sw, off_w, ok_w = _locate(uvw[q, 2], t2, l2, p2, n2, b2, lo2, sc2, hi2, tol2)
        bad += not (ok_u & ok_v & ok_w)
        base = rows_at + 8 * ((su - p0) * sa + (sv - p1) * sb + (sw - p2) * sc)
        cu = su * c_span
        cv = c_axis + sv * c_span
        cw = 2 * c_axis + sw * c_span
        xu, xv, xw = off_u * h0[su], off_v * h1[sv], off_w * h2[sw]
        if with_jac:
            _point_fj(base, sa, sb, c_at + cu, c_at + cv, c_at + cw, d_at + cu, d_at + cv,
                      d_at + cw, xu, xv, xw, out_at + 24 * q, jac_at + 72 * q)
        else:
            _point_f(base, sa, sb, c_at + cu, c_at + cv, c_at + cw, 0, 0, 0, xu, xv, xw,
                     out_at + 24 * q, 0)
    return bad


@njit(_SIG_EVAL, parallel=True, cache=True)
def evaluate(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac, with_jac):
    """Fill out (n, 3) with F(uvw) and, if with_jac, jac (n, 3, 3) with [dF/du dF/dv dF/dw].

    Parameters within the tolerance of the domain are clamped onto it; returns the number of
    points outside (their outputs are F on the domain's faces, for the caller to discard).
    rows: the zero-padded lattice (nu + M - 1 - pu, nv + M - 1 - pv, nw + M - 1 - pw, M), its
    fourth coordinate zero. One block runs on the calling thread; more are spread over the pool.
    """
    n = uvw.shape[0]
    if n <= BLOCK:
        return _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac,
                           with_jac, 0, n)
    n_blocks = (n + BLOCK - 1) // BLOCK
    bad = 0
    for blk in prange(n_blocks):
        start = blk * BLOCK
        bad += _eval_block(rows, knots, coef, dcoef, lut, ints, inv_h, reals, uvw, out, jac,
                           with_jac, start, min(n, start + BLOCK))
    return bad


def supports(degrees) -> bool:
    """Whether the compiled kernel serves this degree triple (each degree < M)."""
    return max(degrees) < M
