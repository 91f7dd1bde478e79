"""Relaxation of the contact surface's control net as an elastic sheet (paper §3.2, extended).

The paper puts a mass on every control point P_ij of the contact surface S, lets it move only
along its direction V_ij (p_ij = P_ij + s_ij V_ij, one degree of freedom) and joins neighbours
by zero-rest-length springs. Kept from it: the single degree of freedom along the camera ray
(`direction ray`, the default, so the model stays where it was sketched in the image; or the
surface normal, `direction normal`), collision with the terrain along that line, the angle
threshold that marks candidate masses and the N-neighbourhood of candidates that may move.

Changed, because zero-rest-length springs on masses bound to camera rays cannot meet the issue's
list (issue 10): a first-difference spring energy sum |p_kl - p_ij|^2 is smallest when the sheet
faces the camera (for parallel rays it is the Laplacian of the depth, whose free-ended minimum
is a screen-parallel plane; for converging rays it also shrinks toward the eye), so a stiff net
flies off as a wedge, and no gravity weak enough to let it bridge holds it down. Here:

  stiffness  a plate: (D / w) sum |second difference of p|^2 / a^4 along u and along v, zero
             for any plane in any orientation, so the sheet prefers to be straight, never to
             face the camera. D / w = k^4 h^3 / 8 (h the placement's height, w the weight per
             area): with `stiffness k` a free end k * h long droops by h (a cantilever droops
             w l^4 / (8 D)); a gap of width g sags about g^4 / (9.6 k^4 h^3); 0 follows the
             terrain.
  bending    resistance to changes of curvature: (kb^6 h^5) sum |third difference of p|^2 / a^6,
             so the curvature varies over no less than about kb * h and a sheet draped over a
             step nose rounds it (no kink, no dent in the skin).
  gravity    the weight along world -y, each mass's height y = P_y + s V_y: sum max(V_y, 0) s.

All three terms are quadratic or linear in s, so the rest state is the minimum of a convex
quadratic energy E(s) = s^T H s / 2 + g^T s under the bounds lo <= s <= hi (the terrain below
along the line, from Embree probes, `Raycaster.offset_bounds`; hi a cap of the strip's length).
It is found directly, with no time steps: a primal-dual active-set method (Hintermüller, Ito and
Kunisch 2002, a semismooth Newton method) whose every iteration is one sparse LU solve
(scipy's `splu`) of H on the masses off their bounds; it ends when the active set repeats.

Locality (the paper's test): at each mass, the angle between consecutive cross products of the
vectors to its four neighbours; a mass where it exceeds `threshold` degrees is a candidate, the
masses within `neighborhood` index steps of a candidate are free and the others stay put (a
clamped edge for the free region). Rounds repeat with the candidates of the relaxed shape until
the free set stops growing.

After relaxing, `check` tests the invariants (finite, off the cap, resting on a support, never
above the highest support); when one fails the unrelaxed net is kept and the failures are
reported, so the stage can warn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import maximum_filter
from scipy.sparse.linalg import splu

from ..camera import Camera
from ..raycast import Raycaster

# the largest stiffness or bending used: beyond it the sheet is straight to rounding anyway, and
# 1e309 (inf) must not reach the solver
_LARGEST = 1e4


@dataclass(frozen=True)
class SpringSettings:
    """The `springs { … }` keys (settings.SPRINGS). stiffness and bending are multiples of the
    placement's height h, relative to the sheet's own weight (see the module docstring)."""

    stiffness: float = 4.0
    bending: float = 0.0
    neighborhood: int = 4
    threshold: float = 10.0  # degrees
    steps: int = 200  # cap on active-set iterations over all rounds


def _footprint(ctrl: np.ndarray, dirs: np.ndarray, axis: int) -> np.ndarray:
    """Spacing of consecutive masses along `axis` across their lines (the component of
    P_next - P perpendicular to the mean direction): (nu - 1, nv) or (nu, nv - 1) world units.
    It does not change as masses move along their lines (exactly for parallel lines), so it is
    the parameter of the sheet's second differences; a net fitted over a cliff packs several
    masses onto one line of sight, and with uniform differences they would read as a kink."""
    d = np.diff(ctrl, axis=axis)
    mean = dirs[:-1] + dirs[1:] if axis == 0 else dirs[:, :-1] + dirs[:, 1:]
    mean /= np.linalg.norm(mean, axis=-1, keepdims=True)
    across = d - np.einsum("ijk,ijk->ij", d, mean)[..., None] * mean
    h = np.linalg.norm(across, axis=-1)
    typical = float(h.mean()) if h.size else 1.0
    return np.maximum(h, 0.05 * max(typical, 1e-12))


def _line_operators(h: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray, np.ndarray]:
    """Second and third differences along lines of nodes with spacings h (lines, m - 1).

    Returns D2 (lines * (m - 2), lines * m), D3 (lines * (m - 3), lines * m), the footprint
    length of each D2 row (lines * (m - 2),) and of each D3 row: the non-uniform differences
    2 / (h1 + h2) ((p3 - p2) / h2 - (p2 - p1) / h1) and (D2_next - D2) / ((h1 + 2 h2 + h3) / 4)."""
    lines, m1 = h.shape
    m = m1 + 1
    node = np.arange(lines * m).reshape(lines, m)
    h1, h2 = h[:, :-1], h[:, 1:]
    mid = 0.5 * (h1 + h2)
    vals = np.stack([1 / (h1 * mid), -(1 / h1 + 1 / h2) / mid, 1 / (h2 * mid)], axis=-1)
    cols = np.stack([node[:, :-2], node[:, 1:-1], node[:, 2:]], axis=-1)
    rows = np.broadcast_to(np.arange(lines * (m - 2)).reshape(lines, m - 2, 1), cols.shape)
    D2 = sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(lines * (m - 2), lines * m))
    if m < 4:
        return D2, sp.csr_matrix((0, lines * m)), mid.ravel(), np.zeros(0)
    step = 0.5 * (mid[:, :-1] + mid[:, 1:])
    r = np.arange(lines * (m - 2)).reshape(lines, m - 2)
    first = sp.csr_matrix((np.stack([-1 / step, 1 / step], -1).ravel(),
                           (np.repeat(np.arange(lines * (m - 3)), 2),
                            np.stack([r[:, :-1], r[:, 1:]], -1).ravel())),
                          shape=(lines * (m - 3), lines * (m - 2)))
    return D2, (first @ D2).tocsr(), mid.ravel(), step.ravel()


def _operators(ctrl: np.ndarray, dirs: np.ndarray, plate: float, smooth: float
               ) -> tuple[list[tuple[sp.csr_matrix, np.ndarray]], np.ndarray]:
    """[(D, row weights)] over the flattened net (index i * nv + j), and the footprint area of
    every mass (nu * nv,): the plate and smoothing terms along u and along v, each row weighted
    by its coefficient times the area its difference stands for (a quadrature of the integral)."""
    nu, nv, _ = ctrl.shape
    index = np.arange(nu * nv).reshape(nu, nv)
    extent = []
    out = []
    for axis, size in ((0, nu), (1, nv)):  # the two lattice directions
        if size < 2:
            extent.append(np.ones((nu, nv)))
            continue
        h = _footprint(ctrl, dirs, axis)
        lines_h = h.T if axis == 0 else h  # (lines, size - 1)
        node_len = np.zeros((lines_h.shape[0], size))
        node_len[:, :-1] += 0.5 * lines_h
        node_len[:, 1:] += 0.5 * lines_h
        extent.append(node_len.T if axis == 0 else node_len)
        if size < 3:
            continue
        D2, D3, len2, len3 = _line_operators(lines_h)
        order = (index.T if axis == 0 else index).ravel()  # line-major node -> flat index
        perm = sp.csr_matrix((np.ones(nu * nv), (order, np.arange(nu * nv))), shape=(nu * nv,) * 2)
        out.append(((D2 @ perm.T).tocsr(), plate * len2, axis))
        if D3.shape[0]:
            out.append(((D3 @ perm.T).tocsr(), smooth * len3, axis))
    area = (extent[0] * extent[1]).ravel()
    other = [float(e.mean()) for e in extent]
    # a row along u stands for the width of its line across v, and the other way round
    return [(D, w * other[1 - axis]) for D, w, axis in out], area


def energy(ctrl: np.ndarray, dirs: np.ndarray, stiffness: float, bending: float, height: float
           ) -> tuple[sp.csr_matrix, np.ndarray]:
    """(H, g): E(s) = s^T H s / 2 + g^T s + const over the flattened offsets s (n,), per unit
    weight of the sheet.

    ctrl, dirs: (nu, nv, 3) P_ij and unit V_ij. Each term |D p|^2 / 2 with p = P + diag(V) s
    contributes sum_c J_c^T W J_c (J_c = D diag(V_c), W its row weights) to H and
    sum_c J_c^T W D P_c to g; gravity adds each mass's footprint area times max(V_y, 0)."""
    nu, nv, _ = ctrl.shape
    n = nu * nv
    k = min(float(stiffness), _LARGEST)
    kb = min(float(bending), _LARGEST)
    plate = k**4 * height**3 / 8.0
    smooth = kb**6 * height**5
    P, V = ctrl.reshape(n, 3), dirs.reshape(n, 3)
    terms, area = _operators(ctrl, dirs, plate, smooth)
    H = sp.csr_matrix((n, n))
    g = area * np.maximum(V[:, 1], 0.0)
    for D, w in terms:
        if not np.any(w > 0):
            continue
        W = sp.diags(w)
        for c in range(3):  # the three coordinates
            J = D @ sp.diags(V[:, c])
            H = H + J.T @ W @ J
            g = g + J.T @ (w * (D @ P[:, c]))
    return H.tocsr(), g


