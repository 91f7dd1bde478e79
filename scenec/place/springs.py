"""Relaxation of the contact surface as an elastic strip resting on the terrain (paper §3.2,
extended; issue 10).

The paper puts a mass on every control point P_ij of the contact surface S, lets it move only
along its direction V_ij (one degree of freedom) and joins neighbours by zero-rest-length springs.
Kept from it: each mass moves along one line, its camera ray (`direction ray`, the default, so
the model stays where it was sketched in the image) or the surface normal (`direction normal`,
with `volume offset`); the terrain stops it along that line; the angle threshold marks candidate
masses and only masses within `neighborhood` of a candidate move (default: all of them).

Changed, because zero-rest-length springs between masses bound to camera rays cannot meet issue
10's list: their energy is smallest when the sheet faces the camera and shrinks toward the eye, so
a stiff net flew off as a wedge, and a sheet of independent masses tilts across the strip about its
supports. Here the strip is what the model lies on: its centre line is an elastic beam and its
cross-sections move with it.

  masses     K samples of S along u (four per control point); each is a cross-section (a row of
             S(u_k, v) across the strip) whose centre moves along the camera ray through the
             sketch at that row, starting on the terrain the ray sees (the paper's contact
             point): p_k = c_k + s_k V_k. A straight sketch gives a plane of rays, which holds a
             straight bridge. Rows the camera does not see (behind a bridge's support) and rows
             seen at the same place of the sketch are no masses: they follow their neighbours.
  stiffness  an Euler-Bernoulli beam, (D / w) / 2 int kappa^2 ds with D / w = k^4 h^3 / 8 (h the
             placement's height, w the weight per length): a free end k h long droops by h (a
             cantilever droops w l^4 / (8 D)); a gap of width g sags g^4 / (9.6 k^4 h^3) (a
             simply supported beam: 5 w g^4 / (384 D)); 0 follows the terrain. Discretely
             sum |t_k - t_(k-1)|^2 / l_k over the joints (unit tangents t, l the mean of the two
             segments' current lengths), less each turn's part across the surface of rays: zero
             for every straight line however the masses are spaced, and a curved sketch's own
             curve is free.
  bending    resistance to changes of curvature, (B / w) / 2 int |kappa'|^2 ds with
             B / w = kb^6 h^5: curvature varies over no less than about kb h, so a strip
             draped over a step nose rounds it instead of kinking.
  weight     dead loads along world -y, each mass carrying half of each segment beside it,
             lagged one pass (so at rest they are the beam's own lengths).
  no stretch a segment may not grow past 1.5 times its length on the terrain or at the start (the
             masses' lines are fixed, and a beam free to stretch could run off along them).

The start is the lower in energy of the taut string over the terrain (taut: the upper convex
hull in the image coordinate and the inverse depth, in which straight lines are straight) and,
along a straight sketch, the rigid plank at rest (springs_beam.rigid: the line through two
neighbouring vertices of that hull with the least potential), so a stiff beam comes to rest from
above, as one dropped on the terrain does; from the taut string a stiff beam is stiffened by
continuation (springs_beam.settle). Rows seen within a quarter of the mean spacing along the
sketch follow their neighbours (_spaced). Each pass minimises the energy's
Gauss-Newton model under the terrain's bounds lo_k <= s_k <= hi_k (line_bounds) by the projected
Newton method of springs_solve.box_minimum (one banded Cholesky factor per iteration), then backs
off along the step until the energy falls.

After relaxing, `check` holds the strip to issue 10's criteria (finite, off the cap, rests on a
support, hangs between its supports, free ends do not lift, sags no more than its stiffness
allows, solver converged, stays where it was sketched); when one fails the unrelaxed surface is
kept and the stage warns. A relaxed strip is laid out again evenly by arc length, its rows made
straight across where it lifted off, and fitted again (surface.fit_contact_surface), so the model
keeps its length and its cross-section over a bridge that is shorter than the drape.

The beam's energy and its solver are springs_beam.py, the criteria springs_check.py, the bounded
quadratic solve springs_solve.py, the rows across the relaxed strip springs_rows.py; this module
lays the beam on the contact surface and back.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..raycast import Raycaster
from ..spline.basis import basis_matrix
from ..spline.fit import surface_grid_params
from ..spline.knots import greville
from .springs_beam import Beam, coefficients, rigid, settle, taut
from .springs_check import check
from .springs_rows import bends_across, cross_sections
from .surface import fit_contact_surface

# masses per control point along u
_OVERSAMPLE = 4

@dataclass(frozen=True)
class SpringSettings:
    """The `springs { … }` keys (settings.SPRINGS). stiffness and bending are multiples of the
    placement's height h, relative to the strip's own weight (see the module docstring)."""

    stiffness: float = 4.0
    bending: float = 0.0
    neighborhood: int = 1000
    threshold: float = 10.0  # degrees
    steps: int = 3000  # cap on interior-point iterations over all passes
    direction: str = "ray"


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


def free_masses(ctrl: np.ndarray, knots_u: np.ndarray, pu: int, u: np.ndarray,
                threshold: float, neighborhood: int) -> np.ndarray:
    """(K,) bool: the masses at u (K,) that may move. A column of control points is free within
    `neighborhood` columns of one holding a candidate (the paper's test on the net); a mass takes
    the column whose Greville abscissa is nearest."""
    column = _candidates(ctrl, threshold).any(axis=1)
    marked = np.flatnonzero(column)
    if not marked.size:
        return np.zeros(u.size, dtype=bool)
    index = np.arange(column.size)
    nearest = np.abs(index[:, None] - marked[None, :]).min(axis=1)
    free_column = nearest <= neighborhood
    g = greville(knots_u, pu) if column.size > 1 else np.array([0.5])
    mid = 0.5 * (g[1:] + g[:-1])
    return free_column[np.searchsorted(mid, u)]


def line_bounds(raycaster: Raycaster, points: np.ndarray, lines: np.ndarray, height: float,
                reach: np.ndarray | float = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi) (n,): the offsets s for which points + s * lines (n, 3 unit) stays out of the
    terrain in the stretch of its line that holds the point (-inf / inf: open that way).

    The points lie on the terrain, to within the fit's accuracy: faces within tol = 2% of h of
    a point are the one it lies on, not obstacles. Probed from tol up the line:
      outside there  hi is the next face up (a mass lifted toward the eye cannot pass through a
                     solid in front of it) and lo the terrain back down the line (0 for the face
                     the point lies on);
      inside there   within h / 2 of the way out (the surface dips into a solid, or lies in a
                     cavity): lo is the way out; deeper (the point lies on a face the line
                     enters, such as the far side of a solid seen from the camera) it may not
                     rise, hi = 0.
    blocked (n,) bool: the line meets the terrain before `reach` (n,) beyond tol up, other than
    to leave a dip (a point the camera does not see, when the lines are its rays)."""
    tol = 2e-2 * height
    start = points + tol * lines
    up = raycaster.first_hits(start, lines)
    down = raycaster.first_hits(start, -lines)
    inside = up.hit & ~up.front
    out = inside & (up.t <= 0.5 * height)
    hidden = inside & ~out
    lo = np.where(down.hit & down.front, tol - down.t, -np.inf)
    lo = np.where(down.hit & ~down.front, 0.0, lo)  # going back enters a solid from inside: stop
    lo = np.where(out, tol + up.t, np.where(hidden, -np.inf, np.minimum(lo, 0.0)))
    hi = np.where(up.hit & up.front, tol + up.t, np.inf)
    hi = np.where(out, np.inf, np.where(hidden, 0.0, hi))
    blocked = hidden | (up.hit & up.front & (tol + up.t < reach))
    return lo, hi, blocked


def _down_distance(raycaster: Raycaster, points: np.ndarray) -> np.ndarray:
    """(n,) how far each point is above the terrain straight down (0 inside it, inf over
    nothing)."""
    bound = raycaster.offset_bounds(points, np.tile([0.0, 1.0, 0.0], (len(points), 1)))
    return np.where(np.isfinite(bound), np.maximum(-bound, 0.0), np.inf)


def _carry(rows: np.ndarray, kept: np.ndarray, shift: np.ndarray, height: float) -> np.ndarray:
    """(K, J, 3) every row moved: the kept rows (K,) bool by shift (k, 3), the others (which
    left the beam, hidden from the camera) with their neighbours: where those barely moved, by
    the shifts interpolated along the centre line's arc length; where they lifted (h / 2 or
    more), onto the chord between them, so a stretch hidden behind a bridge's support collapses
    into the bridge."""
    K, J, _ = rows.shape
    centre = rows[:, J // 2]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])
    index = np.flatnonzero(kept)
    move = np.zeros((K, 3))
    move[index] = shift
    if index.size < K:
        others = np.flatnonzero(~kept)
        follow = np.stack([np.interp(arc[others], arc[index], shift[:, c]) for c in range(3)], axis=1)
        moved_centre = centre[index] + shift
        chord = np.stack([np.interp(arc[others], arc[index], moved_centre[:, c]) for c in range(3)], axis=1)
        after = np.searchsorted(index, others).clip(1, index.size - 1)
        lifted = np.maximum(np.linalg.norm(shift[after - 1], axis=1), np.linalg.norm(shift[after], axis=1))
        inner = (others > index[0]) & (others < index[-1])
        w = (np.clip(lifted / (0.5 * height), 0.0, 1.0) * inner)[:, None]
        move[others] = (1.0 - w) * follow + w * (chord - centre[others])
    return rows + move[:, None, :]


def _settle_from(beam: Beam, lo: np.ndarray, hi: np.ndarray, free: np.ndarray,
                 settings: SpringSettings, height: float, image_u: np.ndarray, kept: np.ndarray,
                 eye: np.ndarray | None, view: np.ndarray, warm: dict | None, planar: bool,
                 tick: Callable[[int], None] | None) -> tuple[np.ndarray, int, int, bool]:
    """settle() from the lowest in energy of: the taut string; along a straight sketch (planar
    lines), the rigid plank at rest (a stiff beam's start); in an animation, the previous frame's
    rest curve met along this frame's rays at the same place of the sketch, so that a frame
    follows from the one before (warm start). From the taut string a stiff beam is stiffened by
    continuation (settle)."""
    start = taut(beam, image_u[kept], eye, view, free)
    stiffen = True
    # a plank: along a straight sketch, the rigid beam's rest state, where that is lower
    plank = rigid(beam, image_u[kept], eye, view, lo, hi) if planar and free.all() else None
    if plank is not None and beam.value(plank) < beam.value(start):
        start, stiffen = plank, False
    if warm is not None and warm.get("rest") is not None:
        where, rest = warm["image_u"], warm["rest"]
        target = np.stack([np.interp(image_u[kept], where, rest[:, k]) for k in range(3)], axis=1)
        previous = np.clip(np.einsum("ij,ij->i", target - beam.c, beam.V), lo, hi)
        if beam.value(previous) <= beam.value(start):
            start, stiffen = previous, False
    return settle(beam, lo, hi, free, settings.steps, height, start, tick, stiffen)


def _spaced(x: np.ndarray, fraction: float) -> np.ndarray:
    """(K,) bool: the first of the samples x (K,) non-decreasing in each stretch `fraction` of
    their mean spacing long, and the last sample."""
    width = fraction * max(float(x[-1] - x[0]), 1e-300) / max(len(x) - 1, 1)
    _, first = np.unique(np.floor((x - x[0]) / width), return_index=True)
    keep = np.zeros(len(x), dtype=bool)
    keep[first] = True
    keep[-1] = True
    return keep


def relax(rows: np.ndarray, lines: np.ndarray, free: np.ndarray, raycaster: Raycaster,
          settings: SpringSettings, height: float, image_u: np.ndarray,
          eye: np.ndarray | None, view: np.ndarray, reach: np.ndarray | float = np.inf,
          tick: Callable[[int], None] | None = None,
          warm: dict | None = None) -> tuple[np.ndarray, dict]:
    """(moved, report): the cross-sections rows (K, J, 3) at rest, each moved along its line
    (K, 3) with its centre, and a report (iterations, rounds, converged, moved, held, failed and
    the check's measures). free (K,) bool: the masses that may move; image_u (K,), eye, view:
    where each row was sketched and the camera (taut, the start); warm: a dict that carries the
    rest state from one call to the next (an animation's frames); reach (K,): how far up its
    line a row's centre must be clear of the terrain to be a mass of the beam (to the eye, for
    camera rays: the paper's masses are what the camera sees); the others follow (_carry)."""
    K, J, _ = rows.shape
    # the bounds of each row's centre along its line (a row's edges may lie in a cavity the camera
    # does not see into, where "out of the terrain" along the centre's line means nothing; the
    # clearance stage after the springs lifts the surface out of the terrain across the strip)
    lo, hi, blocked = line_bounds(raycaster, rows[:, J // 2], lines, height, np.broadcast_to(reach, (K,)))
    # the masses are what the camera sees along the sketch: a row whose centre is hidden, or seen
    # within a quarter of the rows' mean spacing along the sketch from the one before (a stretch
    # the contact stage bridged behind an edge, or a riser seen edge on, where the sketch
    # parameter stands nearly still), follows the others (masses crowded on nearly one ray make
    # segments a thousand times shorter than the rest, whose stiffness swamps the factors)
    kept = ~blocked & _spaced(image_u, 0.25)
    lo, hi = lo[kept], hi[kept]
    free = free[kept].copy()
    if settings.stiffness <= 0 and settings.bending <= 0:
        # no stiffness: the strip follows the terrain, which the unrelaxed surface already does
        # (with the weight alone the problem is a linear program whose free masses run to the caps)
        free[:] = False
    if kept.sum() < 4:  # the camera sees almost none of the strip: nothing to relax
        return rows, {"iterations": 0, "rounds": 0, "converged": True, "moved": 0,
                      "masses": int(kept.sum()), "largest_move": 0.0, "followers": int(K - kept.sum()),
                      "held": [], "failed": [], "resting_samples": int(kept.sum())}
    centre, V = rows[kept, J // 2], lines[kept]
    length = float(np.linalg.norm(np.diff(centre, axis=0), axis=1).sum())  # on the terrain
    beam = Beam(centre, V, *coefficients(settings.stiffness, settings.bending, height, length), height)
    # the lines are one plane (a straight sketch): a straight beam is then a line in it
    normal = np.cross(V[:-2], V[2:])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    middle = normal[len(normal) // 2] if len(normal) else np.zeros(3)
    planar = bool((np.abs(normal @ middle) > np.cos(np.radians(2.0))).all())
    here = image_u[kept]
    same = b"".join(np.ascontiguousarray(a).tobytes()
                    for a in (centre, V, lo, hi, free, np.array([beam.D, beam.B])))
    if warm is not None and warm.get("same") == same:
        # the same beam as the previous frame's (only the span moved): the same rest state,
        # so the model slides along one surface
        s, iterations, rounds, solved = warm["s"], 0, 0, warm["solved"]
    else:
        s, iterations, rounds, solved = _settle_from(beam, lo, hi, free, settings, height, image_u,
                                                     kept, eye, view, warm, planar, tick)
    if warm is not None:
        warm.update(image_u=np.maximum.accumulate(here), rest=beam.points(s), same=same, s=s,
                    solved=solved)
    cap = max(float(beam.longest.sum()), 1e-9)
    moved = _carry(rows, kept, s[:, None] * V, height)
    # a support is terrain under a mass along its line (a face above it, toward the eye, holds
    # nothing up)
    gap = np.where(np.isfinite(lo), s - lo, np.inf)
    below = _down_distance(raycaster, moved[kept].reshape(-1, 3)).reshape(-1, J).min(axis=1)
    # the sag is read against the chord, which is the beam's straight line only where its lines
    # are one plane (a straight sketch); along a curved sketch "straight" follows the curve
    held, failed, measures = check(moved[kept, J // 2], gap, below, s, cap, solved, height,
                                   settings.stiffness if planar else 0.0, free)
    report = {"iterations": iterations, "rounds": rounds, "converged": not failed,
              "moved": int((np.abs(s) > 1e-6 * height).sum()), "masses": int(kept.sum()),
              "largest_move": float(np.abs(s).max(initial=0.0)),
              "followers": int(K - kept.sum()), "held": held, "failed": failed, **measures}
    return moved, report


@dataclass
class Relaxed:
    """The springs stage's result: the contact surface's net and knots (the unrelaxed ones when a
    check failed), how u moved (new_u(u) of a point of the old surface), report and warnings."""

    ctrl: np.ndarray
    knots_u: np.ndarray
    knots_v: np.ndarray
    old_u: np.ndarray  # (K,) increasing, with new_u: the reparametrisation by arc length
    new_u: np.ndarray
    report: dict
    warnings: list[tuple[str, str]]
    # (K, 3) the relaxed strip's normal at new_u, on the side the eye sees most of
    normals: np.ndarray | None = None
    lifted: np.ndarray | None = None  # (K,) how far each row moved, as a fraction of 0.1 h (<= 1)

    def remap(self, u: np.ndarray) -> np.ndarray:
        """Parameters u of the unrelaxed surface carried to the relaxed one."""
        return np.interp(u, self.old_u, self.new_u)

    def bridged(self) -> np.ndarray:
        """(k, 2) the intervals of the relaxed surface's u where the strip lifted off the terrain
        (2% of h or more, the skin checks' rest limit): its bottom is meant to be in the air there
        (a bridge, a plank's free end, a straight tube beside the one line where it touches a
        ball), so the contact checks do not count it as floating (they ask it to touch)."""
        if self.lifted is None:
            return np.zeros((0, 2))
        up = np.concatenate([[0], (self.lifted >= 0.2).astype(np.int8), [0]])
        edges = np.flatnonzero(np.diff(up))
        first, end = edges[::2], edges[1::2] - 1
        return np.stack([self.new_u[first], self.new_u[end]], axis=1)

    def outward(self, new_u: np.ndarray, terrain: np.ndarray) -> np.ndarray:
        """(m, 3) the outward normals at the relaxed surface's parameters new_u (m,): the terrain's
        (m, 3) where the strip still lies on it, the strip's own where it lifted off (a bridge's
        volume stands up from the bridge, not from the walls of the gap under it: Eq. 6 lifts
        along the normal of S)."""
        if self.normals is None:
            return terrain
        own = np.stack([np.interp(new_u, self.new_u, self.normals[:, c]) for c in range(3)], axis=1)
        w = np.interp(new_u, self.new_u, self.lifted)[:, None]
        blend = (1.0 - w) * terrain + w * own
        return blend / np.maximum(np.linalg.norm(blend, axis=1, keepdims=True), 1e-300)


def _lines(rows: np.ndarray, sketch_u: np.ndarray, sketch, camera: Camera, raycaster: Raycaster,
           along: str, volume: str, height: float) -> tuple[np.ndarray, np.ndarray]:
    """(centres, lines) (K, 3): where each cross-section's mass starts and its unit line.

    Camera rays (the default): the ray through the sketch at the row's sketch parameter
    sketch_u (K,), toward the eye, and the row's centre taken to the nearest point of that ray
    (the contact stage straightens the route across near hidden stretches, off the sketch), so
    the masses see the sketched curve and a straight sketch gives a plane of rays that holds a
    straight bridge. `direction normal` with `volume offset`: the strip's normal, turned to face
    the eye, from the centre itself."""
    K, J, _ = rows.shape
    centre = rows[:, J // 2]
    if along == "normal" and volume == "offset":
        du = np.gradient(centre, axis=0)
        dv = rows[:, -1] - rows[:, 0]
        normal = np.cross(du, dv)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        toward = camera.toward_eye(centre)
        return centre, normal * np.where(np.einsum("ij,ij->i", normal, toward) < 0, -1.0, 1.0)[:, None]
    pixels, _, _ = sketch.evaluate(sketch_u)
    origins, directions = camera.rays(pixels)
    along_ray = np.einsum("ij,ij->i", centre - origins, directions)
    hits = raycaster.first_hits(origins, directions)
    # where the ray sees the terrain within h of the row's centre, the mass starts on it (the
    # paper's contact point); elsewhere (the route was straightened across, or hidden) at the
    # nearest point of the ray
    start = np.where(hits.hit[:, None], origins + hits.t[:, None] * directions,
                     origins + along_ray[:, None] * directions)
    near = hits.hit & (np.linalg.norm(start - centre, axis=1) <= height)
    return np.where(near[:, None], start, origins + along_ray[:, None] * directions), -directions


def _off_sketch(rows: np.ndarray, camera: Camera, sketch, image_u: np.ndarray) -> float:
    """How many pixels the rows' (K, J, 3) centres project farther from the sketched curve than
    a pixel plus the strip's half width there (0: all within): the distance to the curve's
    nearest point (a polyline of 1024 points over it), not to its point at the row's image_u (K,)
    (the rows laid out again by arc length slide along the sketch, which leaves them in the
    strip: a stiff rug over a ring, seen at a slant, failed by 0.3 pixel that way and fell back
    to a crumpled unrelaxed surface)."""
    J = rows.shape[1]
    centre, _ = camera.project(rows[:, J // 2])
    left, _ = camera.project(rows[:, 0])
    right, _ = camera.project(rows[:, -1])
    curve, _, _ = sketch.evaluate(np.linspace(0.0, 1.0, 1024))
    a, d = curve[:-1], np.diff(curve, axis=0)  # the polyline's segments a + t d, 0 <= t <= 1
    length2 = np.maximum(np.einsum("sc,sc->s", d, d), 1e-300)
    t = np.einsum("ksc,sc->ks", centre[:, None] - a[None], d) / length2
    nearest = a[None] + np.clip(t, 0.0, 1.0)[:, :, None] * d[None]
    distance = np.linalg.norm(centre[:, None] - nearest, axis=2).min(axis=1)
    allowed = 1.0 + 0.5 * np.linalg.norm(right - left, axis=1)
    return float(np.max(distance - allowed, initial=0.0))


def relax_placement(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
                    camera: Camera, raycaster: Raycaster, sketch, grid_u: np.ndarray,
                    route_u: np.ndarray, keys: dict, volume: str, height: float,
                    tick: Callable[[int], None] | None = None, warm: dict | None = None) -> Relaxed:
    """The stage's springs step. sketch: the path in the image (sketch.Sketch); grid_u, route_u
    (m,): the contact grid's u and the sketch parameter each of its rows was seen at; keys: the
    `springs { … }` values (settings.SPRINGS); volume: `extrude` or `offset`; tick(n): n more
    solver iterations done; warm: relax's warm-start state, carried between frames."""
    settings = SpringSettings(**keys)
    nu, nv, _ = ctrl.shape
    K, J = max(_OVERSAMPLE * nu, 32), max(2 * nv - 1, 3)
    u = np.linspace(0.0, 1.0, K)
    along = (basis_matrix(knots_u, pu, u) @ ctrl.reshape(nu, -1)).reshape(K, nv, 3)
    rows = np.einsum("jl,kld->kjd", basis_matrix(knots_v, pv, np.linspace(0.0, 1.0, J)), along)
    image_u = np.interp(u, grid_u, route_u)
    centres, lines = _lines(rows, image_u, sketch, camera, raycaster, settings.direction, volume, height)
    rows = rows + (centres - rows[:, J // 2])[:, None, :]
    free = free_masses(ctrl, knots_u, pu, u, settings.threshold, settings.neighborhood)
    reach = (np.inf if camera.orthographic or settings.direction == "normal" and volume == "offset"
             else np.linalg.norm(rows[:, J // 2] - np.asarray(camera.location, dtype=float), axis=1))
    _, _, view = camera.basis()
    view = view / np.linalg.norm(view)
    rays = not camera.orthographic and not (settings.direction == "normal" and volume == "offset")
    moved, report = relax(rows, lines, free, raycaster, settings, height, image_u,
                          np.asarray(camera.location, dtype=float) if rays else None, view, reach,
                          tick=tick, warm=warm)
    shift = np.linalg.norm(moved[:, J // 2] - rows[:, J // 2], axis=1)
    # stiff across: an overhang of the strip's whole width droops by no more than h / 16 (a
    # cantilever droops h (l / (k h))^4), so each row rests across as a plank; and so does a
    # model at least half as high as the strip is wide (a tube, a snake), whatever its stiffness
    # along the strip: its own body holds its section, which bent round a ball across the strip
    # (the terrain's row) sheared it by the angle the row turns, 11-16% on a ball or a bump
    width = float(np.median(np.linalg.norm(rows[:, -1] - rows[:, 0], axis=1)))
    springy = settings.stiffness > 0 or settings.bending > 0
    rigid = settings.stiffness * height >= width or (springy and 2.0 * height >= width)
    if (not report["failed"] and report["resting_samples"] == report["masses"]
            and not (rigid and bends_across(rows, camera, height))):
        # the strip still lies on the terrain everywhere (a soft one, or no candidates) and as
        # stiff across as it is: S as it was
        return Relaxed(ctrl, knots_u, knots_v, u, u, report, [])
    if not report["failed"]:
        lifted = np.clip(shift / (0.1 * height), 0.0, 1.0)
        moved, lifted, old_u = cross_sections(rows, moved, lifted, camera, sketch, image_u, u,
                                               height, rigid)
        off = _off_sketch(moved, camera, sketch, np.interp(old_u, u, image_u))
        report["off_sketch_px"] = off
        if off > 0.0:
            report["held"].remove("stays where it was sketched")
            report["failed"].append("stays where it was sketched")
            report["converged"] = False
    if report["failed"]:
        failed, held = ", ".join(report["failed"]), ", ".join(report["held"]) or "none"
        message = f"springs kept the unrelaxed surface: the relaxed one failed {failed} (held: {held})"
        hint = ("lower `stiffness` or `neighborhood`, or raise `steps`; report.json's springs "
                "figures say by how much each check missed")
        return Relaxed(ctrl, knots_u, knots_v, u, u, report, [(message, hint)])
    relaxed, knots_u, knots_v, _ = fit_contact_surface(moved, nu, nv, pu, pv)
    new_u, _ = surface_grid_params(moved)
    normal = np.cross(np.gradient(moved[:, J // 2], axis=0), moved[:, -1] - moved[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    # one side for the whole strip, the one the eye sees most of: the rows run one way (first
    # point to last), so the normal is continuous, and where the strip goes down a step facing
    # away from the camera it still points out of the step (turned to the eye row by row, it
    # pointed into it there, and a row's later copies, lifted along it, cut into the one below)
    toward = camera.toward_eye(moved[:, J // 2])
    normal *= -1.0 if np.einsum("ij,ij->i", normal, toward).sum() < 0 else 1.0
    return Relaxed(relaxed, knots_u, knots_v, old_u, new_u, report, [], normal, lifted)
