"""The strip's centre line as an elastic beam on fixed lines, and its rest state (paper §3.2
extended, issue 10; springs.py lays the beam on the contact surface and checks it).

Masses p_k = c_k + s_k V_k on fixed unit lines V_k. The energy, per unit weight:

  stiffness  (D / w) / 2 sum |P_k (t_k - t_(k-1))|^2 / l_k over the joints, t the unit tangents,
             l the mean of the two segments' current lengths and P_k the projection onto the
             surface of lines there (the part of a turn across it is the sketch's own curve):
             (D / w) / 2 int kappa^2 ds of an Euler-Bernoulli beam, zero for every straight
             line however the masses are spaced;
  bending    (B / w) / 2 int |kappa'|^2 ds, the change of curvature between joints;
  stretch    an axial spring past _STRETCH times a segment's length on the terrain or at the
             start (masses on fixed lines could otherwise run off along them);
  weight     dead loads along world -y, each mass carrying half of each segment beside it,
             lagged one pass so that at rest they are the beam's own lengths.

settle() minimises it from a start (taut: the taut string over the terrain; rigid: the straight
plank at rest, along a straight sketch) by Gauss-Newton passes, each a quadratic minimised in the
step under box bounds by springs_solve.box_minimum, then a line search, a stiff beam from the
taut string by continuation in its stiffness; coefficients() says what `stiffness` and `bending`
mean.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from .springs_solve import box_minimum

# Gauss-Newton passes (each a bounded quadratic solve) before the relaxation gives up
_PASSES = 60
# projected Newton iterations in one pass: it takes a few, more means it stalls
_PER_SOLVE = 150
# beyond this stiffness or bending the strip is straight to rounding anyway, and 1e309 (inf) must
# not reach the solver
LARGEST = 1e4
# how far a segment may grow past its length on the terrain: enough for a straight bridge to tilt
# onto its supports, little enough that a free end cannot run off along its lines
_STRETCH = 1.5
# a beam whose stiffness k h is this many times its length is rigid to 1e-4 h (coefficients)
RIGID = 10.0


def coefficients(stiffness: float, bending: float, height: float,
                 length: float = np.inf) -> tuple[float, float]:
    """(D / w, B / w): with `stiffness k` a free end k h long droops by h (a cantilever droops
    w l^4 / (8 D), so D / w = k^4 h^3 / 8); bending spreads curvature changes over about kb h.

    Both are capped where a beam `length` long is rigid to the eye: k h = RIGID length droops
    its whole length by h / RIGID^4 (1e-4 h). A stiffer beam looks the same, and its factors are
    the worse conditioned: the beam's rigid motions (its tilt onto its supports, which only the
    weight drives) lie below the bending modes by D / (w l^4), and at k = 1000 that ratio left
    the quadratic solve's step noise (a straight beam stopped in the air over a ball)."""
    top = min(LARGEST, RIGID * length / height)
    k, kb = min(float(stiffness), top), min(float(bending), top)
    return k**4 * height**3 / 8.0, kb**6 * height**5