def _candidates(p: np.ndarray, threshold_deg: float) -> np.ndarray:
    """(nu, nv) bool, the paper's test: angles between consecutive cross products of the vectors
    from each mass to its four neighbours exceed the threshold."""
    nu, nv, _ = p.shape
    pad = np.pad(p, ((1, 1), (1, 1), (0, 0)), mode="edge")
    centre = pad[1:-1, 1:-1]
    around = [pad[2:, 1:-1], pad[1:-1, 2:], pad[:-2, 1:-1], pad[1:-1, :-2]]  # +u +v -u -v
    vecs = [q - centre for q in around]
    crosses = [np.cross(vecs[i], vecs[(i + 1) % 4]) for i in range(4)]
    worst = np.zeros((nu, nv))
    for i in range(4):  # the four consecutive pairs
        a, b = crosses[i], crosses[(i + 1) % 4]
        na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
        ok = (na > 1e-15) & (nb > 1e-15)
        cos = np.einsum("ijk,ijk->ij", a, b) / np.where(ok, na * nb, 1.0)
        angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        worst = np.maximum(worst, np.where(ok, angle, 0.0))
    return worst > threshold_deg


def bounded_minimum(H: sp.csr_matrix, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                    free: np.ndarray, s: np.ndarray, max_iter: int) -> tuple[np.ndarray, int, bool]:
    """min s^T H s / 2 + g^T s over lo <= s <= hi on the `free` entries; the others keep s.

    H (n, n) symmetric positive definite on the free entries; g, lo, hi, s (n,) float; free (n,)
    bool. The primal-dual active-set method: with mu = H s + g (the multiplier of the active
    bound), a mass is held at lo where mu - c (s - lo) > 0 and at hi where c (s - hi) - mu > 0,
    c = diag(H); the others solve H_II s_I = -(g_I + H_IB s_B). Returns (s, iterations, converged)."""
    s = s.copy()
    c = H.diagonal()
    at_lo, at_hi = free.copy(), np.zeros_like(free)  # start on the terrain
    seen: set[bytes] = set()
    for iteration in range(1, max_iter + 1):  # active-set iterations, a handful
        s = np.where(free & at_lo, lo, np.where(free & at_hi, hi, s))
        inner = free & ~at_lo & ~at_hi
        if inner.any():
            index, held = np.flatnonzero(inner), np.flatnonzero(~inner)
            block = H[index][:, index].tocsc()
            rhs = -(g[index] + H[index][:, held] @ s[held])
            s[index] = splu(block, permc_spec="COLAMD").solve(rhs)
        mu = H @ s + g
        # a violation or a pressure below rounding does not move a mass between the sets, or the
        # iteration can cycle on masses that only just touch
        tol_mu = 1e-9 * (np.abs(g).max() + 1e-300)
        new_lo = free & (mu - c * (s - lo) > tol_mu)
        new_hi = free & ~new_lo & (c * (s - hi) - mu > tol_mu)
        if np.array_equal(new_lo, at_lo) and np.array_equal(new_hi, at_hi):
            return s, iteration, True
        key = np.packbits(np.concatenate([new_lo, new_hi])).tobytes()
        if key in seen:  # a cycle: keep the best of what it visits
            return np.clip(s, lo, hi), iteration, False
        seen.add(key)
        at_lo, at_hi = new_lo, new_hi
    return np.clip(s, lo, hi), max_iter, False


