"""The placement's fold check (DESIGN.md's `check` stage, paper §6): det J with a certified sign.

The FFD folds over (turns inside out) where det J changes sign. spline.jacobian bounds det J on
every knot cell by its Bernstein coefficients; here the cells the model occupies (its u-span) are
counted by status, the folded ones merged into u-ranges and located on the image (the pixel of F
at a folded cell's centre), and the model's vertices optionally counted where det J <= 0. The
stage turns the result into located warnings (fold_warnings) and a report.json entry (as_dict).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera
from ..spline.jacobian import FOLDED, NEGATIVE, POSITIVE, UNCERTAIN, DetBounds, certify_det_jacobian
from ..spline.trivariate import Trivariate

__all__ = ["FoldRegion", "FoldReport", "check_folds", "fold_warnings", "merge_ranges"]


@dataclass(frozen=True)
class FoldRegion:
    """Folded cells merged along u: u-range [u0, u1] and the pixel (x, y) of F at the centre of
    the folded cell nearest the range's middle (None when that point is behind the camera)."""

    u0: float
    u1: float
    pixel: tuple[float, float] | None


@dataclass
class FoldReport:
    """Cells of the volume over the model's u-span by det J status (spline.jacobian), the folded
    regions, and the model's vertices with det J <= 0 (oriented; None when not checked)."""

    cells: int
    positive: int
    uncertain: int
    folded: int
    regions: list[FoldRegion] = field(default_factory=list)
    uncertain_u: list[tuple[float, float]] = field(default_factory=list)
    vertices: int | None = None
    vertices_folded: int | None = None
    orientation: int = 1

    @property
    def ok(self) -> bool:
        """No cell folded and no vertex at det J <= 0."""
        return self.folded == 0 and not self.vertices_folded

    def as_dict(self) -> dict:
        """Plain numbers for report.json (rounded so the file stays byte-stable)."""
        return {
            "cells": self.cells, "certified": self.positive, "uncertain": self.uncertain,
            "folded": self.folded, "orientation": self.orientation,
            "folded_u": [[round(r.u0, 6), round(r.u1, 6)] for r in self.regions],
            "folded_pixels": [None if r.pixel is None else [round(r.pixel[0], 1), round(r.pixel[1], 1)]
                              for r in self.regions],
            "uncertain_u": [[round(a, 6), round(b, 6)] for a, b in self.uncertain_u],
            "vertices": self.vertices, "vertices_folded": self.vertices_folded,
        }


def merge_ranges(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge intervals [low_i, high_i] that overlap or touch.

    low, high: (n,) float. Returns (starts (m,), ends (m,), label (n,) int64: the merged range of
    each input interval), ranges ascending.
    """
    order = np.argsort(low, kind="stable")
    lo, hi = low[order], high[order]
    reach = np.maximum.accumulate(hi)
    new = np.ones(lo.size, dtype=bool)
    new[1:] = lo[1:] > reach[:-1]
    group = np.cumsum(new) - 1
    starts = lo[new]
    ends = np.maximum.reduceat(hi, np.flatnonzero(new)) if lo.size else hi[:0]
    label = np.empty(lo.size, dtype=np.int64)
    label[order] = group
    return starts, ends, label


def _regions(volume: Trivariate, camera: Camera, box: np.ndarray) -> list[FoldRegion]:
    """Folded cells' boxes (n, 2, 3) -> merged u-ranges with the pixel of a central cell."""
    if not len(box):
        return []
    starts, ends, label = merge_ranges(box[:, 0, 0], box[:, 1, 0])
    centre = box.mean(axis=1)  # (n, 3) cell centres in uvw
    middle = (starts + ends)[label] / 2
    # per range, the cell whose centre is nearest the range's middle (ties: first)
    distance = np.abs(centre[:, 0] - middle)
    order = np.lexsort((distance, label))
    first = order[np.searchsorted(label[order], np.arange(starts.size))]
    pixels, _ = camera.project(volume.evaluate(centre[first]))
    return [FoldRegion(float(a), float(b), None if not np.isfinite(px).all() else
                       (float(px[0]), float(px[1])))
            for a, b, px in zip(starts, ends, pixels, strict=True)]


def check_folds(volume: Trivariate, span: tuple[float, float], camera: Camera,
                model_uvw: np.ndarray | None = None, det_at_vertices: np.ndarray | None = None,
                bounds: DetBounds | None = None) -> FoldReport:
    """Certified det J check of the volume's cells over the u-span the model occupies.

    span: (u0, u1); model_uvw: (n, 3) the model's parameters, to count its vertices at det J <= 0
    (det J of F evaluated there); det_at_vertices: (n,) det J_F (of F alone, not of the model
    map) already computed, used instead; bounds: a certify_det_jacobian result to reuse.
    The orientation (which sign is right) is the sign over most of the whole volume.
    """
    if bounds is None:
        bounds = certify_det_jacobian(volume)
    box = bounds.box
    inside = (box[:, 1, 0] > span[0]) & (box[:, 0, 0] < span[1])
    status = bounds.status[inside]
    folded = box[inside][status == FOLDED]
    unsure = box[inside][status == UNCERTAIN]
    u_lo, u_hi, _ = merge_ranges(unsure[:, 0, 0], unsure[:, 1, 0])
    report = FoldReport(cells=int(inside.sum()),
                        positive=int(np.isin(status, (POSITIVE, NEGATIVE)).sum()),
                        uncertain=int(len(unsure)), folded=int(len(folded)),
                        regions=_regions(volume, camera, folded),
                        uncertain_u=[(float(a), float(b)) for a, b in zip(u_lo, u_hi, strict=True)],
                        orientation=bounds.orientation)
    if det_at_vertices is None and model_uvw is not None:
        det_at_vertices = volume.det_jacobian(model_uvw) if len(model_uvw) else np.zeros(0)
    if det_at_vertices is not None:
        det_at_vertices = np.asarray(det_at_vertices, dtype=np.float64)
        report.vertices = int(det_at_vertices.size)
        report.vertices_folded = int(np.count_nonzero(bounds.orientation * det_at_vertices <= 0))
    return report


def fold_warnings(report: FoldReport, volume_kind: str = "offset", limit: int = 4) -> list[tuple[str, str]]:
    """(message, hint) pairs for the stage to print as located warnings; empty when all is well.

    One per folded region (at most `limit`, then one summary), plus the vertex count.
    """
    if volume_kind == "offset":
        hint = ("lower `height`, widen the path's bend, or use `volume extrude`; the offset "
                "volume folds where the height exceeds the terrain's concave radius of curvature")
    else:
        hint = "lower `height`, or smooth the path or terrain under it"
    out = []
    for region in report.regions[:limit]:
        where = "" if region.pixel is None else f" (pixel {region.pixel[0]:.0f}, {region.pixel[1]:.0f})"
        message = f"folds at u {region.u0:.2f}..{region.u1:.2f}{where}: the volume turns inside out there"
        out.append((message, hint))
    if len(report.regions) > limit:
        rest = report.regions[limit:]
        out.append((f"{len(rest)} more folded regions, u {rest[0].u0:.2f}..{rest[-1].u1:.2f}", hint))
    if report.vertices_folded:
        message = (f"{report.vertices_folded} of {report.vertices} model vertices lie where the "
                   "volume is folded (det J <= 0); they render as creases or dark streaks")
        out.append((message, hint))
    return out