class Beam:
    """The strip's centre line as an elastic beam on fixed lines (module docstring): points
    p_k = c_k + s_k V_k, with its energy's value and Gauss-Newton model in s.

    c, V: (K, 3) the unrelaxed centres and unit lines; D, B: the stiffness and bending
    coefficients per weight (coefficients). The stiffness and bending terms weigh by the current
    lengths (a beam pulled toward the eye along converging rays gets shorter and bends more
    sharply for the same turns). The loads are dead loads, each mass carrying half of each
    segment beside it, lagged: lag(s) fixes them at s, and settle() lags them again after each
    pass, so at rest they are the lengths the beam has (fixed loads let masses slide down the
    beam and pile their weight at its belly: a beam seen along its length, its rays running
    nearly along it, sagged four times too far; loads that follow the lengths within a pass let
    it shrink toward the eye to weigh less). settle(s) also fixes the longest each segment may
    become."""

    def __init__(self, c: np.ndarray, V: np.ndarray, D: float, B: float, height: float):
        self.c, self.V, self.D, self.B = c, V, D, B
        K = len(c)
        # no segment may grow past _STRETCH times its length on the terrain or at the start: an
        # axial spring past that length, stiff enough that the whole weight stretches it by about
        # 0.1% (stiffer, it would make the passes' factors needlessly ill-conditioned)
        self.drape, self.height = np.linalg.norm(np.diff(c, axis=0), axis=1), height
        self.axial = 1e3 * float(self.drape.sum())
        three = sp.identity(3, format="csr")
        # joints j = 1..K-2 turn from segment j-1 to j; curvature changes between joints
        diff1 = sp.diags([-1.0, 1.0], [0, 1], shape=(K - 2, K - 1))
        diff2 = sp.diags([-1.0, 1.0], [0, 1], shape=(max(K - 3, 0), K - 2))
        # the beam bends only within its surface of lines: the part of a turn across it (the
        # normal n of the plane through the lines on either side of a joint) is the curve the
        # user sketched in the image, which the beam follows for free. For a straight sketch the
        # lines are one plane and nothing is left out; along a curved one, a stiff beam is
        # "straight" when it is a geodesic of the cone of rays (it would otherwise leave the
        # terrain, pulled toward the eye or away, to straighten the sketch's own curve)
        n = np.cross(V[:-2], V[2:])
        weak = np.linalg.norm(n, axis=1) < 1e-9  # parallel lines: the plane holds the chord
        n[weak] = np.cross(V[1:-1][weak], c[2:][weak] - c[:-2][weak])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        blocks = np.eye(3) - n[:, :, None] * n[:, None, :]  # (K - 2, 3, 3): I - n n^T per joint
        rows = np.repeat(np.arange(3 * len(n)), 3)
        cols = (3 * np.arange(len(n))[:, None, None] + np.zeros((1, 3, 1), int) + np.arange(3)).ravel()
        across = sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(3 * len(n), 3 * len(n)))
        self.turn = (across @ sp.kron(diff1, three, format="csr")).tocsr()
        self.change = sp.kron(diff2, three, format="csr")
        self.mean1 = abs(diff1) * 0.5  # segment lengths -> joint lengths
        self.mean2 = abs(diff2) * 0.5  # joint lengths -> lengths between joints
        self.settle(np.zeros(K))

    def points(self, s: np.ndarray) -> np.ndarray:
        return self.c + s[:, None] * self.V

    def _tangents(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = np.diff(self.points(s), axis=0)
        length = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
        return d / length[:, None], length

    def settle(self, s: np.ndarray) -> None:
        """Fix the longest lengths at the start s, and the loads (lag)."""
        _, length = self._tangents(s)
        self.longest = np.maximum(self.drape, length) * _STRETCH + 1e-6 * self.height
        self.scale = np.sqrt(self.axial / self.longest)
        self.lag(s)

    def lag(self, s: np.ndarray) -> None:
        """Fix the loads at the offsets s: each mass carries half of each segment beside it."""
        _, length = self._tangents(s)
        self.load = np.zeros(len(self.c))
        self.load[:-1] += 0.5 * length
        self.load[1:] += 0.5 * length
        self.weight = float(length.sum())

    def _gravity(self, s: np.ndarray) -> tuple[float, np.ndarray]:
        """(sum m_k y_k, its gradient in s): the fixed loads' height."""
        return float(self.load @ self.points(s)[:, 1]), self.load * self.V[:, 1]

    def _terms(self, s: np.ndarray):
        t, length = self._tangents(s)
        joint = np.maximum(self.mean1 @ length, 1e-300)
        turn = self.turn @ t.ravel()  # (3 (K - 2),)
        a = np.sqrt(self.D / joint)
        kappa = turn / np.repeat(joint, 3)
        between = np.maximum(self.mean2 @ joint, 1e-300)
        b = np.sqrt(self.B / between)
        change = self.change @ kappa
        return t, length, joint, turn, a, kappa, between, b, change

    def _stretch(self, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        weight = self.scale * (length > self.longest)
        return weight, weight * (length - self.longest)

    def value(self, s: np.ndarray) -> float:
        t, length, _, turn, a, _, _, b, change = self._terms(s)
        rb, rc = np.repeat(a, 3) * turn, np.repeat(b, 3) * change
        _, rs = self._stretch(length)
        return 0.5 * float(rb @ rb + rc @ rc + rs @ rs) + self._gravity(s)[0]

    def model(self, s: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """(H, g): the Gauss-Newton Hessian and the gradient of E at s."""
        t, length, joint, turn, a, kappa, between, b, change = self._terms(s)
        K = len(self.c)
        # d t_k / d s: (I - t t^T) (V_(k+1) ds_(k+1) - V_k ds_k) / l_k;  d l_k: t . (same)
        def project(V):
            return (V - np.einsum("ij,ij->i", t, V)[:, None] * t) / length[:, None]

        rows = np.arange(3 * (K - 1))
        seg = rows // 3
        Jt = sp.csr_matrix((np.concatenate([-project(self.V[:-1]).ravel(), project(self.V[1:]).ravel()]),
                            (np.concatenate([rows, rows]), np.concatenate([seg, seg + 1]))),
                           shape=(3 * (K - 1), K))
        index = np.arange(K - 1)
        Jl = sp.csr_matrix((np.concatenate([-np.einsum("ij,ij->i", t, self.V[:-1]),
                                            np.einsum("ij,ij->i", t, self.V[1:])]),
                            (np.concatenate([index, index]), np.concatenate([index, index + 1]))),
                           shape=(K - 1, K))
        Jjoint = self.mean1 @ Jl  # (K - 2, K)
        spread = sp.kron(sp.identity(K - 2), np.ones((3, 1)), format="csr")  # a joint's scalar to its 3 rows
        Jturn = self.turn @ Jt
        # r_b = a(joint) turn, a = sqrt(D / joint)
        Jb = (sp.diags(np.repeat(a, 3)) @ Jturn
              + sp.diags(turn * np.repeat(-0.5 * a / joint, 3)) @ spread @ Jjoint)
        rb = np.repeat(a, 3) * turn
        weight, rs = self._stretch(length)
        Js = sp.diags(weight) @ Jl
        H = (Jb.T @ Jb + Js.T @ Js).tocsr()
        g = Jb.T @ rb + Js.T @ rs
        if self.B > 0 and K > 3:
            Jkappa = (sp.diags(np.repeat(1.0 / joint, 3)) @ Jturn
                      - sp.diags(turn * np.repeat(1.0 / joint**2, 3)) @ spread @ Jjoint)
            spread2 = sp.kron(sp.identity(K - 3), np.ones((3, 1)), format="csr")
            Jc = (sp.diags(np.repeat(b, 3)) @ self.change @ Jkappa
                  + sp.diags(change * np.repeat(-0.5 * b / between, 3)) @ spread2 @ self.mean2 @ Jjoint)
            rc = np.repeat(b, 3) * change
            H = H + (Jc.T @ Jc).tocsr()
            g = g + Jc.T @ rc
        return H.tocsr(), g + self._gravity(s)[1]


def upper_hull(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n,) the upper convex hull of the points (x, y) (x non-decreasing) evaluated at x: the
    taut string laid over them from above."""
    keep = _hull_vertices(x, y)
    return np.interp(x, x[keep], y[keep])


def _hull_vertices(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The indices of the upper convex hull's vertices of the points (x, y), x non-decreasing."""
    keep: list[int] = []
    for i in range(len(x)):  # Andrew's monotone chain, upper half: O(n)
        while len(keep) >= 2:
            a, b = keep[-2], keep[-1]
            if (x[b] - x[a]) * (y[i] - y[a]) - (y[b] - y[a]) * (x[i] - x[a]) >= 0:
                keep.pop()  # b lies on or under the chord from a to i
            else:
                break
        keep.append(i)
    return np.asarray(keep)


def taut(beam: Beam, image_u: np.ndarray, eye: np.ndarray | None, view: np.ndarray,
         free: np.ndarray) -> np.ndarray:
    """(K,) offsets that lay the beam over its terrain as a taut string from above: straight
    between the points it rests on, which are the upper convex hull of the terrain in the image
    coordinate along the sketch image_u (K,) and the inverse depth (a straight line's inverse
    depth is affine in the image along a straight sketch; for an orthographic camera, or lines
    that are not rays, eye None, the depth itself is). A stiff beam dropped on the terrain comes
    to rest near it; starting from the drape, every path to the bridge passes sharper kinks.
    Each stretch of `free` (K,) masses is laid over on its own, from the held masses on either
    side of it (which stay where they are)."""
    depth, rate, key, x = _image_and_depth(beam, image_u, eye, view)
    hull = key.copy()
    edges = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(np.int8), [0]])))
    for first, end in zip(edges[::2], edges[1::2], strict=True):  # the free stretches: a few
        a, b = max(first - 1, 0), min(end + 1, len(key))  # with the held mass on each side
        hull[a:b] = upper_hull(x[a:b], key[a:b])
    return _offsets(hull, depth, rate, eye)


