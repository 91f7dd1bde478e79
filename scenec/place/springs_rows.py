"""The relaxed strip's rows across (issue 10; springs.py relaxes its centre line): each row laid
square to the relaxed centre line, straight across as a plank where the strip is stiff across
(or the model as high as half the strip's width), level where it lifted off, twisted only
between where it rests, and the rows resampled evenly by the relaxed arc length.

  rest_across     a resting row as a plank in the terrain's plane, or as it was
  cross_sections  every row of the relaxed strip, resampled by arc length (uses the others)
  twist           a stiff strip's slope across, set by where it rests
  bends_across    whether a plank across some row stands off it (a strip stiff across that
                  lies on the terrain everywhere is still relaxed)
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..geometry.ops import normalize


def resample(arc: np.ndarray, target: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values (K, ...) given at arc (K,) non-decreasing, linearly interpolated at target (m,)."""
    flat = values.reshape(len(arc), -1)
    out = np.stack([np.interp(target, arc, flat[:, i]) for i in range(flat.shape[1])], axis=1)
    return out.reshape((len(target),) + values.shape[1:])


def rest_across(moved: np.ndarray, centre: np.ndarray, tangent: np.ndarray, across: np.ndarray,
                 toward: np.ndarray, height: float, rigid: bool,
                 route: np.ndarray | None = None) -> np.ndarray:
    """(K, J, 3) the rows moved (K, J, 3) as they rest across the strip: a row that is straight
    (within 2% of h of a line), or with `rigid` every row, becomes the straight line through its
    centre (K, 3) along the terrain's slope across there (the central difference), square to the
    relaxed `tangent` (K, 3) in the plane of its direction `across` (K, 3), each point at its
    arc length from the centre along the row (so the row keeps its width), and above the row's
    points to 2% of h (the slope held between the chords from the centre to them). A stiff tube lying
    across the top of a ball touches it along one line and stays round; one lying at a table's
    front edge sticks out over it level instead of bending down the front face. `toward` (K, 3):
    the side the strip's top faces (the eye). route (K, 3): the terrain's direction along the
    strip under each row (`tangent` when None): with the terrain's direction across at the centre
    it spans the terrain's plane there, and the plank lies in it, square to `tangent` (a row not
    square to the route, on a floor under a tube rising off it, is level across, not tilted by
    the rise)."""
    K, J, _ = moved.shape
    B = across - np.einsum("ij,ij->i", across, tangent)[:, None] * tangent
    B /= np.maximum(np.linalg.norm(B, axis=1, keepdims=True), 1e-300)
    N = np.cross(tangent, B)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    N *= np.where(np.einsum("ij,ij->i", N, toward) < 0, -1.0, 1.0)[:, None]
    offset = moved - centre[:, None]
    a = np.einsum("kjd,kd->kj", offset, B)  # across, up from the strip and along it (K, J)
    n = np.einsum("kjd,kd->kj", offset, N)
    side = np.einsum("kjd,kd->kj", offset, tangent)
    mid = J // 2
    # the plank's direction: in the terrain's plane at the centre (spanned by the route and the
    # row's central difference), square to the tangent; its slope m against B
    plane = np.cross(tangent if route is None else route, moved[:, mid + 1] - moved[:, mid - 1])
    D = np.cross(plane, tangent)
    da, dn = np.einsum("kd,kd->k", D, B), np.einsum("kd,kd->k", D, N)
    m = np.where(np.abs(da) > 1e-12 * np.linalg.norm(D, axis=1), dn / np.where(da != 0, da, 1.0), 0.0)
    straight = np.sqrt((n - m[:, None] * a) ** 2 + side ** 2).max(axis=1) <= 0.02 * height
    # a rigid row may not cut into the row under it by more than 2% of h (the contact surface's
    # own ripples): its slope is held between the steepest chords from the centre to the row's
    # points on either side (none where the centre lies in a dip across, which the row keeps)
    # (the row's points are met along the route, in the terrain's plane: a level row on the floor
    # under a strip rising off it is not under a level plank there; met along the rising tangent
    # it was, and held the plank to the tangent's tilt, into the floor at one edge)
    a, n = _along_route(offset, tangent, route, B, N, a, n)
    ratio = (n - 0.02 * height) / np.where(np.abs(a) > 1e-12, a, np.inf)
    low = np.max(np.where(a > 1e-12, ratio, -np.inf), axis=1)
    high = np.min(np.where(a < -1e-12, ratio, np.inf), axis=1)
    clear = low <= high + 1e-12
    m = np.where(clear, np.clip(m, low, high), m)
    rigid = rigid & clear
    step = np.linalg.norm(np.diff(moved, axis=1), axis=2)
    arc = np.concatenate([np.zeros((K, 1)), np.cumsum(step, axis=1)], axis=1)
    along = (arc - arc[:, mid:mid + 1]) / np.sqrt(1.0 + m * m)[:, None]
    line = centre[:, None] + along[:, :, None] * (B + m[:, None] * N)[:, None]
    return np.where((straight | rigid)[:, None, None], line, moved)


