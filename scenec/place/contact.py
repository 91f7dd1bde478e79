"""Contact (§3.1, with the paper's §6 future work on occlusion): the terrain under the sketched strip.

The paper shoots one camera ray per sample of the image-plane strip R(u, v) and fits the contact
surface through the first hits. Seen from a camera that does not look straight down, those hits
are not the terrain under the model: past a stair nose or a bump's crest the rays land far
behind (the terrain in between is hidden), across a riser seen edge-on the depth jumps, and the
fitted surface floats, rings or dives. So scenec keeps the paper's ray only for what the user
drew, the centre line, and drapes the strip over the terrain in the world:

  route    a camera ray through C(u) at dense samples of the sketch; its first hits are the
           route on the terrain where the user sketched it. A step between neighbouring hits
           much longer than the pixel step allows at that depth crosses terrain the camera does
           not see (a hidden far side): the gap is bridged by the straight segment between the
           two hits, dropped onto the terrain from above (world -y), the first surface that
           supports the model. The route is then resampled by its arc length in 3D, so a hidden
           far side gets its share of samples and u measures distance along the terrain.
  across   at each route sample, the across direction b = T x n (route tangent T, terrain normal
           n smoothed over the strip's width); the strip's samples Q = P + (2v - 1) d b are
           dropped along -n onto the terrain (Raycaster.offset_bounds: out of a solid if Q is
           inside one). A sample with no support within 2d (past a table's edge, over a hole)
           stays on the route's tangent plane and is counted as unsupported.

The half-width d is a world distance, or `N px` turned into world units at the route's depth
(perspective: d * f / depth with f the focal length in pixels; orthographic: d * W / image
width in world units). Centre rays that miss follow `on_miss`:
  error   the placement fails, naming the u-ranges that missed;
  floor   a missed ray stops at the level (y) of the lowest hit of the placement;
  extend  a missed ray stops at the depth interpolated from its hit neighbours along u.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..geometry.ops import normalize
from ..jit import njit
from ..raycast import Raycaster
from .sketch import OffsetError, Sketch

UP = np.array([0.0, 1.0, 0.0])  # scene coordinates are POV-Ray's: y up
_ROUTE_OVERSAMPLING = 4  # centre rays per u-sample, so hidden stretches are found and resampled
_SMOOTHING = 4.0  # the route's frame is smoothed over this many half-widths or heights
_CREASE_DENSITY = 4.0  # extra samples (and so knots) per unit length near a crease
_JUMP = 6.0  # a route step this many times the pixel step's world length crosses hidden terrain
_FLUSH = 0.005  # of the strip's column spacing: a sample this near outside a ledge rests on it
_LEDGE = 10.0  # a ledge rises this many times that distance there (a slope of 84 degrees or more)


class MissError(ValueError):
    """Rays of the strip hit nothing; `ranges` are (u0, u1) intervals of the path."""

    def __init__(self, ranges: list[tuple[float, float]], n_missed: int, n_rays: int):
        self.ranges = ranges
        text = ", ".join(f"u {a:.2f}..{b:.2f}" for a, b in ranges[:6])
        super().__init__(f"{n_missed} of {n_rays} rays hit nothing ({text}"
                         f"{', ...' if len(ranges) > 6 else ''})")


@dataclass(frozen=True)
class ContactGrid:
    """The terrain under the strip on an (nu, nv) grid.

    u (nu,) the grid's parameter along the route (arc length on the terrain, 0..1), v (nv,);
    points (nu, nv, 3) on the terrain; pixels (nu, nv, 2) their image positions; route_u (nu,)
    the sketch parameter each row's centre was seen at (constant over a hidden stretch);
    normals (nu, 3) the smoothed terrain normal at each route sample, across (nu, 3) the unit
    across direction b; missed (nu, nv) bool rows whose centre ray hit nothing (before
    `on_miss` filled them); hidden (nu, nv) bool points the camera does not see; unsupported
    (nu, nv) bool strip samples with no terrain under them; half_width (world) and
    half_width_px (nu,) the strip's half-width in the image."""

    u: np.ndarray
    v: np.ndarray
    points: np.ndarray
    pixels: np.ndarray
    route_u: np.ndarray
    normals: np.ndarray
    across: np.ndarray
    missed: np.ndarray
    hidden: np.ndarray
    unsupported: np.ndarray
    half_width: float
    half_width_px: np.ndarray


