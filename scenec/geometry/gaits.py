"""A model's own periodic motion in its flat frame (paper §4.3's two-level locomotion): the ant's
legs stepping and the snake's lateral undulation, as pure functions of the distance travelled.

Distance `d` is measured along the model's +x (its direction of travel) in the builder's units,
from where the path starts. The frame these functions pose in moves with the model: a point
fixed on the path is at x = X - d for a path coordinate X. So a foot in stance moves back at
exactly dx/dd = -1 (it stays where it stands on the path), and the snake's wave is a fixed
curve z = f(X) of the path coordinate that the body slides along (each point follows its track).
"""

from __future__ import annotations

import numpy as np

from . import ops
from .mesh import Mesh

# Each leg's stance begins at (its offset + d / stride) = 0 mod 1, legs in shapes.ANT_LEGS
# order (side z < 0 hind, middle, front; then side z > 0). Tripod: hind and front of one side
# with the other side's middle; tetrapod: three pairs a third apart; wave: one leg at a time,
# hind to front (the insect's metachronal wave), then the other side.
PATTERNS = {
    "tripod": ((0.0, 0.5, 0.0, 0.5, 0.0, 0.5), 0.5),
    "tetrapod": ((0.0, 1 / 3, 2 / 3, 1 / 3, 2 / 3, 0.0), 2 / 3),
    "wave": ((0.0, 1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6), 5 / 6),
}


def leg_phases(distance: float, stride: float, phase: float, offsets) -> np.ndarray:
    """(6,) float in [0, 1): where each leg is in its cycle; [0, duty) is stance."""
    return np.mod(distance / stride + phase - np.asarray(offsets, dtype=np.float64), 1.0)


def foot_offsets(phases: np.ndarray, stride: float, duty: float, lift: float) -> np.ndarray:
    """(6, 3) float: each foot's move from its rest point at leg phases `phases` (6,).

    In stance (phase < duty) the foot runs from +stroke/2 to -stroke/2 along x, stroke = duty *
    stride, at one unit back per unit forward of the body: it stays put on the path. In swing
    it returns forward on a half-cosine, lifted by lift * sin(pi t) (t in [0, 1] over the swing).
    """
    stroke = duty * stride
    stance = phases < duty
    t = np.where(stance, 0.0, (phases - duty) / (1.0 - duty))
    dx = np.where(stance, 0.5 * stroke - phases * stride, -0.5 * stroke * np.cos(np.pi * t))
    dy = np.where(stance, 0.0, lift * np.sin(np.pi * t))
    return np.stack([dx, dy, np.zeros_like(dx)], axis=1)


# ---- the snake's lateral undulation -----------------------------------------------------------


def _track_arc(theta: np.ndarray, a: float, k: float) -> np.ndarray:
    """Arc length along z = A sin(theta), theta = k X + phi, from theta = 0 to `theta`, as
    sqrt(1 + a^2) / k * E(theta | m), m = a^2 / (1 + a^2), a = A k (the incomplete elliptic
    integral of the second kind, scipy.special.ellipeinc)."""
    from scipy.special import ellipeinc  # here: only snakes with a gait pay for its import

    m = a * a / (1.0 + a * a)
    return np.sqrt(1.0 + a * a) / k * ellipeinc(theta, m)


def mean_stretch(wavelength: float, amplitude: float) -> float:
    """c = track length per unit of path for z = A sin(2 pi X / wavelength): (2/pi) sqrt(1 + a^2)
    E(m), the complete elliptic integral (a quarter period of the integrand is E(m) / k)."""
    from scipy.special import ellipe

    k = 2.0 * np.pi / wavelength
    a = amplitude * k
    return float(2.0 / np.pi * np.sqrt(1.0 + a * a) * ellipe(a * a / (1.0 + a * a)))


def track_x(arc: np.ndarray, wavelength: float, amplitude: float, phase: float) -> np.ndarray:
    """X (same shape as `arc`) where the track z = A sin(k X + 2 pi phase) has run `arc` from
    X = 0: Newton's method on the monotone arc length (its slope sqrt(1 + f'^2) >= 1)."""
    k = 2.0 * np.pi / wavelength
    a = amplitude * k
    phi = 2.0 * np.pi * phase
    target = np.asarray(arc, dtype=np.float64) + _track_arc(np.float64(phi), a, k)
    x = np.asarray(arc, dtype=np.float64) / mean_stretch(wavelength, amplitude)
    for _ in range(50):
        theta = k * x + phi
        step = (_track_arc(theta, a, k) - target) / np.sqrt(1.0 + (a * np.cos(theta)) ** 2)
        x = x - step
        if np.abs(step).max(initial=0.0) <= 1e-13 * max(wavelength, 1.0):
            break
    return x


def undulate(mesh: Mesh, distance: float, length: float, wavelength: float, amplitude: float,
             phase: float) -> Mesh:
    """The snake `mesh` (axis along x from 0 to `length` at z = 0) bent onto the travelling wave.

    The track is z = f(X) = A sin(2 pi (X / wavelength + phase)) in path coordinates X. The body
    does not stretch: body point x (its rest distance from the tail) sits at the path coordinate
    X where the track has run c * distance + x from X = 0 (c = mean_stretch), so the body moves
    `distance` along the path on average per `distance` and every point slides along the same
    fixed curve. In the model's moving frame that point is at X - distance + (length -
    length / c) / 2 (the shortened body centred where the straight one lay). Cross-sections
    turn with the track's tangent T; the vertex at lateral offset z goes to P + z N, and normals
    through the map's inverse transpose (the x column is (1 - kappa z) T).
    """
    c = mean_stretch(wavelength, amplitude)
    k = 2.0 * np.pi / wavelength
    x, y, z = mesh.vertices.T
    X = track_x(c * distance + x, wavelength, amplitude, phase)
    theta = k * X + 2.0 * np.pi * phase
    slope = amplitude * k * np.cos(theta)
    norm = np.sqrt(1.0 + slope**2)
    tx, tz = 1.0 / norm, slope / norm  # tangent; the lateral normal N is (-tz, tx)
    kappa = -amplitude * k * k * np.sin(theta) / norm**3
    shift = 0.5 * (length - length / c)
    px = X - distance + shift - z * tz
    pz = amplitude * np.sin(theta) + z * tx
    nx, ny, nz = mesh.normals.T
    along = nx / (1.0 - kappa * z)
    normals = ops.normalize(np.stack([along * tx - nz * tz, ny, along * tz + nz * tx], axis=1))
    return mesh.with_geometry(np.stack([px, y, pz], axis=1), mesh.faces, normals)


def largest_bend(mesh: Mesh, wavelength: float, amplitude: float) -> float:
    """max |kappa z| over the mesh for the track's largest curvature A k^2: the inner side of
    a bend is compressed by this fraction (1 folds it)."""
    k = 2.0 * np.pi / wavelength
    return float(amplitude * k * k * np.abs(mesh.vertices[:, 2]).max())
