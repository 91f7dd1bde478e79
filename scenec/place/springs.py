"""The mass-spring relaxation of the contact surface (paper §3.2).

One mass M at every control point P_ij of the contact surface S, each with a single degree of
freedom s_ij along its unit direction V_ij: p_ij = P_ij + s_ij V_ij. By default V_ij is F1's
direction, toward the eye along the camera ray through P_ij, for both volumes
(`direction ray`); `direction normal` gives F2's masses the surface normal, as the paper does.
The default differs because at a cliff (the wall of a gap, the side of a dodecahedron) the
normals of the contact surface turn sideways, so normal-bound masses slide along the terrain
instead of rising, and the net never bridges (or runs away: scenes/bridge.place). The camera ray
always leads out of the terrain (the camera saw the terrain from there), and a move along it
keeps the model where the user sketched it in the image; an F2 volume is then offset along the
normals of the relaxed surface. The forces, projected on V_ij as the
paper prescribes (a_ij = <a*_ij, V_ij> V_ij):

  springs   k * sum over the 4 neighbours of <D_ij^kl, V_bar> / a^2: the paper's
            zero-rest-length Hooke springs (D = p_kl - p_ij), divided by the squared spacing a
            (a_u along u, a_v along v, in world units) so they discretise a membrane of tension
            k and the result does not depend on the lattice resolution, and measured along the
            bisector V_bar of the two masses' directions (see _spring_acceleration: with each
            mass's own V, converging camera rays would read as stretch). Zero rest length is kept
            because it is what makes the sheet want to be flat and taut, which is what bridges a
            gap; rest lengths would only keep its original, terrain-following length.
  bending   -kb * (the 1-2-1 second difference applied twice along u and along v) / a^4, a plate
            term over second neighbours, so that a stiff rug rounds stair corners.
  gravity   -G along V_ij (toward the terrain), so that stiffness means something: over a gap of
            width L a membrane sags M G L^2 / (8 k), less as k grows.
  damping   rho v (rho < 0), the paper's velocity damping.

Integration is semi-implicit (symplectic) Euler: v += a dt, then s += v dt with the new v. The
step is chosen from the spring, bending and mass constants: the largest eigenvalue of the
stiffness operator is bounded by Gershgorin, omega_max^2 <= (k (4/a_u^2 + 4/a_v^2) +
kb (16/a_u^4 + 16/a_v^4)) / M, and dt = 1 / omega_max (half the stability limit 2 / omega_max),
with |rho| dt <= 1. A `timestep` above the limit is corrected with a warning.

Collision: each mass stays out of the terrain along its line, s_ij >= floor_ij, with floor_ij
from Embree probes up and down the line (`Raycaster.offset_bounds`: a ray that first meets the
inside of a face started inside a solid), and its velocity into the terrain is removed.

Locality and convergence (the paper's test): at each mass, the four cross products of the vectors
to consecutive neighbours (clockwise); when the angle between consecutive cross products exceeds
`threshold` degrees, the mass is a candidate. So is a mass that does not rest on the terrain (a
net that floats must still settle). Masses within `neighborhood` index steps of a
candidate are simulated, the rest stay put; a round ends when the active masses are at rest and
rounds repeat with the candidates of the new shape until a round moves nothing (converged) or the
step cap is reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter

from ..raycast import Raycaster


@dataclass(frozen=True)
class SpringSettings:
    stiffness: float = 4.0
    mass: float = 1.0
    damping: float | None = None  # rho < 0; None: near-critical for the lattice
    neighborhood: int = 4
    threshold: float = 10.0  # degrees
    gravity: float = 1.0
    bending: float = 0.0
    steps: int = 20000
    timestep: float | None = None


@dataclass(frozen=True)
class SpringResult:
    ctrl: np.ndarray  # (nu, nv, 3) the relaxed control net
    steps: int
    rounds: int
    converged: bool
    candidates: int  # masses marked by the angle test in the first round
    timestep: float
    damping: float
    lifted: int  # control points raised so the surface clears the terrain
    penetration: float  # largest remaining penetration of the surface, world units
    corrected_timestep: bool


def _second_difference(s: np.ndarray, axis: int) -> np.ndarray:
    """1-2-1 second difference with free (mirrored) ends, as an array the shape of s."""
    pad = [(1, 1) if a == axis else (0, 0) for a in range(s.ndim)]
    p = np.pad(s, pad, mode="edge")
    sl = [slice(None)] * s.ndim
    lo, mid, hi = (list(sl) for _ in range(3))
    lo[axis], mid[axis], hi[axis] = slice(0, -2), slice(1, -1), slice(2, None)
    return p[tuple(lo)] - 2 * p[tuple(mid)] + p[tuple(hi)]


def _spring_acceleration(p: np.ndarray, dirs: np.ndarray, k: float, kb: float, mass: float,
                         gravity: float, a_u: float, a_v: float) -> np.ndarray:
    """(nu, nv) acceleration along V of every mass.

    Each spring pulls its two masses together along the bisector of their directions,
    V_bar = unit(V_a + V_b): the force on a is k <D_ab, V_bar> / a^2 and on b its opposite. With
    one V per mass, <D, V_a> on its own would also count the converging of the camera rays (F1)
    as stretch, and the net would fly toward the eye to shrink; along the bisector a move of
    both masses along their own V changes nothing, so only height differences pull."""
    scalar = np.zeros(p.shape[:2])
    for axis, a in ((0, a_u), (1, a_v)):  # the two lattice directions
        if p.shape[axis] < 2:
            continue
        d = np.diff(p, axis=axis)
        head = [slice(None)] * 3
        tail = [slice(None)] * 3
        head[axis], tail[axis] = slice(None, -1), slice(1, None)
        bisector = dirs[tuple(head)] + dirs[tuple(tail)]
        bisector /= np.linalg.norm(bisector, axis=-1, keepdims=True)
        tension = (k / a**2) * np.einsum("ijk,ijk->ij", d, bisector)
        pad_lead = [(0, 0)] * 2
        pad_trail = [(0, 0)] * 2
        pad_lead[axis], pad_trail[axis] = (1, 0), (0, 1)
        scalar += np.pad(tension, pad_trail) - np.pad(tension, pad_lead)
        if kb and p.shape[axis] >= 3:
            second = _second_difference(p, axis)
            ends = [slice(None)] * 3
            for end in (0, -1):
                ends[axis] = end
                second[tuple(ends)] = 0.0
            bend = _second_difference(second, axis)
            scalar -= (kb / a**4) * np.einsum("ijk,ijk->ij", bend, dirs)
    return scalar / mass - gravity


def linear_system(ctrl: np.ndarray, dirs: np.ndarray, k: float, kb: float, mass: float,
                  gravity: float, a_u: float, a_v: float):
    """(K, c): the accelerations of _spring_acceleration as K @ s + c over the flattened
    offsets s (index i * nv + j). Every term is linear in s (p = P + s V with V fixed), so the
    time loop is one sparse product per step instead of re-deriving the forces."""
    import scipy.sparse as sp

    nu, nv, _ = ctrl.shape
    n = nu * nv
    index = np.arange(n).reshape(nu, nv)
    flat_dirs = dirs.reshape(n, 3)
    rows, cols, vals = [], [], []
    c = np.zeros(n)
    for axis, a in ((0, a_u), (1, a_v)):  # the two lattice directions
        if ctrl.shape[axis] < 2:
            continue
        head = [slice(None)] * 2
        tail = [slice(None)] * 2
        head[axis], tail[axis] = slice(None, -1), slice(1, None)
        i, j = index[tuple(head)].ravel(), index[tuple(tail)].ravel()
        bisector = flat_dirs[i] + flat_dirs[j]
        bisector /= np.linalg.norm(bisector, axis=-1, keepdims=True)
        w = k / a**2
        base = w * np.einsum("ek,ek->e", ctrl.reshape(n, 3)[j] - ctrl.reshape(n, 3)[i], bisector)
        wi = w * np.einsum("ek,ek->e", flat_dirs[i], bisector)
        wj = w * np.einsum("ek,ek->e", flat_dirs[j], bisector)
        # tension t = base + wj s_j - wi s_i acts +t on i and -t on j
        rows += [i, i, j, j]
        cols += [j, i, j, i]
        vals += [wj, -wi, -wj, wi]
        np.add.at(c, i, base)
        np.add.at(c, j, -base)
    K = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n)) if rows else sp.csr_matrix((n, n))
    if kb:
        K, c = _add_bending(K, c, ctrl, dirs, kb, a_u, a_v)
    return K / mass, c / mass - gravity


def _add_bending(K, c, ctrl, dirs, kb: float, a_u: float, a_v: float):
    """The plate term -kb/a^4 <D2 Z D2 p, V> of _spring_acceleration, as sparse matrices."""
    import scipy.sparse as sp

    nu, nv, _ = ctrl.shape
    n = nu * nv
    flat_ctrl, flat_dirs = ctrl.reshape(n, 3), dirs.reshape(n, 3)
    for axis, a, size in ((0, a_u, nu), (1, a_v, nv)):
        if size < 3:
            continue
        # 1-2-1 second difference with edge padding (as np.pad mode="edge"), ends zeroed
        d2 = sp.diags([np.ones(size - 1), -2 * np.ones(size), np.ones(size - 1)], [-1, 0, 1],
                      shape=(size, size), format="lil", dtype=float)
        d2[0, 0], d2[size - 1, size - 1] = -1.0, -1.0
        zero_ends = sp.diags(np.r_[0.0, np.ones(size - 2), 0.0])
        one_axis = (d2.tocsr() @ zero_ends @ d2.tocsr())
        other = sp.identity(nv if axis == 0 else nu, format="csr")
        M = sp.kron(one_axis, other) if axis == 0 else sp.kron(other, one_axis)
        M = (-(kb / a**4) * M).tocsr()
        for comp in range(3):  # the three coordinates
            dc = sp.diags(flat_dirs[:, comp])
            K = K + dc @ M @ dc
            c = c + flat_dirs[:, comp] * (M @ flat_ctrl[:, comp])
    return K.tocsr(), c


def _candidates(p: np.ndarray, threshold_deg: float) -> np.ndarray:
    """The paper's test: angles between consecutive cross products of neighbour vectors."""
    nu, nv, _ = p.shape
    pad = np.pad(p, ((1, 1), (1, 1), (0, 0)), mode="edge")
    centre = pad[1:-1, 1:-1]
    around = [pad[2:, 1:-1], pad[1:-1, 2:], pad[:-2, 1:-1], pad[1:-1, :-2]]  # +u +v -u -v
    vecs = [q - centre for q in around]
    crosses = [np.cross(vecs[i], vecs[(i + 1) % 4]) for i in range(4)]
    worst = np.zeros((nu, nv))
    for i in range(4):
        a, b = crosses[i], crosses[(i + 1) % 4]
        na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
        ok = (na > 1e-15) & (nb > 1e-15)
        cos = np.einsum("ijk,ijk->ij", a, b) / np.where(ok, na * nb, 1.0)
        angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        worst = np.maximum(worst, np.where(ok, angle, 0.0))
    return worst > threshold_deg


