"""Contact (§3.1): the strip R(u, v) sampled on a grid, one camera ray per sample, first hits.

The half-width is a world distance d at the terrain: it becomes d(u) pixels from the depth of
the hit under C(u) (perspective: d * f / depth with f the focal length in pixels; orthographic:
d * W / image width in world units).

A ray whose hit lies much deeper or shallower than the hit under the curve in its row across the
strip has passed the terrain's silhouette (the top edge of a stair, a jar's rim): its depth is
refilled from the row's other hits, so the contact surface does not dive to the far floor.
Rays that miss follow `on_miss`:
  error   the placement fails, naming the u-ranges that missed;
  floor   a missed ray stops at the level (y) of the lowest hit of the placement;
  extend  a missed ray stops at the depth interpolated from its hit neighbours along u.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..raycast import Raycaster
from .sketch import Sketch


class MissError(ValueError):
    """Rays of the strip hit nothing; `ranges` are (u0, u1) intervals of the path."""

    def __init__(self, ranges: list[tuple[float, float]], n_missed: int, n_rays: int):
        self.ranges = ranges
        text = ", ".join(f"u {a:.2f}..{b:.2f}" for a, b in ranges[:6])
        super().__init__(f"{n_missed} of {n_rays} rays hit nothing ({text}"
                         f"{', ...' if len(ranges) > 6 else ''})")


@dataclass(frozen=True)
class ContactGrid:
    """Hits on an (nu, nv) grid of the strip: u (nu,), v (nv,), pixels (nu, nv, 2), origins and
    unit directions (nu, nv, 3) of the rays, points (nu, nv, 3), missed (nu, nv) bool (before
    `on_miss` filled them), half_width_px (nu,), edge (nu, nv) bool: hits refilled because the
    ray passed the terrain's silhouette."""

    u: np.ndarray
    v: np.ndarray
    pixels: np.ndarray
    origins: np.ndarray
    directions: np.ndarray
    points: np.ndarray
    missed: np.ndarray
    half_width_px: np.ndarray
    edge: np.ndarray


def _pixels_per_world_unit(camera: Camera, points: np.ndarray) -> np.ndarray:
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


def shoot(camera: Camera, raycaster: Raycaster, sketch: Sketch, half_width: tuple[str, float],
          samples: tuple[int, int], on_miss: str) -> ContactGrid:
    """Cast the strip's rays; raises MissError (on_miss error) and OffsetError (sketch)."""
    nu, nv = samples
    u = np.linspace(0.0, 1.0, nu)
    v = np.linspace(0.0, 1.0, nv)
    centre, _, _ = sketch.evaluate(u)
    kind, amount = half_width
    if kind == "px":
        half_px = np.full(nu, amount)
    else:
        origins, directions = camera.rays(centre)
        hits = raycaster.first_hits(origins, directions)
        if not hits.hit.any():
            raise MissError([(0.0, 1.0)], nu, nu)
        t = _fill_along_u(hits.t[:, None], ~hits.hit[:, None])[:, 0]
        half_px = amount * _pixels_per_world_unit(camera, origins + t[:, None] * directions)
    sketch.check_offset(u, half_px)
    pixels = sketch.strip(u, v, half_px)
    flat = pixels.reshape(-1, 2)
    origins, directions = camera.rays(flat)
    hits = raycaster.first_hits(origins, directions)
    missed = ~hits.hit.reshape(nu, nv)
    t = hits.t.reshape(nu, nv)
    under_curve = _points_under_curve(origins.reshape(nu, nv, 3), directions.reshape(nu, nv, 3),
                                      t, missed)
    edge = _seen_past_an_edge(t, missed, half_px / _pixels_per_world_unit(camera, under_curve))
    if edge.any():
        t = _fill_along_u(t.T, edge.T | missed.T).T  # from the kept hits across the strip
        t = np.where(missed, hits.t.reshape(nu, nv), t)
    if missed.any():
        if on_miss == "error" or missed.all():
            raise MissError(_missed_ranges(u, missed.any(axis=1)), int(missed.sum()), missed.size)
        if on_miss == "extend":
            t = _fill_along_u(t, missed)
            still = ~np.isfinite(t)  # columns with no hit at all: from across the strip
            t = _fill_along_u(t.T, still.T).T
        else:  # floor: the level of the lowest hit
            floor_y = float(np.nanmin(hits.points[:, 1]))
            dy = directions[:, 1].reshape(nu, nv)
            oy = origins[:, 1].reshape(nu, nv)
            with np.errstate(divide="ignore", invalid="ignore"):
                t_floor = (floor_y - oy) / dy
            if np.any(missed & ~(t_floor > 0)):
                raise MissError(_missed_ranges(u, (missed & ~(t_floor > 0)).any(axis=1)),
                                int(missed.sum()), missed.size)
            t = np.where(missed, t_floor, t)
    points = origins + t.reshape(-1)[:, None] * directions
    shape3 = (nu, nv, 3)
    return ContactGrid(u, v, pixels, origins.reshape(shape3), directions.reshape(shape3),
                       points.reshape(shape3), missed, half_px, edge)


def _points_under_curve(origins: np.ndarray, directions: np.ndarray, t: np.ndarray,
                        missed: np.ndarray) -> np.ndarray:
    """(nu, 3) hits of the strip's middle column; where it missed, at the median hit depth."""
    middle = t.shape[1] // 2
    fallback = np.median(t[~missed]) if (~missed).any() else 1.0
    depth = np.where(np.isfinite(t[:, middle]), t[:, middle], fallback)
    return origins[:, middle] + depth[:, None] * directions[:, middle]


def _seen_past_an_edge(t: np.ndarray, missed: np.ndarray, half_width: np.ndarray) -> np.ndarray:
    """(nu, nv) hits whose depth differs from the hit under the sketched curve itself (the middle
    of the row across the strip; the row's median where that missed) by more than twice the
    strip's world width: the ray passed the terrain's silhouette (the top of a stair, a jar's
    rim) and found something far behind or in front. They are refilled from the row's others."""
    nv = t.shape[1]
    rows = np.where(missed, np.nan, t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # rows with no hit at all
        reference = np.nanmedian(rows, axis=1)
    centre = rows[:, nv // 2] if nv % 2 else np.nanmean(rows[:, nv // 2 - 1: nv // 2 + 1], axis=1)
    reference = np.where(np.isfinite(centre), centre, reference)
    limit = 4.0 * half_width
    jump = ~missed & (np.abs(t - reference[:, None]) > limit[:, None])
    keep_some = (~missed & ~jump).any(axis=1)
    return jump & keep_some[:, None]