def check(ctrl: np.ndarray, relaxed: np.ndarray, s: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          free: np.ndarray, converged: bool, tol: float, rise: float) -> tuple[list[str], list[str]]:
    """(held, failed): names of the invariants the relaxed net keeps and breaks.

    ctrl, relaxed (nu, nv, 3); s, lo, hi, free (nu, nv); tol: world units of contact; rise: how far
    (world units) a mass may rise above the highest mass resting on the terrain (a plate lifts a
    little behind an edge it hangs over; the issue allows 2% of the height)."""
    contact = free & (s - lo <= tol)
    tests = {"finite": bool(np.isfinite(relaxed).all())}
    tests["stays near the terrain"] = tests["finite"] and bool((s[free] < hi[free] - tol).all())
    tests["rests on a support"] = not free.any() or bool(contact.any() or (~free).any())
    if contact.any() or (~free).any():
        support = relaxed[..., 1][contact | ~free].max()
        tests["never above its highest support"] = bool((relaxed[..., 1][free] <= support + rise).all())
    else:
        tests["never above its highest support"] = False
    tests["solver converged"] = converged
    held = [name for name, ok in tests.items() if ok]
    return held, [name for name, ok in tests.items() if not ok]


def relax(ctrl: np.ndarray, dirs: np.ndarray, raycaster: Raycaster, settings: SpringSettings,
          height: float) -> tuple[np.ndarray, dict]:
    """The relaxed control net and a report; the unrelaxed net where an invariant fails.

    ctrl: (nu, nv, 3) control points P_ij; dirs: (nu, nv, 3) unit directions V_ij; height: the
    placement's h, the unit of stiffness and bending. The report has iterations, rounds,
    converged (all invariants held), candidates, moved (masses off their start), held and
    failed (lists of invariant names)."""
    nu, nv, _ = ctrl.shape
    length = max(float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max()) if nu > 1 else 1.0,
                 1e-9)
    H, g = energy(ctrl, dirs, settings.stiffness, settings.bending, height)
    diagonal = H.diagonal()
    # a mass whose line is level carries no weight and, far from the others, no stiffness
    H = (H + sp.diags(1e-12 * max(float(diagonal.max()), 1.0) + 1e-9 * (diagonal == 0))).tocsr()
    bound = raycaster.offset_bounds(ctrl.reshape(-1, 3), dirs.reshape(-1, 3)).reshape(nu, nv)
    # nothing below along the line (past the terrain's edge): a mass may not fall past its start
    lo = np.where(np.isfinite(bound), bound, 0.0)
    start = np.maximum(lo, 0.0)
    hi = start + length
    s = start.ravel().copy()
    candidates = _candidates(ctrl, settings.threshold)
    free = maximum_filter(candidates, size=2 * settings.neighborhood + 1, mode="constant")
    iterations = rounds = 0
    solved = True
    while free.any() and iterations < settings.steps:  # rounds: the free set only grows
        rounds += 1
        s, used, solved = bounded_minimum(H, g, lo.ravel(), hi.ravel(), free.ravel(), s,
                                          settings.steps - iterations)
        iterations += used
        relaxed = ctrl + s.reshape(nu, nv)[..., None] * dirs
        grown = free | maximum_filter(_candidates(relaxed, settings.threshold),
                                      size=2 * settings.neighborhood + 1, mode="constant")
        if not solved or np.array_equal(grown, free):
            break
        free = grown
    s = s.reshape(nu, nv)
    relaxed = ctrl + s[..., None] * dirs
    held, failed = check(ctrl, relaxed, s, lo, hi, free, solved, 1e-6 * length + 1e-9, 0.02 * height)
    report = {"iterations": iterations, "rounds": rounds, "converged": not failed,
              "candidates": int(candidates.sum()), "moved": int((np.abs(s - start) > 1e-9 * length).sum()),
              "held": held, "failed": failed}
    return (ctrl if failed else relaxed), report


