"""Checks of a placed model against the terrain, from the emitted mesh itself (DESIGN.md's `check`
stage): how deep its skin cuts into the terrain, how far its bottom floats above it, and how
much an F1 volume shears it. Each figure goes to report.json, and a figure past its limit becomes
a located warning (the scene line, the u-range along the path, the pixel).

The probes are the terrain's own: Raycaster.offset_bounds along the terrain's outward normal
under each sample (the contact grid's route normal at the sample's u), so a point inside a solid
reads as a positive depth and a point above the terrain as minus its gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..geometry.mesh import Mesh
from ..geometry.ops import normalize
from ..raycast import Raycaster

PENETRATION = 0.01  # of the height: deepest skin point inside the terrain
AREA_INSIDE = 0.001  # of the skin's area inside the terrain
REST_MEDIAN, REST_P95 = 0.02, 0.10  # of the height: the bottom's gap where the terrain supports it
SHEAR_DEGREES = 20.0  # F1's lift direction this far from the terrain normal distorts the model
_BOTTOM = 0.02  # of the height: the model's bottom skin
_INSIDE = 1e-3  # of the height: a skin point deeper than this is inside the terrain
_INNER = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6],
                   [1 / 6, 1 / 6, 2 / 3]])
_SUPPORT = 0.5  # of the height: a gap wider than this is not support (a hole, a table's edge)


@dataclass(frozen=True)
class Finding:
    """A figure past its limit: the message's text and where along the path it happens."""

    message: str
    hint: str
    u0: float
    u1: float
    pixel: tuple[float, float] | None

    def text(self) -> str:
        where = f"u {self.u0:.2f}..{self.u1:.2f}"
        if self.pixel is not None:
            where += f", pixel <{self.pixel[0]:.0f}, {self.pixel[1]:.0f}>"
        return f"{self.message} ({where})"

    def as_dict(self) -> dict:
        return {"message": self.text(), "hint": self.hint}



def _outward(grid_u: np.ndarray, grid_normals: np.ndarray, u: np.ndarray) -> np.ndarray:
    return normalize(np.stack([np.interp(u, grid_u, grid_normals[:, k]) for k in range(3)], axis=1))


def _where(camera: Camera, u: np.ndarray, points: np.ndarray, bad: np.ndarray,
           worst: int) -> tuple[float, float, tuple[float, float] | None]:
    pixel, _ = camera.project(points[worst][None])
    px = None if not np.isfinite(pixel).all() else (float(pixel[0, 0]), float(pixel[0, 1]))
    return float(u[bad].min()), float(u[bad].max()), px


def skin_contact(mesh: Mesh, uvw: np.ndarray, grid_u: np.ndarray, grid_normals: np.ndarray,
                 raycaster: Raycaster, camera: Camera, height: float,
                 near_crease: np.ndarray | None = None) -> tuple[dict, list[Finding]]:
    """Penetration and rest of the emitted mesh (vertices (n, 3) with their uvw (n, 3), faces
    (m, 3)) against the terrain; returns report.json's figures and the findings past limits.

    Samples are the vertices and the face centroids (a long triangle cuts into the terrain
    between its corners); the rest is measured on the bottom skin (w <= 2%) where the terrain
    below is within half the height and flat: not within a height of a crease, where a model
    cannot lie flat (near_crease: (k, 2) u-intervals to leave out)."""
    faces = mesh.faces
    corners = mesh.vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                                axis=1)
    # four points inside each face, each standing for a quarter of its area (the centroid and
    # three towards the corners), besides the vertices
    inner = np.einsum("sk,fkd->fsd", _INNER, corners).reshape(-1, 3)
    points = np.concatenate([mesh.vertices, inner])
    sample_uvw = np.concatenate([uvw, np.einsum("sk,fkd->fsd", _INNER, uvw[faces]).reshape(-1, 3)])
    u = sample_uvw[:, 0]
    bound = raycaster.offset_bounds(points, _outward(grid_u, grid_normals, u))
    depth = np.where(np.isfinite(bound), bound, -np.inf)
    inside = depth > _INSIDE * height  # as deep as this counts as inside, not a rounding hair
    face_inside = inside[len(mesh.vertices):]
    total_area = float(area.sum())
    area_inside = float((np.repeat(area / len(_INNER), len(_INNER)) * face_inside).sum() / total_area) \
        if total_area > 0 else 0.0
    deepest = float(max(0.0, depth.max())) if depth.size else 0.0
    bottom = (sample_uvw[:, 2] <= _BOTTOM) & ~inside
    for u0, u1 in (near_crease if near_crease is not None else ()):  # a few creases, not points
        bottom &= ~((u >= u0) & (u <= u1))
    gap = -depth[bottom]
    supported = gap <= _SUPPORT * height
    rest = gap[supported]
    figures = {
        "penetration": deepest, "area_inside": area_inside,
        "rest_median": float(np.median(rest)) if rest.size else None,
        "rest_p95": float(np.percentile(rest, 95)) if rest.size else None,
        "bottom_samples": int(bottom.sum()), "bottom_unsupported": int((~supported).sum()),
    }
    findings = []
    if deepest > PENETRATION * height or area_inside > AREA_INSIDE:
        bad = depth > PENETRATION * height
        bad = bad if bad.any() else inside
        u0, u1, px = _where(camera, u, points, bad, int(np.argmax(depth)))
        findings.append(Finding(
            f"the model cuts {deepest:.3g} into the terrain ({100 * deepest / height:.1f}% of its "
            f"height; {100 * area_inside:.2f}% of its skin inside)",
            "add `refine { tolerance ... }` so long triangles bend with the terrain, or lower "
            "`clearance`", u0, u1, px))
    if rest.size:
        median, p95 = figures["rest_median"], figures["rest_p95"]
        if median > REST_MEDIAN * height or p95 > REST_P95 * height:
            bottom_points, bottom_u = points[bottom][supported], u[bottom][supported]
            bad = rest > REST_MEDIAN * height
            u0, u1, px = _where(camera, bottom_u, bottom_points, bad, int(np.argmax(rest)))
            findings.append(Finding(
                f"the model floats above the terrain: its bottom is {median:.3g} above it in the "
                f"median, {p95:.3g} at the 95th percentile ({100 * median / height:.1f}% and "
                f"{100 * p95 / height:.1f}% of its height)",
                "the terrain bends more sharply than the lattice can follow: raise `lattice` or "
                "`samples` along u", u0, u1, px))
    return figures, findings


