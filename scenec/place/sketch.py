"""The sketched curve C(u) on the image plane, its normals, offsets and the ruled strip (§3.1,
Equations 4 and 7).

Image coordinates are pixels, x right, y down. C is a B-spline through the user's points
(not-a-knot ends, cubic when there are four or more points, chord-length parameters:
spline.interp, the floats of scipy's `make_interp_spline` without importing scipy.interpolate),
then re-parameterised by arc length so that u in [0, 1] is proportional to distance along the
sketch. N(u) is the unit normal in the image plane, the tangent turned by +90 degrees in
(x, y): N = (-T_y, T_x). The offsets are C±(u) = C(u) ± d(u) N(u) (Equation 4) and the strip is
R(u, v) = C-(u) + v (C+(u) - C-(u)) (Equation 7), so v = 0 on C- and v = 1 on C+.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..spline.interp import InterpCurve

_TABLE = 4096  # arc-length lookup resolution


class OffsetError(ValueError):
    """The offset distance exceeds the radius of curvature: C+ or C- loops on itself."""

    def __init__(self, u: float, pixel: np.ndarray, radius: float, offset: float, unit: str = "px"):
        self.u, self.pixel, self.radius, self.offset = u, pixel, radius, offset
        super().__init__(f"the offset curve folds over itself near u = {u:.2f} (pixel "
                         f"<{pixel[0]:.0f}, {pixel[1]:.0f}>): the path bends with a radius of "
                         f"{_length(radius, unit)} there, less than the half-width of "
                         f"{_length(offset, unit)}")


def _length(value: float, unit: str) -> str:
    return f"{value:.1f} px" if unit == "px" else f"{value:.3g}"


@dataclass(frozen=True)
class Sketch:
    """C(u) by arc length. `points` (n, 2) float pixels as given; `length` in pixels."""

    points: np.ndarray
    length: float
    _spline: InterpCurve
    _s: np.ndarray  # (TABLE,) arc length at the chord parameters _t
    _t: np.ndarray

    @classmethod
    def through(cls, points: np.ndarray) -> Sketch:
        points = np.asarray(points, dtype=np.float64)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
        points = points[keep]
        if len(points) < 2:
            raise ValueError("a path needs at least two distinct points")
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        spline = InterpCurve.through(chord / chord[-1], points, min(3, len(points) - 1))
        t = np.linspace(0.0, 1.0, _TABLE)
        speed = np.linalg.norm(spline(t, 1), axis=1)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
        return cls(points, float(s[-1]), spline, s, t)

    def _param(self, u: np.ndarray) -> np.ndarray:
        return np.interp(np.clip(u, 0.0, 1.0) * self.length, self._s, self._t)

    def evaluate(self, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At (m,) u: positions (m, 2), unit normals N (m, 2), signed curvature (m,) in 1/px."""
        t = self._param(np.asarray(u, dtype=np.float64))
        position = self._spline(t)
        d1, d2 = self._spline(t, 1), self._spline(t, 2)
        speed = np.linalg.norm(d1, axis=1)
        tangent = d1 / speed[:, None]
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        curvature = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        return position, normal, curvature

    def check_offset(self, u: np.ndarray, half_width_px: np.ndarray) -> None:
        """Raise OffsetError where d(u) |kappa(u)| >= 1 (a cusp or loop in C+ or C-)."""
        position, _, curvature = self.evaluate(u)
        ratio = np.abs(curvature) * half_width_px
        worst = int(np.argmax(ratio))
        if ratio[worst] >= 1.0:
            raise OffsetError(float(u[worst]), position[worst], 1.0 / abs(curvature[worst]),
                              float(half_width_px[worst]))

    def strip(self, u: np.ndarray, v: np.ndarray, half_width_px: np.ndarray) -> np.ndarray:
        """R(u, v) on the grid u (m,) x v (k,): (m, k, 2) pixels (Equation 7)."""
        position, normal, _ = self.evaluate(u)
        across = (2.0 * np.asarray(v, dtype=np.float64) - 1.0)[None, :, None]
        return position[:, None, :] + across * (half_width_px[:, None, None] * normal[:, None, :])