def keep_world_width(before: np.ndarray, after: np.ndarray, camera: Camera) -> np.ndarray:
    """(nu, nv, 3): each row across the strip (fixed u) of the relaxed net scaled about its middle
    so that its world width matches its new depth.

    The strip's pixel width was set from the depth of the terrain under the curve (contact.py),
    d * focal / depth; a row the relaxation brought toward the eye keeps those pixels and so
    shrinks in the world. Scaling row i by depth_before_i / depth_after_i about its middle point
    (which stays on its ray) restores the world width d at the final surface. An orthographic
    camera's pixel size does not depend on depth: nothing changes."""
    if camera.orthographic:
        return after
    nu, nv, _ = after.shape
    middle = slice(nv // 2, nv // 2 + 1) if nv % 2 else slice(nv // 2 - 1, nv // 2 + 1)
    centre_before = before[:, middle].mean(axis=1)
    centre_after = after[:, middle].mean(axis=1)
    _, depth_before = camera.project(centre_before)
    _, depth_after = camera.project(centre_after)
    ratio = np.where(depth_after > 0, depth_before / np.where(depth_after > 0, depth_after, 1.0), 1.0)
    return centre_after[:, None] + ratio[:, None, None] * (after - centre_after[:, None])


def relax_placement(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
                    camera: Camera, raycaster: Raycaster, keys: dict, volume: str, height: float,
                    world_width: bool) -> tuple[np.ndarray, dict, list[tuple[str, str]]]:
    """The stage's springs step: (net, report, warnings as (message, hint)).

    keys: the `springs { … }` values (settings.SPRINGS); volume: `extrude` or `offset`;
    world_width: the strip's width was given in world units (not `px`), so rows the relaxation
    moved are rescaled to keep it (keep_world_width)."""
    from .volume import lift_directions

    keys = dict(keys)
    along = keys.pop("direction")
    settings = SpringSettings(**keys)
    # each mass moves along its camera ray (F1's V) unless asked for F2's normal
    kind = "offset" if along == "normal" and volume == "offset" else "extrude"
    dirs = lift_directions(ctrl, knots_u, knots_v, pu, pv, camera, kind)
    relaxed, report = relax(ctrl, dirs, raycaster, settings, height)
    if world_width and not report["failed"]:
        relaxed = keep_world_width(ctrl, relaxed, camera)
    warnings = []
    if report["failed"]:
        failed, held = ", ".join(report["failed"]), ", ".join(report["held"]) or "none"
        message = f"springs kept the unrelaxed surface: the relaxed one failed {failed} (held: {held})"
        warnings.append((message,
                         "lower `stiffness` or `neighborhood`, or raise `steps`"))
    return relaxed, report, warnings
