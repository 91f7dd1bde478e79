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

  stiffness  a plate, D / w = k^4 h^3 / 8 (h the placement's height, w the weight per area):
             with `stiffness k` a free end k * h long droops by h (a cantilever droops
             w l^4 / (8 D)); a gap of width g sags about g^4 / (9.6 k^4 h^3); 0 follows the
             terrain. Its curvature is the image-space Hessian of the inverse depth, mapped to
             the world (springs_energy.py): zero for every plane however the masses are spaced
             and however the lattice curves in the image, and no gain in flying toward the eye.
  bending    resistance to changes of curvature, B / w = kb^6 h^5: the curvature varies over no
             less than about kb * h, so a sheet draped over a step nose rounds it.
  gravity    the weight along world -y, each mass's height y = P_y + s V_y: sum max(V_y, 0) s.

The terrain is kept out at samples of the surface S itself (Greville abscissae and midpoints,
surface_samples), not at the control points, which lie off the surface: a bound on a control
point inside a solid would push a stiff sheet up with it.

The rest state is found directly, with no time steps: Levenberg-Marquardt passes on the energy,
each one convex quadratic model minimised under the linear terrain constraints by an
interior-point method (springs_solve.py, one banded Cholesky factor per iteration; the active-set
method it replaces cycled on perspective nets). A pass whose step does not lower the energy is
retried with more damping; the first pass may raise it, to lift a surface that dips into the
terrain out of it.

Locality (the paper's test): at each mass, the angle between consecutive cross products of the
vectors to its four neighbours; a mass where it exceeds `threshold` degrees is a candidate, the
masses within `neighborhood` index steps of a candidate are free and the others stay put (a
clamped edge for the free region). The free set grows with the candidates of the relaxed shape
between passes until it stops growing.

The masses' lines are fixed, so a sheet free to stretch could run off along them (its weight is
unbounded below there, its bending is not): no edge of the net may grow past its length on the
terrain (no_stretch), a convex constraint linearised per pass.

After relaxing, `check` tests issue 10's criteria that one net can be held to (finite, off the
cap, rests on a support, hangs between its supports, free ends do not lift, sags no more than
its stiffness allows, solver converged); when one fails the unrelaxed net is kept and the
failures are reported, so the stage can warn.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..camera import Camera
from ..raycast import Raycaster
from ..spline.basis import basis_matrix
from ..spline.knots import greville
from .springs_energy import SheetEnergy
from .springs_solve import interior_minimum

# Levenberg-Marquardt passes (each an interior-point solve) before the relaxation gives up
_PASSES = 30
# interior-point iterations in one pass: it takes a few dozen, more means it stalls
_PER_SOLVE = 150


@dataclass(frozen=True)
class SpringSettings:
    """The `springs { … }` keys (settings.SPRINGS). stiffness and bending are multiples of the
    placement's height h, relative to the sheet's own weight (see the module docstring)."""

    stiffness: float = 4.0
    bending: float = 0.0
    neighborhood: int = 4
    threshold: float = 10.0  # degrees
    steps: int = 3000  # cap on interior-point iterations over all passes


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


def surface_samples(ctrl: np.ndarray, dirs: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray,
                    pu: int, pv: int) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """(C, points, lines): where the relaxation keeps S(u, v) out of the terrain.

    The samples are the Greville abscissae and the midpoints between them along u and along v
    (so they crowd where the contact stage crowded the knots), m = (2 nu - 1)(2 nv - 1) of them.
    points, lines: (m, 3) S(u_k, v_k) and the unit blend of the V_ij around it; C (m, nu * nv)
    the offset of sample k along its line per unit offset of P_ij along V_ij, N_i(u_k) N_j(v_k)
    (V_ij . V_k), so that moving the masses by s moves sample k by about (C s)_k along V_k."""
    nu, nv, _ = ctrl.shape

    def along(knots: np.ndarray, degree: int, count: int) -> sp.csr_matrix:
        g = greville(knots, degree) if count > 1 else np.array([0.5])
        params = np.sort(np.concatenate([g, 0.5 * (g[1:] + g[:-1])]))
        return sp.csr_matrix(basis_matrix(knots, degree, params))

    C0 = sp.kron(along(knots_u, pu, nu), along(knots_v, pv, nv), format="coo")
    P, V = ctrl.reshape(-1, 3), dirs.reshape(-1, 3)
    points = C0 @ P
    lines = C0 @ V
    lines /= np.linalg.norm(lines, axis=1, keepdims=True)
    data = C0.data * np.einsum("ij,ij->i", lines[C0.row], V[C0.col])
    C = sp.csr_matrix((data, (C0.row, C0.col)), shape=C0.shape)
    return C, points, lines


