"""Clearance: the contact surface S never cuts into the terrain.

This step runs for every placement, with or without springs, after the contact surface is fitted
(and relaxed): a fitted B-spline cuts the corners of the data it approximates (a stair nose, a
bump's crest) and can dip into the terrain between its samples.

Control points move along their outward directions (the terrain normal under them, not the
camera ray: part of the terrain under a model may be hidden from the camera, and a move toward
the eye from the far side of a bump goes into the bump). S is sampled `density` times per
control point in each direction (finer, up to 16 times, when the tolerance needs it) and every
sample is probed along its outward line (Raycaster.offset_bounds). For the samples inside the
terrain by delta > tolerance / 4 (the deepest in each half knot span: its neighbours ask for
nearly the same), the lifts x >= 0 are the smallest move of the surface that clears them:

    min |B x|^2   subject to   (B x)_s >= delta_s + tolerance / 2   at the dipping samples s,
                               0 <= x <= cap,                   B[s, ij] = N_i(u_s) N_j(v_s),

a convex quadratic programme over the control points the dipping samples touch, solved by the
interior-point method of the springs stage (springs_solve.interior_minimum: banded Cholesky,
a few dozen iterations). A least-squares fit of the dips (the scheme before) lifted whole treads
with a stair nose: the samples that do not dip could only be weighted, not held, and every
round lifted the nose's neighbours further. The rows the springs laid straight across the
strip (`straight`) lift and tilt as lines, so a stiff tube keeps its round cross-section.
Rounds repeat (the probes are re-shot: the terrain is not linear) while samples still dip,
keeping the best net if a round makes things worse.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property, lru_cache

import numpy as np
from scipy.sparse import csr_matrix, identity, vstack

from ..geometry.ops import normalize
from ..jit import njit
from ..raycast import Raycaster
from ..spline.basis import basis_matrix
from .springs_solve import interior_minimum

_DAMPING = 1e-6  # of the largest diagonal of B^T B: a tie-breaker for the control points


def _sample_counts(ctrl: np.ndarray, tolerance: float, density: int) -> tuple[int, int]:
    """Samples along u and v: a convex terrain corner can poke into the surface between two
    samples by about half their spacing times the bend, so the spacing follows the tolerance."""
    nu, nv, _ = ctrl.shape
    length_u = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max())
    length_v = float(np.linalg.norm(np.diff(ctrl, axis=1), axis=-1).sum(axis=1).max())
    count_u = int(np.clip(np.ceil(length_u / (4.0 * tolerance + 1e-300)), density * nu, 16 * nu))
    count_v = int(np.clip(np.ceil(length_v / (4.0 * tolerance + 1e-300)), density * nv, 16 * nv))
    return count_u, count_v


@njit(cache=True)
def _kron_rows(a_ptr, a_idx, a_val, b_ptr, b_idx, b_val, b_cols):
    """(indptr, indices, data) of kron(A, B) for A (m, n) and B (p, b_cols) CSR with sorted
    rows: row i * p + k holds A[i, j] * B[k, l] at column j * b_cols + l, by j then l, as
    scipy's `kron(A, B, format="csr")` lays it out (a product that is 0 kept, as it keeps it),
    in one pass instead of scipy's COO triples and their sort (18 ms for a 37k-sample grid)."""
    m, p = len(a_ptr) - 1, len(b_ptr) - 1
    indptr = np.zeros(m * p + 1, dtype=np.int64)
    for i in range(m):
        for k in range(p):
            r = i * p + k
            indptr[r + 1] = indptr[r] + (a_ptr[i + 1] - a_ptr[i]) * (b_ptr[k + 1] - b_ptr[k])
    indices = np.empty(indptr[-1], dtype=np.int64)
    data = np.empty(indptr[-1])
    for i in range(m):
        for k in range(p):
            at = indptr[i * p + k]
            for ja in range(a_ptr[i], a_ptr[i + 1]):
                for lb in range(b_ptr[k], b_ptr[k + 1]):
                    indices[at] = a_idx[ja] * b_cols + b_idx[lb]
                    data[at] = a_val[ja] * b_val[lb]
                    at += 1
    return indptr, indices, data