def extrude_shear(volume, grid_u: np.ndarray, grid_normals: np.ndarray, span: tuple[float, float],
                  camera: Camera) -> tuple[float, Finding | None]:
    """The largest angle (degrees) between F1's lift F_w and the terrain normal over the span."""
    u = np.linspace(span[0], span[1], 65)
    uvw = np.stack([u, np.full_like(u, 0.5), np.zeros_like(u)], axis=1)
    points, jac = volume.evaluate_with_jacobian(uvw)
    lift = normalize(jac[:, :, 2])
    normal = _outward(grid_u, grid_normals, u)
    angle = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", lift, normal)), 0.0, 1.0)))
    worst = int(np.argmax(angle))
    if angle[worst] <= SHEAR_DEGREES:
        return float(angle[worst]), None
    bad = angle > SHEAR_DEGREES
    u0, u1, px = _where(camera, u, points, bad, worst)
    return float(angle[worst]), Finding(
        f"`volume extrude` lifts the model along the camera ray, {angle[worst]:.0f} degrees from "
        "the terrain's normal: it is sheared and leans toward the camera",
        "use `volume offset` (the default), which stands the model up along the terrain's normal",
        u0, u1, px)


CROSS_MEAN, CROSS_MAX = 0.03, 0.15  # the model's cross-section: mean and largest distortion


def cross_section(volume, uvw: np.ndarray, A: np.ndarray, scale_y: float, scale_z: float,
                  camera: Camera) -> tuple[dict, Finding | None]:
    """How much the deformation distorts the model's cross-section (its y-z plane): at every
    vertex (uvw (n, 3); A (3, 3) = d(uvw)/d(model)), the world images of the model's y and z axes
    against the lengths the `height` and `width` ask for (scale_y, scale_z), the cosine of the
    angle between them, and how far the section tilts against the image of the x axis (1 - cos
    of the tilt). A ring of a tube stays round and square to its axis exactly when all are 0; the
    largest is its radius error to first order."""
    points, jac = volume.evaluate_with_jacobian(uvw)
    total = jac @ A
    along, up, across = normalize(total[:, :, 0]), total[:, :, 1], total[:, :, 2]
    length_up, length_across = np.linalg.norm(up, axis=1), np.linalg.norm(across, axis=1)
    up_unit, across_unit = normalize(up), normalize(across)

    def cos(a, b):
        return np.abs(np.einsum("ij,ij->i", a, b))

    def tilt(c):  # a ring tilted by theta (sin theta = c) against its axis: radius error 1 - cos theta
        return 1.0 - np.sqrt(np.clip(1.0 - c * c, 0.0, 1.0))

    # lengths against the asked ones, the section's squareness, and its tilt against the length
    distortion = np.maximum.reduce([np.abs(length_up / scale_y - 1.0), np.abs(length_across / scale_z - 1.0),
                                    cos(up_unit, across_unit), tilt(cos(along, up_unit)),
                                    tilt(cos(along, across_unit))])
    figures = {"mean": float(distortion.mean()), "max": float(distortion.max())} if len(uvw) else {}
    if not len(uvw) or (figures["mean"] <= CROSS_MEAN and figures["max"] <= CROSS_MAX):
        return figures, None
    bad = distortion > CROSS_MAX
    bad = bad if bad.any() else distortion > CROSS_MEAN
    u0, u1, px = _where(camera, uvw[:, 0], points, bad, int(np.argmax(distortion)))
    return figures, Finding(
        f"the model's cross-section is distorted by {100 * figures['max']:.0f}% at most "
        f"({100 * figures['mean']:.1f}% on average): its width and height there are not the ones "
        "asked for", "the terrain bends across or under the model more tightly than it can follow: "
        "lower `height`, narrow `width`, or sketch the path over gentler terrain", u0, u1, px)
