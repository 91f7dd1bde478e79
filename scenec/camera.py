"""A POV-Ray-exact pinhole (or orthographic) camera: pixel <-> ray.

Frames and conventions
----------------------
World coordinates are POV-Ray's: left-handed, x right, y up, z into the screen for the
default camera. Pixel coordinates are continuous: x to the right, y down, origin at the
top-left corner of the top-left pixel, so pixel column i, row j covers [i, i+1) x [j, j+1)
and has its centre at (i + 0.5, j + 0.5).

How POV-Ray 3.7 builds the camera (``source/parser/parser.cpp``, ``Parse_Camera``, language
version >= 3.5, where modifiers are applied in a fixed order whatever their order in the
block): it starts from up = y, direction = z and the given ``right x*W/H``; ``angle A`` sets
|direction| = 0.5 |right| / tan(A/2); ``look_at`` then re-aims the three vectors around
``sky`` keeping their lengths: direction = unit(look_at - location) |direction|,
right = unit(sky x direction) |right| (sign kept from the old handedness
dot(up x direction, right) > 0), up = unit(direction x right) |up|.

How POV-Ray 3.7 shoots a primary ray (``source/backend/render/tracepixel.cpp``,
``CreateCameraRay``): for the pixel at integer column i, row j it moves "to the centre of the
pixel" (x = i + 0.5, y = j - 0.5) and uses x0 = x/W - 0.5, y0 = ((H-1) - y)/H - 0.5, that is
x0 = (i + 0.5)/W - 0.5 and y0 = 0.5 - (j + 0.5)/H. The perspective ray is
direction + x0 right + y0 up from the location; the orthographic ray starts at
location + x0 right + y0 up and runs along direction.

Empirical finding (tests/test_camera.py renders small emissive spheres with ``+WT1 -A`` and
compares): POV-Ray 3.7 shoots the ray of pixel (i, j) through the continuous point
(i + 0.5, j + 0.5), the pixel centre, not through its corner (i, j). So here a continuous
pixel point (px, py) maps to x0 = px/W - 0.5, y0 = 0.5 - py/H, and ``pixel_grid()`` lists
exactly the points POV-Ray samples without anti-aliasing. The rendered sphere masks agree
with this module's rays pixel for pixel (0 differing pixels in all four set-ups: 4:3,
tilted sky at 2:1, 90 degrees, orthographic), and the blob centroids fall within 0.10, 0.09,
0.21 and 0.10 px of the projected sphere centres (the residue is the elongated image of an
off-axis sphere and the pixel sampling of the blob edge, not a camera error). Rays through
the pixel corners instead would flip about ten pixels per blob.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# POV-Ray rejects |look_at - location|^2 below its EPSILON (1e-10).
_MIN_VIEW_LENGTH_SQR = 1e-10
# Below this |unit(sky) x unit(view)| the basis is too ill-conditioned to trust.
_MIN_SKY_SINE = 1e-6


def _vec3(value, name: str) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"camera {name} must be 3 finite numbers, got {value!r}")
    return (float(array[0]), float(array[1]), float(array[2]))


@dataclass(frozen=True)
class Camera:
    """A camera that maps pixels to the very rays POV-Ray 3.7 traces.

    location, look_at, sky: world points / vector (3 floats).
    angle: horizontal field of view in degrees, 0 < angle < 180.
    width, height: image size in pixels.
    orthographic: parallel rays; the image covers the same area at the look_at distance
        as the perspective camera of the same angle (width in world units
        2 |look_at - location| tan(angle/2), height = that * H / W).
    """

    location: tuple[float, float, float]
    look_at: tuple[float, float, float]
    angle: float
    width: int
    height: int
    sky: tuple[float, float, float] = (0.0, 1.0, 0.0)
    orthographic: bool = False

    def __post_init__(self) -> None:
        for name in ("location", "look_at", "sky"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        angle = float(self.angle)
        if not (math.isfinite(angle) and 0.0 < angle < 180.0):
            raise ValueError(f"camera angle must be in (0, 180) degrees, got {self.angle!r}")
        object.__setattr__(self, "angle", angle)
        for name in ("width", "height"):
            size = getattr(self, name)
            if isinstance(size, bool) or int(size) != size or int(size) <= 0:
                raise ValueError(f"camera {name} must be a positive integer, got {size!r}")
            object.__setattr__(self, name, int(size))
        view = np.subtract(self.look_at, self.location)
        if float(view @ view) < _MIN_VIEW_LENGTH_SQR:
            raise ValueError("camera location and look_at must be different points")
        sky = np.asarray(self.sky)
        sky_length = float(np.linalg.norm(sky))
        if sky_length == 0.0:
            raise ValueError("camera sky must not be the zero vector")
        sine = np.linalg.norm(np.cross(sky / sky_length, view / np.linalg.norm(view)))
        if sine < _MIN_SKY_SINE:
            raise ValueError(
                f"camera sky {self.sky} is parallel to the view direction "
                f"{tuple(float(v) for v in view)}; choose another sky"
            )

    @property
    def aspect(self) -> float:
        """W / H, the length of POV-Ray's ``right`` for a perspective camera."""
        return self.width / self.height

    @property
    def view_distance(self) -> float:
        """|look_at - location| in world units."""
        return float(np.linalg.norm(np.subtract(self.look_at, self.location)))

    @property
    def ortho_size(self) -> tuple[float, float]:
        """(width, height) of the orthographic image in world units."""
        width = 2.0 * self.view_distance * math.tan(math.radians(self.angle) / 2.0)
        return width, width * self.height / self.width

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, direction), each (3,) float64, as POV-Ray 3.7 holds them.

        Perspective: |right| = W/H, |up| = 1, |direction| = 0.5 |right| / tan(angle/2).
        Orthographic (as written by ``pov_camera``): |right|, |up| = ``ortho_size``,
        |direction| = 1. All three are mutually orthogonal.
        """
        if self.orthographic:
            right_length, up_length = self.ortho_size
            direction_length = 1.0
        else:
            right_length, up_length = self.aspect, 1.0
            direction_length = 0.5 * right_length / math.tan(math.radians(self.angle) / 2.0)
        # look_at re-aims around sky; the starting vectors (up y, direction z, right +x)
        # have handedness dot(up x direction, right) > 0, so right keeps its sign.
        direction = np.subtract(self.look_at, self.location)
        direction = direction / np.linalg.norm(direction)
        right = np.cross(np.asarray(self.sky), direction)
        right = right / np.linalg.norm(right)
        up = np.cross(direction, right)
        return right * right_length, up * up_length, direction * direction_length

    def _screen(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pixels = np.asarray(pixels, dtype=np.float64)
        if pixels.ndim != 2 or pixels.shape[1] != 2:
            raise ValueError(f"pixels must be (n, 2), got {pixels.shape}")
        return pixels[:, 0] / self.width - 0.5, 0.5 - pixels[:, 1] / self.height

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays through continuous pixel points.

        pixels: (n, 2) float, (x right, y down) with pixel (i, j)'s centre at (i+0.5, j+0.5).
        Returns origins (n, 3) float64 and unit directions (n, 3) float64.
        """
        x0, y0 = self._screen(pixels)
        right, up, direction = self.basis()
        location = np.asarray(self.location)
        offsets = x0[:, None] * right + y0[:, None] * up
        if self.orthographic:
            origins = location + offsets
            directions = np.broadcast_to(direction / np.linalg.norm(direction), origins.shape)
            return origins, directions.copy()
        directions = direction + offsets
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return np.broadcast_to(location, directions.shape).copy(), directions

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coordinates of world points: the inverse of ``rays``.

        points: (n, 3) float world points.
        Returns pixels (n, 2) float64 (NaN where depth <= 0: behind the camera or, for an
        orthographic camera, behind the plane through location) and depth (n,) float64,
        the distance along the unit view direction, positive in front.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be (n, 3), got {points.shape}")
        right, up, direction = self.basis()
        relative = points - np.asarray(self.location)
        # Coordinates in the orthogonal basis: relative = a direction + b right + c up.
        a = relative @ direction / (direction @ direction)
        b = relative @ right / (right @ right)
        c = relative @ up / (up @ up)
        depth = a * np.linalg.norm(direction)
        in_front = depth > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            x0, y0 = (b, c) if self.orthographic else (b / a, c / a)
        pixels = np.stack([(x0 + 0.5) * self.width, (0.5 - y0) * self.height], axis=1)
        pixels[~in_front] = np.nan
        return pixels, depth

    def toward_eye(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) unit vectors from world points back along their camera rays: to the eye, or
        against the view direction for an orthographic camera."""
        points = np.asarray(points, dtype=np.float64)
        if self.orthographic:
            _, _, direction = self.basis()
            return np.broadcast_to(-direction / np.linalg.norm(direction), points.shape).copy()
        out = np.asarray(self.location) - points
        return out / np.linalg.norm(out, axis=-1, keepdims=True)

    def pixel_grid(self) -> np.ndarray:
        """(H*W, 2) float64 pixel centres (i + 0.5, j + 0.5), row-major (row j outer)."""
        columns, rows = np.meshgrid(
            np.arange(self.width, dtype=np.float64) + 0.5,
            np.arange(self.height, dtype=np.float64) + 0.5,
        )
        return np.stack([columns.ravel(), rows.ravel()], axis=1)