def kron_csr(A: csr_matrix, B: csr_matrix) -> csr_matrix:
    """scipy's `kron(A, B, format="csr")` for A, B CSR with sorted indices: the same arrays
    (canonical: sorted, no duplicates), from _kron_rows."""
    indptr, indices, data = _kron_rows(A.indptr, A.indices, A.data, B.indptr, B.indices, B.data,
                                       B.shape[1])
    out = csr_matrix((data, indices, indptr), shape=(A.shape[0] * B.shape[0], A.shape[1] * B.shape[1]))
    out.has_canonical_format = True  # sorted rows times sorted rows, by column
    return out


@njit(cache=True)
def _rows_times(indptr, indices, data, X):
    """(m, k) C @ X for C (m, n) CSR and X (n, k): each row's entries in their stored order
    from 0, the sums of scipy's csr_matvecs (so the same bits), without its (m, k) zeros and
    Python call."""
    m, k = len(indptr) - 1, X.shape[1]
    out = np.zeros((m, k))
    for i in range(m):
        for jj in range(indptr[i], indptr[i + 1]):
            a, j = data[jj], indices[jj]
            for c in range(k):
                out[i, c] += a * X[j, c]
    return out


class _Samples:
    """S's sample matrix B (CSR, row a * count_v + b, column i * nv + j) and what the lifts
    read of it, each made on first use and kept: B^T B and B as CSC (a placement whose surface
    clears the terrain in the first round needs neither: teapot_snake's three, 60 ms)."""

    def __init__(self, B: csr_matrix):
        self.B = B

    def at(self, net: np.ndarray) -> np.ndarray:
        """(count_u * count_v, 3) B @ net for net (nu, nv, 3): S's samples (or any field on the
        net at them), scipy's floats."""
        B = self.B
        return _rows_times(B.indptr, B.indices, B.data,
                           np.ascontiguousarray(net, dtype=np.float64).reshape(-1, 3))

    @cached_property
    def gram(self) -> csr_matrix:
        return (self.B.T @ self.B).tocsr()

    @cached_property
    def by_column(self):
        """B as CSC: the samples a set of control points acts on, without slicing B's columns
        (which walks all of B)."""
        return self.B.tocsc()


@lru_cache(maxsize=8)
def _sampling(knots_u: bytes, knots_v: bytes, pu: int, pv: int, count_u: int,
              count_v: int) -> _Samples:
    """S's samples on the count_u x count_v grid from its net (_Samples). Cached by value: an
    animation's frames and copies place on the same knots (ant_row: the gram product was a
    third of the clearance stage). B's CSR has sorted indices, so no later use rewrites the
    shared matrices in place."""
    Bu = basis_matrix(np.frombuffer(knots_u), pu, np.linspace(0.0, 1.0, count_u))
    Bv = basis_matrix(np.frombuffer(knots_v), pv, np.linspace(0.0, 1.0, count_v))
    return _Samples(kron_csr(csr_matrix(Bu), csr_matrix(Bv)))


def _row_lifts(nu: int, nv: int, straight: np.ndarray) -> csr_matrix:
    """T (nu nv, n): the control points' lifts x = T y from the unknowns y. A row across the
    strip that is straight (`straight` (nu,) bool) has two, its lift a_i and tilt b_i, x_ij =
    a_i + b_i t_j with t_j from -1 to 1 across: moved along its outward direction (one per row)
    it stays straight and keeps its width (lifting one edge of a stiff tube over a stair nose
    alone bent its cross-section by up to 47%). Every other control point has its own lift."""
    t = np.linspace(-1.0, 1.0, nv)
    rows, cols, vals, n = [], [], [], 0
    for i in range(nu):  # a loop over the rows of the net (a few dozen), not over points
        point = i * nv + np.arange(nv)
        if straight[i]:
            rows += [point, point]
            cols += [np.full(nv, n), np.full(nv, n + 1)]
            vals += [np.ones(nv), t]
            n += 2
        else:
            rows.append(point)
            cols.append(n + np.arange(nv))
            vals.append(np.ones(nv))
            n += nv
    return csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nu * nv, n))