def stable_timestep(settings: SpringSettings, a_u: float, a_v: float) -> float:
    """dt = 1 / omega_max, half of symplectic Euler's limit 2 / omega_max (Gershgorin bound)."""
    k, kb = settings.stiffness, settings.bending
    omega2 = (k * (4 / a_u**2 + 4 / a_v**2) + kb * (16 / a_u**4 + 16 / a_v**4)) / settings.mass
    return 1.0 / math.sqrt(max(omega2, 1e-300))


def relax(ctrl: np.ndarray, dirs: np.ndarray, raycaster: Raycaster,
          settings: SpringSettings) -> tuple[np.ndarray, dict]:
    """Run the mass-spring system on the control net; returns the new net and statistics.

    ctrl: (nu, nv, 3) control points P_ij; dirs: (nu, nv, 3) unit directions V_ij."""
    nu, nv, _ = ctrl.shape
    a_u = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).mean()) if nu > 1 else 1.0
    a_v = float(np.linalg.norm(np.diff(ctrl, axis=1), axis=-1).mean()) if nv > 1 else 1.0
    a_u, a_v = max(a_u, 1e-9), max(a_v, 1e-9)
    limit = stable_timestep(settings, a_u, a_v)
    corrected = settings.timestep is not None and settings.timestep > 2.0 * limit
    dt = limit if settings.timestep is None or corrected else settings.timestep
    omega_max = 1.0 / limit
    # near-critical damping of the long modes, bounded so that |rho| dt <= 1
    # the slowest mode of a free net pinned by its contacts: about half a wave over its length
    span = max(a_u * (nu - 1), a_v * (nv - 1), 1e-9)
    omega_min = min(math.sqrt(settings.stiffness / settings.mass) * math.pi / span, omega_max)
    if settings.damping is None:
        rho = -2.0 * omega_min  # critical damping of that mode
    else:
        rho = settings.damping
    rho = -min(abs(rho), 1.0 / dt, omega_max)
    K, c = linear_system(ctrl, dirs, settings.stiffness, settings.bending, settings.mass,
                         settings.gravity, a_u, a_v)
    K_sym = 0.5 * (K + K.T)
    energy: list[float] = []
    floor = raycaster.offset_bounds(ctrl.reshape(-1, 3), dirs.reshape(-1, 3)).reshape(nu, nv)
    # nothing below along the line (off the terrain's edge, or under coplanar faces): such a
    # mass may not fall past where it starts
    floor = np.where(np.isfinite(floor), floor, 0.0)
    s = np.maximum(np.zeros((nu, nv)), floor)
    steps = rounds = 0
    first_candidates = None
    converged = False
    rest = 1e-4 * max(a_u, a_v)
    while steps < settings.steps:
        p = ctrl + s[..., None] * dirs
        # the paper's angle test, and masses that do not rest on the terrain (they must settle)
        cand = _candidates(p, settings.threshold) | (s > floor + rest)
        if first_candidates is None:
            first_candidates = int(cand.sum())
        if not cand.any():
            converged = True
            break
        size = 2 * settings.neighborhood + 1
        active = maximum_filter(cand, size=size, mode="constant")
        before = s.copy()
        rounds += 1
        flat_s, flat_v = s.ravel().copy(), np.zeros(s.size)
        flat_floor, flat_active = floor.ravel(), active.ravel()
        while steps < settings.steps:
            acc = K @ flat_s + c + rho * flat_v
            flat_v = np.where(flat_active, flat_v + acc * dt, 0.0)
            flat_s += flat_v * dt
            below = flat_s < flat_floor
            np.copyto(flat_s, flat_floor, where=below)
            flat_v[below & (flat_v < 0)] = 0.0
            steps += 1
            if steps % 50 == 0:
                energy.append(_energy(K_sym, c, flat_s, flat_v))
                # at rest: what still moves would go less than `rest` in the slowest time scale
                if np.abs(flat_v).max() / omega_min < rest:
                    break
        s = flat_s.reshape(nu, nv)
        if np.abs(s - before).max() < 1e-4 * max(a_u, a_v):
            converged = True
            break
    stats = {"steps": steps, "rounds": rounds, "converged": converged,
             "candidates": first_candidates or 0, "timestep": dt, "damping": rho,
             "corrected_timestep": corrected, "energy": energy}
    return ctrl + s[..., None] * dirs, stats


def _energy(K_sym, c, s: np.ndarray, v: np.ndarray) -> float:
    """Kinetic plus potential energy per unit mass, the potential of K_sym s + c (K is
    symmetric up to the small difference of the bisector weights on either end of a spring)."""
    return float(0.5 * v @ v - 0.5 * s @ (K_sym @ s) - c @ s)