def _row_violation(moved: np.ndarray, resting: np.ndarray, height: float,
                   stiffness: float = 0.0) -> tuple[float, float, float]:
    """(above, lift, sag) along one row of samples (k, 3) ordered along u, resting (k,) bool: how
    far the sheet rises between two supports above the higher of them; how far a free end rises
    above the line from its last support through the sample about h out (a cantilever under its
    weight lies below its tangent there; a ski jump does not); and how much deeper than its
    stiffness allows it sags below the chord between two supports a span L apart (twice a simply
    supported beam's L^4 / (9.6 k^4 h^3), the softest two-support case, plus 2% of h)."""
    rest = np.flatnonzero(resting)
    y = moved[:, 1]
    above = sag = 0.0
    if rest.size > 1 and stiffness > 0:
        ends = np.flatnonzero(np.diff(rest) > 1)
        for left, right in zip(rest[ends], rest[ends + 1], strict=True):  # the unsupported spans
            span = float(np.linalg.norm(moved[right] - moved[left]))
            t = np.linspace(0.0, 1.0, right - left + 1)
            chord = y[left] + t * (y[right] - y[left])
            deepest = float((chord - y[left:right + 1]).max())
            allowed = 2.0 * span**4 / (9.6 * min(stiffness, 1e4) ** 4 * height**3) + 0.02 * height
            sag = max(sag, deepest - allowed)
    if rest.size > 1:
        index = np.arange(y.size)
        left = rest[np.searchsorted(rest, index, side="right") - 1].clip(rest[0], rest[-1])
        right = rest[np.searchsorted(rest, index, side="left").clip(0, rest.size - 1)]
        inner = (index > rest[0]) & (index < rest[-1])
        top = np.maximum(y[left], y[right])
        above = float(np.max(np.where(inner, y - top, -np.inf), initial=0.0))
    lift = 0.0
    for end in (rest[0], rest[-1]) if rest.size else ():
        outward = np.arange(end - 1, -1, -1) if end == rest[0] else np.arange(end + 1, y.size)
        if not outward.size:
            continue
        foot = moved[outward][:, [0, 2]] - moved[end, [0, 2]]
        reach = np.linalg.norm(foot, axis=1)
        beyond = np.flatnonzero(reach >= min(height, 0.5 * float(reach.max())))
        if not beyond.size or reach[beyond[0]] <= 1e-9 * height:
            continue
        first = beyond[0]
        slope = (y[outward[first]] - y[end]) / reach[first]
        line = y[end] + slope * reach
        lift = max(lift, float((y[outward] - line)[first:].max()))
    return above, lift, sag