def _lifts(samples: _Samples, rows: np.ndarray, target: np.ndarray, cap: float,
           tolerance: float, T: csr_matrix, tilting: np.ndarray, room: np.ndarray) -> np.ndarray:
    """(n,) lifts of the control points: the smallest move of S (|B x|^2 over all its samples)
    that raises the dipping samples `rows` by at least `target` (m,), with x = T y
    (_row_lifts: straight rows lift and tilt as a whole) and the unknowns y within +-cap.
    A control point's lift is >= 0, except on a row that may tilt (`tilting` (n,) bool): there
    the samples it acts on may go down by the tolerance or half their room (room (s,): the
    terrain's distance below each sample along its line, 0 inside, inf past the tolerance), so
    a row touching with one edge tilts about its axis rather than from its other edge (which
    lifted a stiff tube's straight belly line over a stair nose by 2.2% of h).

    samples: B, B^T B and B as CSC (_Samples); only the unknowns the dipping samples touch
    move."""
    B, gram = samples.B, samples.gram
    # scipy's products leave a row's indices unsorted, and the solver's sums would then run in
    # another order than over B's own rows: sorted, a net with no straight rows gets the bits
    # it got from the control points alone
    Br = (B[rows] @ T).tocsr()
    Br.sort_indices()
    cols = np.unique(Br.indices)
    n = len(cols)
    Tc = T[:, cols]
    points = np.unique(Tc.tocsr().nonzero()[0])
    Tc = Tc[points].tocsr()
    Tc.sort_indices()
    H = (Tc.T @ gram[points][:, points] @ Tc).tocsr()
    H.sort_indices()
    H = (H + _DAMPING * float(H.diagonal().max()) * identity(n, format="csr")).tocsr()
    kept = ~tilting[points]
    # the samples a tilting control point acts on, besides the dipping ones
    near = np.setdiff1d(np.unique(samples.by_column[:, points[~kept]].indices), rows)
    constraints = vstack([Br[:, cols], (B[near] @ T)[:, cols], Tc[np.flatnonzero(kept)]], format="csr")
    bound = np.concatenate([target, -np.minimum(tolerance, 0.5 * room[near]), np.zeros(int(kept.sum()))])
    # the solver's unit of force: a typical control point's stiffness times the largest lift
    force = float(H.diagonal().mean()) * cap * n
    y, _, _ = interior_minimum(H, np.zeros(n), constraints, bound, np.ones(n, dtype=bool),
                               np.zeros(n), cap, tolerance, force, max_iter=200)
    lift = np.zeros(B.shape[1])
    lift[points] = Tc @ y
    return lift