def _along_route(offset: np.ndarray, tangent: np.ndarray, route: np.ndarray | None, B: np.ndarray,
                 N: np.ndarray, a: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, n) (K, J): the row's points' offsets (K, J, 3) from its centre, moved along the route
    (K, 3) to the plane square to the tangent (K, 3) through the centre, across (B) and up (N);
    the given a, n (moved along the tangent) where there is no route or it is within 60 degrees
    of square to the tangent."""
    if route is None:
        return a, n
    cos = np.einsum("kd,kd->k", route, tangent)
    ok = np.abs(cos) >= 0.5
    t = -np.einsum("kjd,kd->kj", offset, tangent) / np.where(ok, cos, 1.0)[:, None]
    moved = offset + t[:, :, None] * route[:, None]
    return (np.where(ok[:, None], np.einsum("kjd,kd->kj", moved, B), a),
            np.where(ok[:, None], np.einsum("kjd,kd->kj", moved, N), n))


def frame(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(tangent, across) (K, 3) unit: the rows' (K, J, 3) centre line's tangent, and the
    direction from each row's first point to its last, square to it."""
    J = rows.shape[1]
    T = np.gradient(rows[:, J // 2], axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1, keepdims=True), 1e-300)
    B = rows[:, -1] - rows[:, 0]
    B -= np.einsum("ij,ij->i", B, T)[:, None] * T
    return T, B / np.maximum(np.linalg.norm(B, axis=1, keepdims=True), 1e-300)


def bends_across(rows: np.ndarray, camera: Camera, height: float) -> bool:
    """Whether a rigid plank across some row (K, J, 3) stands off it by more than 2% of h."""
    J = rows.shape[1]
    T, B = frame(rows)
    centre = rows[:, J // 2]
    plank = rest_across(rows, centre, T, B, camera.toward_eye(centre), height, True)
    return bool(np.linalg.norm(plank - rows, axis=2).max(initial=0.0) > 0.02 * height)


def cross_sections(rows: np.ndarray, moved: np.ndarray, lifted: np.ndarray, camera: Camera,
                    sketch, image_u: np.ndarray, u: np.ndarray, height: float, rigid: bool):
    """(grid (K, J, 3), lifted (K,), u (K,)): the moved rows resampled evenly along the relaxed
    centre line's arc length and turned with it where it lifted off the terrain, each row's
    lifted weight, and the unrelaxed surface's u it came from.

    Where the strip lies on the terrain a row keeps its shape (it follows the terrain across), but
    a straight row is turned square to the relaxed centre line (rest_across): the contact
    stage's rows are square to the sketch in the image, which on a plane seen in perspective is
    up to 25 degrees off square in the world, and a tube's rings would lean by as much. A strip
    stiff across (`rigid`) is straight across everywhere. Where it lifted (lifted (K,) = 1: 0.1 h
    or more) it is a straight segment across, level and normal to the relaxed tangent, turned the
    way the sketch's normal points in the image. Over a gap the unrelaxed route runs down a wall
    and along the floor and its rows lie across those, not across the bridge; and the rows that
    stood on the walls crowd at the bridge's ends, so
    the rows are laid out again evenly by arc length."""
    K, J, _ = rows.shape
    c0 = rows[:, J // 2]
    T0, B0 = frame(rows)
    across = np.einsum("kjd,kd->kj", rows - c0[:, None], B0)  # each point's offset across
    c1 = moved[:, J // 2]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c1, axis=0), axis=1))])
    arc += 1e-12 * max(float(arc[-1]), 1e-300) * np.arange(K)  # strictly increasing for interp
    target = np.linspace(0.0, float(arc[-1]), K)
    # the tangent of the evenly resampled centre line, at every row (rows crowded at one place
    # share it: their own differences are noise)
    T1 = np.gradient(resample(arc, target, c1), axis=0)
    T1 = resample(target, arc, T1)
    T1 /= np.maximum(np.linalg.norm(T1, axis=1, keepdims=True), 1e-300)
    level = np.cross(T1, [0.0, 1.0, 0.0])
    steep = np.linalg.norm(level, axis=1) < 0.3  # a tangent near vertical: keep the old across
    B1 = np.where(steep[:, None], B0, level)
    B1 -= np.einsum("ij,ij->i", B1, T1)[:, None] * T1
    B1 /= np.maximum(np.linalg.norm(B1, axis=1, keepdims=True), 1e-300)
    here, _ = camera.project(c1)
    ahead, _ = camera.project(c1 + 1e-3 * np.abs(across).max() * B1)
    _, normal, _ = sketch.evaluate(image_u)
    # the level segments run the way the rows they blend with run (first point to last: the
    # contact stage's left to right of the sketch); a row seen nearly edge on has no way of its
    # own, and takes the sketch's normal in the image (its opposite way made the blend of the
    # two a row of no width, a pinch in a snake on a riser, and past half a reversed row)
    own = moved[:, -1] - moved[:, 0]
    size = np.linalg.norm(own, axis=1)
    seen = size >= 0.25 * float(np.median(size))
    flip = np.where(seen, np.einsum("ij,ij->i", B1, own) < 0,
                    np.where(steep, np.einsum("ij,ij->i", B1, B0) < 0,
                             np.einsum("ij,ij->i", ahead - here, normal) < 0))
    B1[flip] *= -1.0
    # the strip's half width in the world, as the contact stage made it (the rows bent over a
    # corner are narrower across)
    half = float(np.median(0.5 * (across[:, -1] - across[:, 0])))
    straight = c1[:, None] + (np.linspace(-half, half, J)[None, :, None]) * B1[:, None]
    # resting rows square to the relaxed centre line, as rigid planks across where `rigid`
    laid = rest_across(moved, c1, T1, B0, camera.toward_eye(c1), height, rigid, T0)
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", T0, T1), -1.0, 1.0)))
    if rigid:  # twisting only between where it rests (and not at an edge, where the route turned)
        laid, straight = twist(laid, (laid != moved).any(axis=(1, 2)), straight, c1, T1, arc,
                                (lifted < 0.2) & (turn < 30.0))
    moved = laid
    # a row also lies across the relaxed line where its centre line turned beside a lifted one (a
    # resting row at the edge of a gap, where the route turned down the wall and the bridge goes
    # on straight)
    reach = max(int(round(half / max(float(arc[-1]) / max(K - 1, 1), 1e-300))), 1)
    near = sliding_max(lifted, reach)
    lifted = np.maximum(lifted, np.clip(turn / 20.0, 0.0, 1.0) * near)
    w = lifted[:, None, None]
    laid = (1.0 - w) * moved + w * straight
    return resample(arc, target, laid), np.interp(target, arc, lifted), np.interp(target, arc, u)


def twist(laid: np.ndarray, planks: np.ndarray, straight: np.ndarray, centre: np.ndarray,
           tangent: np.ndarray, arc: np.ndarray, resting: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A strip stiff across twists like a torsion bar. The planks (planks (K,) of laid (K, J, 3))
    that rest on the terrain (resting (K,)) set the slope across, each the median of those within
    the strip's width of it (at least 3 of them, or nothing changes); every row, a plank or a
    lifted row's level segment (straight (K, J, 3)), lies across at that slope, interpolated
    along the centre line's arc length (K,) between the resting planks and constant past the
    last, square to the relaxed `tangent` (K, 3), through its `centre` (K, 3), keeping its
    offsets along itself, all running the way most of them ran. A stiff tube touching a ball's
    front slope turned 23 degrees across over half a metre, from level rows in the air to the
    slope where it touched, and the twist sheared its cross-section by 15%."""
    # a plank rests on a support no steeper across than 45 degrees: on a log's flank, where a
    # strip seen from the side ran along the log, the planks stood nearly on edge, and carried
    # past them (a free end keeps the last support's slope) they stood the strip's start on its
    # edge over the floor, and the clearance lifted it along its sideways normal by 26 units
    own = laid[:, -1] - laid[:, 0]  # each row's way, first point to last
    across = normalize(own)
    anchor = planks & resting & (np.abs(across[:, 1]) <= np.sqrt(0.5))
    if anchor.sum() < 3:  # a plank on a nose or a riser seen edge on: too few to set a slope
        return laid, straight
    D = across[anchor]
    D *= np.where(D @ D[0] < 0, -1.0, 1.0)[:, None]  # one way (a row seen edge on may run back)
    # each resting plank's slope is the median of those within the strip's width of it along the
    # strip: the last rows resting at a table's edge lean over it, and the overhang took their lean
    width = float(np.median(np.linalg.norm(own, axis=1)))
    a = arc[anchor]
    near = np.abs(a[:, None] - a[None, :]) <= width
    D = np.nanmedian(np.where(near[:, :, None], D[None, :, :], np.nan), axis=1)
    D = np.stack([np.interp(arc, a, D[:, c]) for c in range(3)], axis=1)
    D -= np.einsum("ij,ij->i", tangent, D)[:, None] * tangent
    D /= np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-300)
    # the way most rows run (the contact stage's left to right of the sketch), every row alike
    along = D * (-1.0 if np.sign(np.einsum("ij,ij->i", D, own)).sum() < 0 else 1.0)
    offset = np.einsum("kjd,kd->kj", laid - centre[:, None], across)
    laid = np.where(planks[:, None, None], centre[:, None] + offset[:, :, None] * along[:, None], laid)
    half = 0.5 * np.linalg.norm(straight[:, -1] - straight[:, 0], axis=1)
    J = straight.shape[1]
    offsets = np.linspace(-1.0, 1.0, J)[None, :] * half[:, None]
    straight = centre[:, None] + offsets[:, :, None] * along[:, None]
    return laid, straight


def sliding_max(x: np.ndarray, reach: int) -> np.ndarray:
    """(n,) the largest of x[i - reach .. i + reach], the ends repeated past them (scipy's
    maximum_filter1d(x, 2 reach + 1, mode="nearest"), exact; scipy.ndimage costs ~0.1 s to
    import)."""
    padded = np.pad(x, reach, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * reach + 1).max(axis=1)