def _image_and_depth(beam: Beam, image_u: np.ndarray, eye: np.ndarray | None, view: np.ndarray):
    """(depth, rate, key, x) (K,): each mass's depth where its line starts, its depth per unit
    offset along its line (< 0: the lines run toward the eye), the key in which straight lines
    are straight over x, the image coordinate along the sketch (the inverse depth for rays from
    the eye, else -depth)."""
    depth = (beam.c - (eye if eye is not None else 0.0)) @ view
    rate = beam.V @ view
    key = 1.0 / np.maximum(depth, 1e-12) if eye is not None else -depth
    x = np.maximum.accumulate(image_u) + 1e-12 * np.arange(len(image_u))
    return depth, rate, key, x


def _offsets(key: np.ndarray, depth: np.ndarray, rate: np.ndarray, eye: np.ndarray | None) -> np.ndarray:
    """(K,) the offsets along the lines that put the masses at the keys (K,)."""
    target = 1.0 / key if eye is not None else -key
    return np.where(np.abs(rate) > 1e-9, (target - depth) / np.where(np.abs(rate) > 1e-9, rate, 1.0), 0.0)


def rigid(beam: Beam, image_u: np.ndarray, eye: np.ndarray | None, view: np.ndarray,
          lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """(K,) the offsets of a rigid straight beam at rest on the terrain, or None.

    For lines in one plane (a straight sketch), a straight beam is key = a + b x, and it may not
    pass the terrain: a + b x_k >= key_k. Its height is affine in the depth 1 / key along each ray,
    so its weight's potential is concave in (a, b) and its least value over that convex set lies
    at a vertex: the line through two neighbouring vertices of the terrain's upper hull, one edge
    of the taut string extended (a plank resting on two points). Each edge is tried, weighed with
    its own segment lengths; an edge whose line leaves the masses' bounds (lo, hi) or runs behind
    the eye is no rest state. The beam is stiff where this is its start: from the taut string, a
    stiff beam has to straighten its kinks first, and its tilt onto the supports (a rigid motion
    that only its weight drives) is what Gauss-Newton passes find last."""
    depth, rate, key, x = _image_and_depth(beam, image_u, eye, view)
    vertices = _hull_vertices(x, key)
    if len(vertices) < 2:
        return None
    i, j = vertices[:-1], vertices[1:]
    slope = (key[j] - key[i]) / (x[j] - x[i])
    lines = key[i][:, None] + slope[:, None] * (x[None, :] - x[i][:, None])  # (edges, K)
    ok = (lines > 0).all(axis=1) if eye is not None else np.ones(len(i), dtype=bool)
    best, lowest = None, np.inf
    tol = 1e-6 * beam.height
    for e in np.flatnonzero(ok):  # the hull's edges: a few
        s = _offsets(lines[e], depth, rate, eye)
        if not (np.all(s >= lo - tol) and np.all(s <= hi + tol)):
            continue
        p = beam.points(s)
        length = np.linalg.norm(np.diff(p, axis=0), axis=1)
        potential = 0.5 * float(length @ (p[:-1, 1] + p[1:, 1]))
        if potential < lowest:
            best, lowest = np.clip(s, lo, hi), potential
    return best


def settle(beam: Beam, lo: np.ndarray, hi: np.ndarray, free: np.ndarray, steps: int,
           height: float, start: np.ndarray | None = None,
           tick: Callable[[int], None] | None = None,
           stiffen: bool = True) -> tuple[np.ndarray, int, int, bool]:
    """(s, iterations, rounds, converged): the beam's offsets at rest with lo <= s <= hi (K,)
    (-inf / inf: open) and the masses outside `free` (K,) bool held at 0, from the offsets
    start (K,) (default 0), in at most `steps` solver iterations over all passes.

    With `stiffen` a stiff beam is brought to rest by continuation: first as one whose stiffness
    k h is its own length (it tilts onto its supports in a few passes), then four times stiffer
    from there each time (k twice) up to its own. Its tilt onto the supports is a rigid motion
    that only the weight drives, whose Gauss-Newton model is flat while its bending modes are up
    to D / (w l^4) steeper: started at k = 1000 the passes crawled (a tube over a stair's top
    balanced there in the air)."""
    K = len(lo)
    cap = max(float(beam.longest.sum()), 1e-9)
    low = np.where(free, np.clip(lo, -cap, cap), 0.0)
    high = np.where(free, np.clip(hi, -cap, cap), 0.0)
    s = np.clip(np.zeros(K) if start is None else start, low, high)
    beam.settle(s)
    soft = float(beam.drape.sum()) ** 4 / (8.0 * height)  # D / w where k h is the length
    stages = [beam.D]
    while stiffen and stages[-1] > 16.0 * soft:
        stages.append(stages[-1] / 16.0)
    iterations = rounds = 0
    for stiffness in reversed(stages):  # the last is the beam's own
        beam.D = stiffness
        s, used, passes, solved = _passes(beam, low, high, free, steps - iterations, height, s, tick)
        iterations, rounds = iterations + used, rounds + passes
    return s, iterations, rounds, solved


def _passes(beam: Beam, low: np.ndarray, high: np.ndarray, free: np.ndarray, steps: int,
            height: float, s: np.ndarray,
            tick: Callable[[int], None] | None) -> tuple[np.ndarray, int, int, bool]:
    """settle()'s Gauss-Newton passes at the beam's present stiffness, from s."""
    K = len(s)
    iterations = rounds = 0
    solved = not free.any()
    before = beam.value(s)
    while free.any() and iterations < steps and rounds < _PASSES:
        # Gauss-Newton passes with a line search: each minimises the quadratic model under the
        # bounds (a small ridge keeps the factor definite), then backs off
        # along the step until the energy falls. A damped (Levenberg-Marquardt) step would not
        # do: a beam's softest mode, its sag, lies many orders below the diagonal, so any damping
        # scaled to the diagonal stops it dead.
        rounds += 1
        H, g = beam.model(s)
        # the ridge resists moving a mass by h with 1e-4 of its share of the weight; where the
        # factor fails (a nearly singular model), or its step would raise the model's energy (it
        # lost the soft modes to rounding), a thousand times more, twice at most
        ridge = 1e-4 * beam.weight / (K * height**2)
        for _ in range(3):
            # in the step itself, from 0: the model's values are then of the size of the gain,
            # not of the beam's whole bending energy, whose rounding hid the gain of a stiff one
            step, used, ok = box_minimum(H + ridge * sp.identity(K, format="csr"), g, low - s,
                                         high - s, np.zeros(K),
                                         min(_PER_SOLVE, steps - iterations), 1e-7 * height)
            iterations += used
            if tick:
                tick(used)
            predicted = -float(step @ (H @ (0.5 * step)) + g @ step)
            ok = ok and predicted >= -1e-9 * abs(before)
            if ok or iterations >= steps:
                break
            ridge *= 1e3
        if not ok:
            break
        # nothing left to gain: less than lifting the whole weight by 1e-6 h would give
        if predicted <= 1e-6 * height * beam.weight or float(np.abs(step).max()) <= 1e-6 * height:
            solved = True
            break
        alpha = 1.0
        while alpha >= 1e-4:  # the step stays inside the box for any alpha in (0, 1]
            after = beam.value(s + alpha * step)
            if after <= before - 1e-4 * alpha * predicted:
                break
            alpha *= 0.5
        if alpha < 1e-4:
            break
        s = s + alpha * step
        beam.lag(s)
        before = beam.value(s)
    return s, iterations, rounds, solved