def _deepest_per_block(rows: np.ndarray, depth: np.ndarray, count_u: int, count_v: int,
                       blocks_u: int, blocks_v: int) -> np.ndarray:
    """The deepest of the dipping samples `rows` in each of blocks_u x blocks_v blocks of the
    (count_u, count_v) sample grid (half a knot span each way): neighbouring samples give nearly
    the same constraint, and the next round's probes catch what one sample per block missed."""
    a, b = np.divmod(rows, count_v)
    block = (a * blocks_u // count_u) * blocks_v + b * blocks_v // count_v
    order = np.lexsort((-depth[rows], block))
    first = np.concatenate([[True], np.diff(block[order]) != 0])
    return np.sort(rows[order[first]])


def lift_out_of_terrain(ctrl: np.ndarray, knots_u, knots_v, pu: int, pv: int, outward: np.ndarray,
                        raycaster: Raycaster, tolerance: float, density: int = 4,
                        max_rounds: int = 30, tick: Callable[[int], None] | None = None,
                        straight: np.ndarray | None = None,
                        reach: float = np.inf) -> tuple[np.ndarray, int, float]:
    """Raise control points along `outward` until S clears the terrain within `tolerance`,
    each by no more than `reach` in all (the stage's: the model's height plus the strip's
    width), and chasing no sample deeper than that: a probe along a line nearly in the terrain's
    plane reads a depth of metres for a point a hair under a floor, and chasing it moved a
    strip 26 units, or a rug 18 units over 28 rounds.

    ctrl, outward: (nu, nv, 3), outward unit vectors out of the terrain at each control point.
    straight (nu,) bool: the rows across that lift and tilt as a whole (_row_lifts; none when
    None). Returns the new net, the number of control points raised and the largest remaining
    penetration (world units). tick(1) after each round, for progress."""
    nu, nv, _ = ctrl.shape
    straight = np.zeros(nu, dtype=bool) if straight is None else straight
    T = _row_lifts(nu, nv, straight)
    tilting = np.repeat(straight, nv)
    count_u, count_v = _sample_counts(ctrl, tolerance, density)
    samples = _sampling(np.asarray(knots_u, dtype=np.float64).tobytes(),
                        np.asarray(knots_v, dtype=np.float64).tobytes(), pu, pv, count_u, count_v)
    directions = normalize(samples.at(outward))  # S's samples are B @ the net, exactly
    flat_out = outward.reshape(-1, 3)
    raised = np.zeros(nu * nv, dtype=bool)
    total = np.zeros(nu * nv)  # each control point's move so far
    best = (np.inf, ctrl, raised)
    stalled = 0
    for _ in range(max_rounds):  # rounds of lifting, not a loop over points
        points = samples.at(ctrl)
        # > 0: inside; down to -tolerance, the room below (a tilting row's low edge may use it)
        depth = raycaster.offset_bounds(points, directions, tolerance if tilting.any() else 0.0)
        # deeper than the reach is no dip to chase: a probe along a line nearly in the terrain's
        # plane reads a point a hair under a floor metres deep (the emitted skin's own checks
        # still measure what cuts into the terrain)
        depth = np.where(depth > reach, 0.0, depth)
        penetration = float(max(0.0, np.nanmax(np.where(np.isfinite(depth), depth, 0.0))))
        if penetration < best[0]:
            best = (penetration, ctrl, raised.copy())
            stalled = 0
        else:
            stalled += 1  # a round that made it worse (a surface ringing over a cliff)
        if penetration <= tolerance or stalled >= 3:
            break
        rows = _deepest_per_block(np.flatnonzero(depth > 0.25 * tolerance), depth, count_u, count_v,
                                  2 * (nu - pu), 2 * (nv - pv))
        cap = 2.0 * penetration
        room = np.where(depth < 0, -depth, 0.0)  # -inf below the reach: room enough
        lift = _lifts(samples, rows, depth[rows] + 0.5 * tolerance, cap, tolerance, T, tilting,
                      room)
        lift = np.clip(lift, np.where(tilting, -cap, 0.0), cap)
        lift = np.clip(total + lift, -reach, reach) - total  # no farther than the reach in all
        total += lift
        raised |= np.abs(lift) > 1e-12
        ctrl = ctrl + (lift[:, None] * flat_out).reshape(nu, nv, 3)
        if tick:
            tick(1)
    penetration, ctrl, raised = best
    return ctrl, int(raised.sum()), penetration


def straight_rows(ctrl: np.ndarray, height: float) -> np.ndarray:
    """(nu,) bool: the rows across the net (nu, nv, 3) whose control points lie within 2% of h
    of the line through the row's ends (springs_rows.rest_across's measure of a straight row)."""
    ends = ctrl[:, -1] - ctrl[:, 0]
    chord = normalize(ends)
    offset = ctrl - ctrl[:, :1]
    off_line = offset - np.einsum("ijd,id->ij", offset, chord)[:, :, None] * chord[:, None]
    return np.linalg.norm(off_line, axis=2).max(axis=1) <= 0.02 * height


def outward_at_control_points(grid_u: np.ndarray, grid_normals: np.ndarray, knots_u, pu: int,
                              nv: int) -> np.ndarray:
    """(nu, nv, 3) the contact grid's route normals (nu_s, 3) at each control point's Greville
    parameter along u (the same across the strip)."""
    from ..spline.knots import greville

    g = greville(knots_u, pu)
    normals = np.stack([np.interp(g, grid_u, grid_normals[:, k]) for k in range(3)], axis=1)
    return np.broadcast_to(normalize(normals)[:, None, :], (len(g), nv, 3)).copy()
