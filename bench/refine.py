"""Certified refinement (paper §4.2): maxerror against midpoint on four placed models.

Run: .venv/bin/python bench/refine.py [tolerance_scale]. For each input (a low-poly car over a
bump, issue 9's 12-triangle box over a half-cylinder, a coarse snake on stairs, a flat
glyph-like slab on the teapot's body) both methods refine to the same tolerance T; the table
gives triangles out, the certified largest error (the maxerror bound, for both), and seconds.
Then midpoint's tolerance is lowered (T / 1.25^k) until its certified bound is <= T, and the
ratio of triangles maxerror needs to midpoint's is printed (the target is <= 0.7). Last, the
edge-bound throughput on the final edges (edges per second of
refine.edge_bounds, and of compose_line + chord_deviation, which it reproduces).

Where the triangles go (issue 9): `closure` is the share of splits the longest-edge closure made
(edges within the tolerance, split to keep the triangles' shape); `sampled` the largest distance
of 64 scipy NdBSpline samples per final edge from its emitted segment (independent of the
bound, must be <= T); `tight` the median of sampled / certified over the final edges (1: the
bound is exact); `folded` the share of final triangles whose centroid has det J <= 0, where a
crumpled volume, not the model, sets the count.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import NdBSpline

from scenec.lang.errors import Collector
from scenec.lang.resolve import load_scene
from scenec.place.refine import RefineOptions, edge_bounds, refine_mesh
from scenec.place.stage import place_one
from scenec.raycast import Raycaster
from scenec.spline.compose import chord_deviation, compose_line

INPUTS = {
    "car over bump": ("""
image  { width 320 height 240 }
camera { location <0, 4.2, -9.5>  look_at <0, 0.3, 0>  angle 50 }
light  { location <-8, 12, -9> }
solid floor { plane { size 60 } }
solid bump { cylinder { base <0, -2.2, -2>  cap <0, -2.2, 2>  radius 2.5  segments 96 } }
model car { car { length 2.6  width 1.2  height 1.0 } }
path over { fractions <0.345, 0.538> <0.655, 0.538> }
place car along over { lattice 12 4 2 }
""", 0.005),
    "box over bump": ("""
image  { width 320 height 240 }
camera { location <-4, 5.5, -6>  look_at <0, 0.3, 0.5>  angle 50 }
light  { location <-8, 12, -9> }
solid floor { plane { size 60 } }
solid bump { cylinder { base <-3, 0, 0>  cap <3, 0, 0>  radius 0.9  segments 96 } }
model car { box { corner1 <0, 0, 0>  corner2 <2.6, 1.0, 1.2> } }
path over { fractions <0.4, 0.85> <0.52, 0.25> }
place car along over { span 0.25 0.75 }
""", 0.005),
    "snake on stairs": ("""
image  { width 320 height 240 }
camera { location <-4.2, 3.4, -5.2>  look_at <0.9, 0.55, 0.2>  angle 55 }
light  { location <-10, 14, -8> }
solid floor  { plane { size 80 } }
solid stairs { stairs { steps 5  width 2.4  depth 0.55  rise 0.3 }  translate <-0.2, 0, 0> }
model snake { snake { length 4.2  radius 0.11  rings 24  segments 8 } }
path climb { fractions <0.12, 0.88> <0.3, 0.8> <0.42, 0.66> <0.5, 0.56> <0.58, 0.43> <0.63, 0.36> }
place snake along climb { samples 160 9  lattice 80 4 2  span 0.02 0.98 }
""", 0.005),
    "glyph on teapot": ("""
image  { width 320 height 240 }
camera { location <0, 3.4, -6>  look_at <0, 1.2, 0>  angle 45 }
light  { location <-6, 10, -7> }
solid floor { plane { size 40 } }
solid teapot { teapot { size 1.4 }  rotate <0, -25, 0>  translate <0, 1.05, 0> }
model glyph { box { corner1 <0, 0, -0.2>  corner2 <2.4, 0.06, 0.2> } }
path over { fractions <0.36, 0.55> <0.45, 0.42> <0.55, 0.38> <0.63, 0.47> }
place glyph along over { span 0 1 }
""", 0.002),
}


def placed_input(text: str):
    """(volume, model in its frame, uvw) of the scene's one placement, unrefined."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.place"
        path.write_text(text)
        scene = load_scene(path)
    raycaster = Raycaster([solid.mesh for solid in scene.solids])
    placed = place_one(scene.camera, raycaster, scene.placements[0], Collector())
    return placed.volume, placed.placement.model.mesh, placed.uvw


def run(volume, model, uvw, tolerance, method):
    start = time.perf_counter()
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(tolerance, method))
    return mesh, out_uvw, report, time.perf_counter() - start