def pixels_per_world_unit(camera: Camera, points: np.ndarray) -> np.ndarray:
    """(n,) pixels spanned by one world unit across the view at each point's depth."""
    if camera.orthographic:
        return np.full(len(points), camera.width / camera.ortho_size[0])
    _, depth = camera.project(points)
    focal = 0.5 * camera.width / math.tan(math.radians(camera.angle) / 2.0)
    return focal / depth


def _fill_along_u(t: np.ndarray, missed: np.ndarray) -> np.ndarray:
    """Ray parameters of missed samples interpolated from hit neighbours along u, per v."""
    out = t.copy()
    index = np.arange(t.shape[0])
    for j in range(t.shape[1]):  # a loop over the few columns across the strip
        hit = ~missed[:, j]
        if hit.any():
            out[~hit, j] = np.interp(index[~hit], index[hit], t[hit, j])
    return out


def _missed_ranges(u: np.ndarray, missed_u: np.ndarray) -> list[tuple[float, float]]:
    ranges = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], missed_u.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ranges.append((float(u[a]), float(u[b - 1])))
    return ranges



def _centre_hits(camera: Camera, raycaster: Raycaster, sketch: Sketch, u: np.ndarray,
                 on_miss: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Route points (m, 3), terrain normals (m, 3) facing the camera, missed (m,) bool."""
    centre, _, _ = sketch.evaluate(u)
    origins, directions = camera.rays(centre)
    hits = raycaster.first_hits(origins, directions)
    missed = ~hits.hit
    t = hits.t.copy()
    normals = hits.normals.copy()
    if missed.any():
        if on_miss == "error" or missed.all():
            raise MissError(_missed_ranges(u, missed), int(missed.sum()), missed.size)
        if on_miss == "extend":
            t = _fill_along_u(t[:, None], missed[:, None])[:, 0]
        else:  # floor: the level of the lowest hit
            floor_y = float(np.min(hits.points[~missed, 1]))
            with np.errstate(divide="ignore", invalid="ignore"):
                t_floor = (floor_y - origins[:, 1]) / directions[:, 1]
            bad = missed & ~(t_floor > 0)
            if bad.any():
                raise MissError(_missed_ranges(u, bad), int(missed.sum()), missed.size)
            t = np.where(missed, t_floor, t)
        normals[missed] = UP
    return origins + t[:, None] * directions, normals, missed


def _drop(raycaster: Raycaster, points: np.ndarray, up: np.ndarray,
          reach: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """points (n, 3) moved along -up (n, 3) onto the terrain below (or up out of a solid they
    are inside): the moved points and a (n,) bool, False where nothing is within `reach`."""
    bound = raycaster.offset_bounds(points, up)
    ok = np.isfinite(bound) & (np.abs(bound) <= reach)
    return points + np.where(ok, bound, 0.0)[:, None] * up, ok


def _lift_route(raycaster: Raycaster, base: Raycaster, points: np.ndarray,
                normals: np.ndarray) -> np.ndarray:
    """Route points (m, 3) on the `base` terrain (under a row) moved onto what `raycaster` adds
    above them (the row's earlier copies), along their terrain normals (m, 3): each is dropped
    from above (from under the base terrain's overhang there, if any) onto the first surface,
    and moves where that is an added mesh. Dropping, rather than an inside test, also finds a
    copy that is no closed solid (an ant's legs and body)."""
    above = base.first_hits(points, normals, t_min=1e-5 * max(base.size, 1.0))  # past its own face
    rise = np.minimum(np.where(above.hit, 0.999 * above.t, np.inf), 2.0 * raycaster.size)
    hits = raycaster.first_hits(points + rise[:, None] * normals, -normals)
    added = hits.hit & (hits.mesh >= len(base.meshes)) & (hits.t < rise)
    return np.where(added[:, None], hits.points, points)


def _drop_supported(raycaster: Raycaster, points: np.ndarray, up: np.ndarray, reach: float,
                    outward: np.ndarray, flush: float) -> tuple[np.ndarray, np.ndarray]:
    """_drop, where a sample within `flush` outside a ledge's edge rests on the ledge, `flush`
    inside its edge: the drop of the point `flush` back toward the strip's centre where that
    is higher by over _LEDGE * flush (outward (n, 3): unit, away from the centre; zero on the
    centre line). A strip as wide as the copy under it has its edge samples exactly in that
    copy's side planes, where the drop falls either way by rounding and every later probe
    (the clearance's) runs along the side: the surface dived down the side, or was lifted by
    the length of the copy, there."""
    dropped, ok = _drop(raycaster, points, up, reach)
    edge = np.flatnonzero(np.abs(outward).sum(axis=1) > 0)
    inner, inner_ok = _drop(raycaster, points[edge] - flush * outward[edge], up[edge], reach)
    rise = np.einsum("ij,ij->i", inner - dropped[edge], up[edge])
    better = inner_ok & (~ok[edge] | (rise > _LEDGE * flush))  # a ledge, not a slope's rise
    dropped[edge[better]] = inner[better]
    ok[edge[better]] = True
    return dropped, ok


def _bridge_hidden(raycaster: Raycaster, camera: Camera, points: np.ndarray, values: np.ndarray,
                   pixel_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Insert, into each step of the route that crosses hidden terrain, samples of the straight
    segment between its ends dropped onto the terrain from above.

    points (m, 3) the route; values (m, k) carried along (an inserted sample takes its step's
    first end's). Returns the longer route's points, values and (m',) bool `inserted`."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    expected = pixel_step / pixels_per_world_unit(camera, points[:-1])
    jumps = steps > _JUMP * expected
    if not jumps.any():
        return points, values, np.zeros(len(points), dtype=bool)
    spacing = float(np.median(steps[~jumps])) if (~jumps).any() else float(np.median(expected))
    counts = np.where(jumps, np.ceil(steps / max(spacing, 1e-12)).astype(np.int64) - 1, 0)
    counts = np.minimum(counts, 4 * len(points))  # a bound on a pathological jump's samples
    index = np.repeat(np.arange(len(steps)), counts)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fraction = (np.arange(counts.sum()) - np.repeat(start, counts) + 1) / np.repeat(counts + 1, counts)
    segment = points[index] + fraction[:, None] * (points[index + 1] - points[index])
    # dropped from above the segment (as high as the stretch is long), onto the first surface
    # there: over a bump's far side, and over an overhang rather than into the gap under it
    reach = steps[index]
    down = np.broadcast_to(-UP, segment.shape)
    hits = raycaster.first_hits(segment + reach[:, None] * UP, down)
    ok = hits.hit & (hits.t <= 2.0 * reach)
    dropped = hits.points
    order = np.argsort(np.concatenate([np.arange(len(points)), index + 0.5]), kind="stable")
    merged = np.concatenate([points, np.where(ok[:, None], dropped, segment)])[order]
    merged_values = np.concatenate([values, values[index]])[order]
    inserted = np.concatenate([np.zeros(len(points), bool), np.ones(len(segment), bool)])[order]
    return merged, merged_values, inserted


def _resample(points: np.ndarray, values: list[np.ndarray], n: int, density: np.ndarray | None = None):
    """The route by its arc length: (n,) arc-length parameters 0..1, points (n, 3) and each
    value at them. Samples are equally spaced, or spaced inversely to `density` (m,) > 0."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0:
        raise MissError([(0.0, 1.0)], len(points), len(points))
    if density is None:
        target = np.linspace(0.0, arc[-1], n)
    else:
        weight = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * steps)])
        target = np.interp(np.linspace(0.0, weight[-1], n), weight, arc)
    out = np.stack([np.interp(target, arc, points[:, k]) for k in range(3)], axis=1)
    resampled = [np.stack([np.interp(target, arc, val[:, k]) for k in range(val.shape[1])], axis=1)
                 for val in values]
    return target / arc[-1], out, resampled, float(arc[-1])


def _crease_density(points: np.ndarray, hidden: np.ndarray, spread: float) -> np.ndarray:
    """(m,) sample density along a route (m, 3): 1, and up to 1 + _CREASE_DENSITY within about
    `spread` of a crease (the route turns by more than surface.SHARP_TURN between neighbouring
    samples) or of a hidden stretch's ends, where the contact surface needs its knots."""
    from .surface import SHARP_TURN

    steps = np.diff(points, axis=0)
    length = np.linalg.norm(steps, axis=1)
    unit = steps / np.where(length > 0, length, 1.0)[:, None]
    turn = np.einsum("ij,ij->i", unit[1:], unit[:-1]) < np.cos(np.radians(SHARP_TURN))
    crease = np.concatenate([[False], turn, [False]])
    crease |= np.diff(np.concatenate([[False], hidden]).astype(np.int8)) != 0
    arc = np.concatenate([[0.0], np.cumsum(length)])
    if not crease.any():
        return np.ones(len(points))
    distance = np.abs(arc[:, None] - arc[crease][None, :]).min(axis=1)
    return 1.0 + _CREASE_DENSITY * np.exp(-0.5 * (distance / spread) ** 2)


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    """(n, k) values averaged over `window` neighbours along the route (ends mirrored)."""
    if window <= 1:
        return values
    values = np.ascontiguousarray(values, dtype=np.float64)
    return _running_mean(values, window, np.empty_like(values))


@njit(cache=True)
def _running_mean(values, window, out):
    """scipy.ndimage.uniform_filter1d(values, window, axis=0, mode="nearest") bit for bit (its
    running sum, divided per output; tests/place/test_contact_smooth.py), without importing
    scipy.ndimage (~0.3 s of every compile)."""
    n, k = values.shape
    before = window // 2
    for col in range(k):
        total = 0.0
        for j in range(window):
            total += values[min(max(j - before, 0), n - 1), col]
        out[0, col] = total / window
        for i in range(1, n):
            total += values[min(i - 1 - before + window, n - 1), col] - values[max(i - 1 - before, 0), col]
            out[i, col] = total / window
    return out


def _smooth_nan(values: np.ndarray, window: int) -> np.ndarray:
    """Moving average of (n, k) values over `window` samples, ignoring NaN rows."""
    valid = np.isfinite(values).all(axis=1)
    total = _smooth(np.where(valid[:, None], values, 0.0), window)
    count = _smooth(valid[:, None].astype(float), window)
    return total / np.where(count > 0, count, 1.0)


def _frame(camera: Camera, points: np.ndarray, normals: np.ndarray, window: int):
    """An orthonormal frame along a route (n, 3): tangent T, normal n and across b = T x n, each
    (n, 3), from the route's direction and the terrain normals (n, 3; NaN where unknown) both
    averaged over `window` samples, so that a staircase reads as a slope whose across direction
    does not turn at every riser."""
    tangent = normalize(_smooth(np.gradient(points, axis=0), window))
    normal = normalize(_smooth_nan(normals, window))  # unknown (no normal seen nearby): up
    return tangent, *_across(camera, points, tangent, normal)


def _across(camera: Camera, points: np.ndarray, tangent: np.ndarray,
            normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit normal and across direction b = T x n, both (n, 3), orthogonal to T. Where the
    route runs along its normal (up a wall the camera saw as a slope, down a sheer drop) T x n
    says nothing: b there is carried over from the neighbours along the route."""
    across = np.cross(tangent, normal)
    weak = np.linalg.norm(across, axis=1) < 0.3
    if weak.all():
        across = np.cross(tangent, camera.toward_eye(points))
    elif weak.any():
        index = np.arange(len(points))
        across = normalize(across)
        for k in range(3):  # the three components, not a loop over the route
            across[weak, k] = np.interp(index[weak], index[~weak], across[~weak, k])
        across -= np.einsum("ij,ij->i", across, tangent)[:, None] * tangent
    across = normalize(across)
    frame_normal = normalize(np.cross(across, tangent))
    flip = np.einsum("ij,ij->i", frame_normal, normal) < 0  # keep the terrain's outside
    frame_normal[flip] *= -1.0
    across[flip] *= -1.0
    return frame_normal, across


def drape(camera: Camera, raycaster: Raycaster, sketch: Sketch, half_width: tuple[str, float],
          height: float, samples: tuple[int, int], on_miss: str,
          route_raycaster: Raycaster | None = None) -> ContactGrid:
    """The terrain under the sketched strip (module docstring). half_width: ("world", d) or
    ("px", d); samples: (nu, nv). route_raycaster: the terrain the path was sketched on, when
    it is not all of `raycaster` (a row's copies: the terrain under the row); the centre rays
    meet it and the route is then lifted onto what `raycaster` adds (_lift_route). Raises
    MissError, and OffsetError (sketch.py) where the strip's offsets would fold over in the
    image."""
    nu, nv = samples
    dense = max(_ROUTE_OVERSAMPLING * nu, 256)
    u_img = np.linspace(0.0, 1.0, dense)
    route, normals, missed = _centre_hits(camera, route_raycaster or raycaster, sketch, u_img, on_miss)
    if route_raycaster is not None and route_raycaster is not raycaster:
        route = _lift_route(raycaster, route_raycaster, route, np.where(missed[:, None], UP, normals))
    normals[missed] = np.nan
    carried = np.column_stack([normals, u_img, missed])
    route, carried, inserted = _bridge_hidden(raycaster, camera, route, carried,
                                              sketch.length / (dense - 1))
    carried[inserted, :3] = UP  # hidden: dropped from above, so the terrain there faces up
    carried = np.column_stack([carried, inserted])
    _, route, (carried,), length = _resample_nan(route, carried, len(route))
    hidden = carried[:, 5] > 0.5
    kind, amount = half_width
    d = float(np.median(amount / pixels_per_world_unit(camera, route))) if kind == "px" else float(amount)
    spacing = length / (len(route) - 1)
    window = max(1, int(round(_SMOOTHING * max(d, height) / spacing)) | 1)
    _, normal, across = _frame(camera, route, carried[:, :3], window)
    # the sideways jumps of a route seen obliquely over hidden risers are not the user's: the
    # route is straightened across, near hidden stretches only, so sketched bends stay put
    near_hidden = _smooth((_smooth(hidden[:, None].astype(float), window) > 0).astype(float), window)
    wobble = near_hidden[:, 0] * np.einsum("ij,ij->i", route - _smooth(route, window), across)
    straight, landed = _drop(raycaster, route - wobble[:, None] * across, normal,
                             reach=np.abs(wobble) + 2.0 * d)
    route = np.where(landed[:, None], straight, route)  # no terrain there: keep the hit
    frame = np.column_stack([normal, across, carried[:, 3:5], near_hidden[:, 0]])
    density = _crease_density(route, hidden, 0.5 * max(d, height))
    u, points, (frame,), length = _resample(route, [frame], nu, density)
    normal, across, route_u, missed_u = frame[:, :3], frame[:, 3:6], frame[:, 6], frame[:, 7] > 0.5
    seen = frame[:, 8] == 0  # far from any hidden stretch
    across = normalize(across - np.einsum("ij,ij->i", across, normal)[:, None] * normal)
    normal = normalize(normal)
    # v runs the way the sketch's normal N points in the image, as the paper's strip does
    ahead, _ = camera.project(points + 1e-3 * d * across)
    here, _ = camera.project(points)
    _, sketch_normal, _ = sketch.evaluate(route_u)
    if np.nansum(np.einsum("ij,ij->i", ahead - here, sketch_normal)) < 0:
        across = -across
    # Eq. 4's cusps: an error where the sketch bends in the image more tightly than the strip is
    # wide (the paper's check) and the strip on the terrain folds there too; a sketch that only
    # looks sharp where it crosses a stair nose seen from the side folds nothing
    uniform = np.linspace(0.0, 1.0, nu)
    order = np.argsort(route_u, kind="stable")
    half_px_route = d * pixels_per_world_unit(camera, points)
    try:
        sketch.check_offset(uniform, np.interp(uniform, route_u[order], half_px_route[order]))
    except OffsetError:
        _check_offset(camera, points, normal, seen, u, d, length, kind)
    v = np.linspace(0.0, 1.0, nv)
    offsets = (2.0 * v - 1.0) * d
    strip = points[:, None, :] + offsets[None, :, None] * across[:, None, :]
    lift = np.broadcast_to(normal[:, None, :], strip.shape).reshape(-1, 3)
    dropped, ok = _drop_supported(raycaster, strip.reshape(-1, 3), lift, 2.0 * d,
                                  np.broadcast_to(across[:, None, :] * np.sign(offsets)[None, :, None],
                                                  strip.shape).reshape(-1, 3),
                                  _FLUSH * 2.0 * d / max(nv - 1, 1))
    grid = np.where(ok[:, None], dropped, strip.reshape(-1, 3)).reshape(nu, nv, 3)
    pixels, _ = camera.project(grid.reshape(-1, 3))
    hidden = ~_seen(camera, raycaster, grid.reshape(-1, 3), d)
    half_px = d * pixels_per_world_unit(camera, points)
    shape2 = (nu, nv)
    return ContactGrid(u, v, grid, pixels.reshape(nu, nv, 2), route_u, normal, across,
                       np.broadcast_to(missed_u[:, None], shape2).copy(), hidden.reshape(shape2),
                       ~ok.reshape(shape2), d, half_px)


def _check_offset(camera: Camera, points: np.ndarray, normal: np.ndarray, seen: np.ndarray,
                  u: np.ndarray, d: float, length: float, kind: str) -> None:
    """Raise OffsetError where the strip's sides P +- d b fold over (Eq. 4's cusps, on the
    terrain): the route turns sideways, in the terrain's tangent plane, with a radius under d.

    The strip lies on the terrain, not in the image, so the check is there too: a sketch that
    bends sharply in the image where it crosses a stair nose seen from the side does not fold
    the strip. The turn is measured between the route's directions a half-width before and after
    each sample, both projected on the tangent plane there, so that going over a crease (a
    stair nose, a cliff's edge) does not read as a sideways turn. Only the stretches the camera
    sees (`seen`, (n,) bool) are checked: across a hidden one the route is a guess."""
    n = len(points)
    ds = length / max(n - 1, 1)
    k = max(1, int(round(d / ds)))
    if n <= 2 * k:
        return
    tangent = normalize(np.gradient(points, axis=0))
    before, after = tangent[: n - 2 * k], tangent[2 * k:]
    middle = normal[k: n - k]
    before = before - np.einsum("ij,ij->i", before, middle)[:, None] * middle
    after = after - np.einsum("ij,ij->i", after, middle)[:, None] * middle
    turn = np.abs(np.arctan2(np.einsum("ij,ij->i", np.cross(before, after), middle),
                             np.einsum("ij,ij->i", before, after)))
    bend = np.where(seen[k: n - k], turn / (2 * k * ds), 0.0)  # a hidden stretch's turn is a guess
    worst = int(np.argmax(bend))
    if bend[worst] * d >= 1.0:
        at = points[k + worst][None]
        pixel, _ = camera.project(at)
        scale = float(pixels_per_world_unit(camera, at)[0]) if kind == "px" else 1.0
        raise OffsetError(float(u[k + worst]), pixel[0], scale / bend[worst], scale * d,
                          unit="px" if kind == "px" else "world")


def _resample_nan(points: np.ndarray, values: np.ndarray, n: int):
    """_resample for values (m, k) whose rows may be NaN: NaN rows stay NaN where they lie."""
    unknown = ~np.isfinite(values).all(axis=1)
    filled = np.where(unknown[:, None], 0.0, values)
    u, out, (resampled, mask), length = _resample(points, [filled, unknown[:, None].astype(float)], n)
    resampled[mask[:, 0] > 0.5] = np.nan
    return u, out, (resampled,), length


def _seen(camera: Camera, raycaster: Raycaster, points: np.ndarray, scale: float) -> np.ndarray:
    """(n,) bool: the camera's ray toward each point meets nothing before it."""
    eye = camera.toward_eye(points)
    if camera.orthographic:
        _, depth = camera.project(points)
        origins = points + eye * (depth[:, None] + 1.0)
    else:
        origins = np.broadcast_to(np.asarray(camera.location, dtype=np.float64), points.shape)
    distance = np.linalg.norm(points - origins, axis=1)
    hits = raycaster.first_hits(origins, -eye)
    return ~hits.hit | (hits.t >= distance - 1e-3 * max(scale, 1e-9))