def check(points: np.ndarray, lines: np.ndarray, C: sp.csr_matrix, s: np.ndarray, lo: np.ndarray,
          cap: float, converged: bool, height: float, rows: int,
          below: np.ndarray | None = None, stiffness: float = 0.0) -> tuple[list[str], list[str], dict]:
    """(held, failed, measures): issue 10's criteria that one relaxed net can be held to, on the
    surface samples (points, lines (m, 3), C (m, n), lo (m,) as from surface_samples and the
    terrain; s (n,) the offsets; rows: samples across, 2 nv - 1, the fast index; below (m,) the
    distance straight down from each relaxed sample to the terrain).

    A sample rests where its gap to the terrain along its line is at most 2% of h. The sheet must
    rest somewhere; between two resting cross-sections along u it may not rise more than 2% of
    h above the higher one (a bridge hangs between its supports, it does not float over them);
    past the last one a free end may not rise above its line out of the support (it hangs or
    sticks out, never lifts: no ski jump). Along u a cross-section counts as resting where any of
    its samples rests, and its height is its middle sample's."""
    offset = C @ s
    moved = points + offset[:, None] * lines
    supported = np.isfinite(lo)
    gap = np.where(supported, offset - lo, np.inf)
    # along a camera ray past a convex edge (a step nose) the gap reads the tread beyond it: the
    # distance straight down (below, (m,) from the moved samples, inf with nothing under) counts too
    near = np.minimum(gap, below) if below is not None else gap
    resting = near <= 2e-2 * height
    tests = {"finite": bool(np.isfinite(s).all())}
    tests["stays near the terrain"] = tests["finite"] and bool((np.abs(s) < cap * (1 - 1e-9)).all())
    tests["rests on a support"] = bool(resting.any())
    # along u, a cross-section rests where any of its samples does (a plank over a nose seen at
    # an angle touches it with one edge); its height is its middle's
    section = moved.reshape(-1, rows, 3)[:, rows // 2]
    above, lift, sag = _row_violation(section, resting.reshape(-1, rows).any(axis=1), height, stiffness)
    tests["hangs between its supports"] = above <= 2e-2 * height
    tests["free ends do not lift"] = lift <= 2e-2 * height
    tests["sags no more than its stiffness allows"] = sag <= 0.0
    tests["solver converged"] = converged
    held = [name for name, ok in tests.items() if ok]
    measures = {"sinking": float(max(-gap[supported].min(), 0.0)) if supported.any() else 0.0,
                "above_supports": above, "end_lift": lift, "excess_sag": sag,
                "resting_samples": int(resting.sum())}
    return held, [name for name, ok in tests.items() if not ok], measures


def _edges(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, line): the flat indices of the net's edges along u and along v, and the lattice
    line each lies on (j for an edge along u, nv + i for one along v)."""
    index = np.arange(nu * nv).reshape(nu, nv)
    J = np.broadcast_to(np.arange(nv), (nu - 1, nv))
    I = np.broadcast_to(np.arange(nu)[:, None], (nu, nv - 1))
    return (np.concatenate([index[:-1].ravel(), index[:, :-1].ravel()]),
            np.concatenate([index[1:].ravel(), index[:, 1:].ravel()]),
            np.concatenate([J.ravel(), nv + I.ravel()]))


def no_stretch(P: np.ndarray, V: np.ndarray, s: np.ndarray, edges: tuple[np.ndarray, ...],
               rest: np.ndarray, lines: np.ndarray | None = None) -> tuple[sp.csr_matrix, np.ndarray]:
    """(E, lo): |p_b - p_a| <= rest for every edge, or with `lines` (edges,) int the sum over
    each lattice line <= its rest (rest then (lines,)), linearised at the offsets s as E s >= lo.

    P, V (n, 3) the masses' starts and lines. The masses move on fixed lines, so a sheet with no
    limit on its length could run off along them (a plate's weight is unbounded below there, its
    bending is not). A line may shorten freely (a bridge is shorter than the drape it replaces)
    but not grow past its length on the terrain; per line rather than per edge, because masses
    that crowded down a wall spread out along a bridge seen from above, which lays its strip
    toward the eye to keep it where it was sketched. Lengths are convex in s, so each
    linearisation is looser than the constraint and the passes tighten it."""
    a, b = edges[0], edges[1]
    p = P + s[:, None] * V
    d = p[b] - p[a]
    length = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    e = d / length[:, None]
    va, vb = np.einsum("ij,ij->i", e, V[a]), np.einsum("ij,ij->i", e, V[b])
    rows = np.arange(a.size) if lines is None else lines
    count = a.size if lines is None else int(lines.max()) + 1
    E = sp.csr_matrix((np.concatenate([va, -vb]), (np.concatenate([rows, rows]), np.concatenate([a, b]))),
                      shape=(count, len(P)))
    E.eliminate_zeros()
    if lines is not None:
        length = np.bincount(lines, weights=length, minlength=count)
    # a row across its lines (e . V ~ 0) cannot be stretched by moving along them, to first order
    keep = np.abs(E).max(axis=1).toarray().ravel() > 1e-3
    E, rest, length = E[keep], rest[keep], length[keep]
    # an edge already a little past its length (the constraint is convex: the last pass's
    # linearisation let it) may not grow further, so the current net stays feasible
    return E, E @ s - np.maximum(rest - length, 0.0)


def relax(ctrl: np.ndarray, dirs: np.ndarray, raycaster: Raycaster, settings: SpringSettings,
          height: float, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
          eye: np.ndarray | None = None,
          tick: Callable[[int], None] | None = None) -> tuple[np.ndarray, dict]:
    """The relaxed control net and a report; the unrelaxed net where an invariant fails.

    ctrl: (nu, nv, 3) control points P_ij of S; dirs: (nu, nv, 3) unit directions V_ij; knots and
    degrees of S; height: the placement's h, the unit of stiffness and bending; eye: (3,) the
    camera's location when the lines are its rays, else None (SheetEnergy). The report has
    iterations, rounds, converged (all invariants held), candidates, moved (masses off their
    start), held and failed (lists of invariant names), sinking, above_supports, end_lift and
    excess_sag (world units, how far each check was from failing or past it)."""
    nu, nv, _ = ctrl.shape
    length = max(float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max()) if nu > 1 else 1.0,
                 1e-9)
    C, points, lines = surface_samples(ctrl, dirs, knots_u, knots_v, pu, pv)
    lo = raycaster.offset_bounds(points, lines)
    s = np.zeros(nu * nv)
    edges = _edges(nu, nv)
    P, V = ctrl.reshape(-1, 3), dirs.reshape(-1, 3)
    rest = np.linalg.norm(P[edges[1]] - P[edges[0]], axis=1) + 1e-6 * height
    candidates = _candidates(ctrl, settings.threshold)
    from scipy.ndimage import maximum_filter  # here: only springs need scipy.ndimage (~0.3 s)

    free = maximum_filter(candidates, size=2 * settings.neighborhood + 1, mode="constant")
    if settings.stiffness <= 0 and settings.bending <= 0:
        # no stiffness: the sheet follows the terrain, which the unrelaxed net already does (and
        # with the weight alone the problem is a linear program whose free masses run to the caps)
        free = np.zeros_like(free)
    iterations = rounds = 0
    solved = not free.any()
    sheet = SheetEnergy(ctrl, dirs, settings.stiffness, settings.bending, height, eye)
    before = sheet.value(s)
    weight = max(float(sheet.gravity.sum()), 1e-300)
    inside = bool((lo[np.isfinite(lo)] > 1e-6 * height).any())
    damping = 1e-3  # Levenberg-Marquardt: a multiple of diag(H) added to the model's Hessian
    while free.any() and iterations < settings.steps and rounds < _PASSES:
        # passes: a Levenberg-Marquardt step of the energy (the Gauss-Newton model, damped, solved
        # under the terrain's constraints), and the free set grown with the candidates of the
        # relaxed shape; done when neither changes
        rounds += 1
        H, g = sheet.model(s)
        diag = H.diagonal()
        prox = damping * (diag + 1e-12 * max(float(diag.max()), 1e-300))
        # per edge: a sum over a lattice line would couple the whole line and cost the
        # solver its banded factor (128 x 16 took 214 s)
        E, lo_e = no_stretch(P, V, s, edges, rest)
        if rounds == 1 and inside:
            # the first pass lifts a surface that dips into the terrain out of it, which may
            # stretch it: the lengths bind from the second pass on
            lo_e = np.full_like(lo_e, -np.inf)
        moved, used, ok = interior_minimum(H + sp.diags(prox), g - prox * s, sp.vstack([C, E], format="csr"),
                                           np.concatenate([lo, lo_e]), free.ravel(), s,
                                           length, height, weight,
                                           min(_PER_SOLVE, settings.steps - iterations))
        iterations += used
        if tick:
            tick(used)
        if not ok:
            break
        step = moved - s
        predicted = -float(step @ (H @ (0.5 * step + s)) + g @ step)
        after = sheet.value(moved)
        gain = (before - after) / predicted if predicted > 0 else -1.0
        change = float(np.abs(step).max())
        # the unrelaxed surface may dip into the terrain; the first step lifts it out whatever
        # it costs, later ones start on feasible nets and must lower the energy
        gain = 1.0 if rounds == 1 and inside else gain
        if gain < 0.25:  # the model overshot the energy: damp more, try again
            damping *= 8.0
            solved = change <= 1e-6 * height
            if solved or damping > 1e12:
                break
            continue
        if gain > 0.75:
            damping = max(damping / 8.0, 1e-9)
        s, before = moved, after
        relaxed = ctrl + s.reshape(nu, nv)[..., None] * dirs
        grown = free | maximum_filter(_candidates(relaxed, settings.threshold),
                                      size=2 * settings.neighborhood + 1, mode="constant")
        solved = change <= 1e-3 * height and damping < 1.0 and np.array_equal(grown, free)
        if solved:
            break
        free = grown
    moved_points = points + (C @ s)[:, None] * lines
    down = -raycaster.offset_bounds(moved_points, np.tile([0.0, 1.0, 0.0], (len(points), 1)))
    held, failed, measures = check(points, lines, C, s, lo, length, solved, height, 2 * nv - 1,
                                   np.where(down > -1e-9 * height, np.maximum(down, 0.0), np.inf),
                                   settings.stiffness)
    s = s.reshape(nu, nv)
    relaxed = ctrl + s[..., None] * dirs
    report = {"iterations": iterations, "rounds": rounds, "converged": not failed,
              "candidates": int(candidates.sum()), "moved": int((np.abs(s) > 1e-9 * length).sum()),
              "held": held, "failed": failed, **measures}
    return (ctrl if failed else relaxed), report


def untangle(net: np.ndarray, reach: int = 3) -> np.ndarray:
    """(nu, nv, 3): the relaxed net with the backward steps along u taken out.

    The unrelaxed net's control points down a wall seen almost edge-on crowd on nearly one
    line of sight, a little out of order; a relaxed sheet that bridges the wall lays them side
    by side, and out of order they fold the surface into a loop. Each step p_(i+1) - p_i loses
    its component against the row's direction there (the chord over 2 reach steps); the drift
    this adds is spread over the steps by their lengths, so both ends stay put."""
    nu = net.shape[0]
    if nu < 3:
        return net
    ahead = net[np.minimum(np.arange(nu - 1) + reach, nu - 1)]
    behind = net[np.maximum(np.arange(nu - 1) + 1 - reach, 0)]
    direction = ahead - behind
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-300)
    step = np.diff(net, axis=0)
    back = np.minimum(np.einsum("ijk,ijk->ij", step, direction), 0.0)
    step = step - back[..., None] * direction
    rebuilt = np.concatenate([net[:1], net[:1] + np.cumsum(step, axis=0)], axis=0)
    drift = rebuilt[-1] - net[-1]
    # spread by length, not by index: a short step takes a short share and stays forward
    share = np.linalg.norm(step, axis=-1)
    share = np.concatenate([np.zeros((1, share.shape[1])), np.cumsum(share, axis=0)], axis=0)
    share /= np.maximum(share[-1:], 1e-300)
    return rebuilt - share[..., None] * drift[None]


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
                    world_width: bool, tick: Callable[[int], None] | None = None
                    ) -> tuple[np.ndarray, dict, list[tuple[str, str]]]:
    """The stage's springs step: (net, report, warnings as (message, hint)).

    keys: the `springs { … }` values (settings.SPRINGS); volume: `extrude` or `offset`;
    world_width: the strip's width was given in world units (not `px`), so rows the relaxation
    moved are rescaled to keep it (keep_world_width); tick(n): n more solver iterations done."""
    from .volume import lift_directions

    keys = dict(keys)
    along = keys.pop("direction")
    settings = SpringSettings(**keys)
    # each mass moves along its camera ray (F1's V) unless asked for F2's normal
    kind = "offset" if along == "normal" and volume == "offset" else "extrude"
    dirs = lift_directions(ctrl, knots_u, knots_v, pu, pv, camera, kind)
    eye = None if camera.orthographic or kind != "extrude" else np.asarray(camera.location, dtype=float)
    relaxed, report = relax(ctrl, dirs, raycaster, settings, height, knots_u, knots_v, pu, pv, eye,
                            tick=tick)
    if not report["failed"]:
        relaxed = untangle(relaxed)
    if world_width and not report["failed"]:
        relaxed = keep_world_width(ctrl, relaxed, camera)
    warnings = []
    if report["failed"]:
        failed, held = ", ".join(report["failed"]), ", ".join(report["held"]) or "none"
        message = f"springs kept the unrelaxed surface: the relaxed one failed {failed} (held: {held})"
        hint = ("lower `stiffness` or `neighborhood`, or raise `steps`; report.json's springs "
                "figures say by how much each check missed")
        warnings.append((message, hint))
    return relaxed, report, warnings