def midpoint_to_certify(volume, model, uvw, tolerance, shrink=1.25, steps=30):
    """Midpoint's triangles once its certified bound is <= tolerance, and the tolerance used."""
    tol = tolerance
    for _ in range(steps):
        _, _, report, _ = run(volume, model, uvw, tol, "midpoint")
        if report["certified_max_bound"] <= tolerance:
            return report["triangles_out"], tol
        tol /= shrink
    return np.nan, tol


def edges_of(mesh):
    e = np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def where_it_goes(volume, mesh, uvw, samples=64):
    """(largest sampled deviation from the emitted segments, median sampled / certified,
    share of triangles with det J <= 0 at the centroid) of a refined mesh."""
    e = edges_of(mesh)
    a, b = uvw[e[:, 0]], uvw[e[:, 1]]
    spline = NdBSpline(volume.knots, volume.lattice, volume.degrees)
    t = np.linspace(0.0, 1.0, samples)
    curve = spline((a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 3))
    p1, p2 = spline(a), spline(b)
    axis = p2 - p1
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    unit = np.divide(axis, length, out=np.zeros_like(axis), where=length > 0)
    rel = curve.reshape(len(e), samples, 3) - p1[:, None]
    along = np.clip(np.einsum("nsd,nd->ns", rel, unit), 0.0, length)
    sampled = np.linalg.norm(rel - along[..., None] * unit[:, None], axis=2).max(axis=1)
    bound, _ = edge_bounds(volume, a, b, p1, p2)
    some = bound > 1e-9
    tight = float(np.median(sampled[some] / bound[some])) if some.any() else 1.0
    folded = float(np.mean(volume.det_jacobian(uvw[mesh.faces].mean(axis=1)) <= 0.0))
    return float(sampled.max()), tight, folded


def throughput(volume, uvw, edges, repeats=3):
    a, b = uvw[edges[:, 0]], uvw[edges[:, 1]]
    p1, p2 = volume.evaluate(a), volume.evaluate(b)
    ours = compose = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        edge_bounds(volume, a, b, p1, p2)
        t1 = time.perf_counter()
        chord_deviation(compose_line(volume, a, b), p1, p2)
        t2 = time.perf_counter()
        ours, compose = min(ours, t1 - t0), min(compose, t2 - t1)
    return len(edges) / ours, len(edges) / compose


def main(scale: float = 1.0) -> None:
    print(f"{'input':<17} {'T':>7} {'method':<9} {'tris in':>7} {'tris out':>8} "
          f"{'certified':>10} {'over T':>6} {'seconds':>8} {'closure':>7} {'sampled':>8} "
          f"{'tight':>5} {'folded':>6}")
    summary = []
    for name, (text, tolerance) in INPUTS.items():
        tolerance *= scale
        volume, model, uvw = placed_input(text)
        run(volume, model, uvw, tolerance, "maxerror")  # JIT and caches warm
        results = {}
        for method in ("midpoint", "maxerror"):
            mesh, out_uvw, report, seconds = run(volume, model, uvw, tolerance, method)
            results[method] = (mesh, out_uvw, report)
            print(f"{name:<17} {tolerance:>7.4f} {method:<9} {len(model.faces):>7} "
                  f"{report['triangles_out']:>8} {report['certified_max_bound']:>10.5f} "
                  f"{report['edges_over_tolerance']:>6} {seconds:>8.3f} "
                  f"{report['edges_split_by_closure'] / max(report['edges_split'], 1):>7.2f} "
                  + "{:>8.5f} {:>5.2f} {:>6.3f}".format(*where_it_goes(volume, mesh, out_uvw)))
        needed, tol = midpoint_to_certify(volume, model, uvw, tolerance)
        mesh, out_uvw, report = results["maxerror"]
        ours, compose = throughput(volume, out_uvw, edges_of(mesh))
        summary.append((name, report["triangles_out"], needed, tol, ours, compose, len(edges_of(mesh))))
    print()
    print(f"{'input':<17} {'maxerror':>8} {'midpoint@cert':>13} {'(its T)':>9} {'ratio':>6} "
          f"{'edges':>7} {'edge_bounds/s':>14} {'compose+chord/s':>16}")
    for name, ours_tris, needed, tol, ours, compose, n_edges in summary:
        print(f"{name:<17} {ours_tris:>8} {needed:>13} {tol:>9.5f} {ours_tris / needed:>6.2f} "
              f"{n_edges:>7} {ours:>14,.0f} {compose:>16,.0f}")


if __name__ == "__main__":
    main(*(float(x) for x in sys.argv[1:2]))
