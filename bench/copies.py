"""Copies with springs (issue 14): a row of two slabs, the second starting halfway along the
first (`copies 2 spacing 0.16`, `solid yes`), relaxed with `springs { stiffness S }`, seen from
the cameras of tests/animate/test_copies.py. The second copy is measured from outside the
pipeline, as bench/quality.py and bench/springs.py measure (scenec/measure.py: trimesh's rays and
closest points), against the floor and the first copy:

    .venv/bin/python bench/copies.py                  # 5 cameras x stiffness 1, 4, 20 (~2 minutes)
    .venv/bin/python bench/copies.py --stiffness 1 --camera 35deg

Three rows per cell, in the same run:
  sketch  the masses' lines through the sketch on the floor (the old rays: stage._springs
          without lifted_route), for comparison;
  route   the masses' lines through the copy's own route on the first copy (stage.SeenRoute);
  single  the second slab as a single placement on a terrain holding the first as a solid mesh,
          its path sketched along the image of that route: the yardstick a copy should meet.

Columns: rest50/rest95 (the bottom skin's distance to the nearest terrain where flatly
supported, % of h: targets 2 and 10), pen% (deepest skin point inside, % of h: 1), thick%
(mean/max error of the slab's thickness over the overlap, trimesh closest points from its top
to its bottom), shift% (the second copy's centre across the row off the first's, % of h),
xsec% (the pipeline's own cross-section distortion, mean/max), springs (relaxed, or `kept`:
the relaxed surface failed a check and the unrelaxed one was kept, with a located warning).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from scenec.compile import compile_scene
from scenec.lang.resolve import load_scene
from scenec.measure import penetration, rest, terrain

THICK, WIDTH = 0.12, 0.6
STACK = """\
image  {{ width 320 height 240 }}
camera {{ {camera} }}
light  {{ location <-10, 14, -8> }}
solid floor {{ plane {{ size 40 }} }}
{extra_solid}model slab  {{ rug {{ length 1.2  width 0.6  thickness 0.12  divisions 48 }} }}
path line {{ {path} }}
place slab along line {{ samples 96 13  lattice 48 8 2  {place} }}
"""


def _looking_at_origin(elevation: float, azimuth: float, distance: float = 6.0) -> str:
    e, a = math.radians(elevation), math.radians(azimuth)
    ground = distance * math.cos(e)
    x, y, z = ground * math.sin(a), distance * math.sin(e), -ground * math.cos(a)
    return f"location <{x:.6f}, {y:.6f}, {z:.6f}>  look_at <0, 0, 0>  angle 50"


CAMERAS = {
    "above": ("location <0, 8, 0>  look_at <0, 0, 0>  sky <0, 0, 1>  angle 50  orthographic",
              "fractions <0.15, 0.6> <0.85, 0.6>"),
    "35deg": (_looking_at_origin(35, 0), "fractions <0.15, 0.6> <0.85, 0.6>"),
    "35deg_turned": (_looking_at_origin(35, 30), "fractions <0.15, 0.7> <0.85, 0.45>"),
    "60deg": (_looking_at_origin(60, 0), "fractions <0.15, 0.6> <0.85, 0.6>"),
    "60deg_turned": (_looking_at_origin(60, 30), "fractions <0.15, 0.7> <0.85, 0.45>"),
}
ROW = "copies 2  spacing 0.16  span 0.1 0.4  solid yes"


def _compile(folder: Path, name: str, text: str):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.place"
    path.write_text(text)
    scene = load_scene(path)
    return scene, compile_scene(scene, folder / name, path.name)


def _rays_through_the_sketch(on: bool):
    """The old springs lines for a copy (through the sketch) while `on`: stage._springs with
    lifted_route False."""
    from scenec.place import stage

    if not hasattr(stage, "_bench_springs"):
        stage._bench_springs = stage._springs
    real = stage._bench_springs
    stage._springs = (lambda *a, **k: real(*a[:11])) if on else real


def _bottom_top(placed):
    w = placed.uvw[:, 2]
    return np.flatnonzero(w < 1e-9), np.flatnonzero(w > 1 - 1e-9)


def measure_second(first_mesh, second, floor, thick: float = THICK) -> dict:
    """The figures of the module docstring for the second slab `second` (a Placed) over the
    first (first_mesh: its trimesh), on `floor` (the floor's trimesh)."""
    terrains = [terrain(floor.vertices, floor.faces), terrain(first_mesh.vertices, first_mesh.faces)]
    placed = trimesh.Trimesh(second.mesh.vertices, second.mesh.faces, process=False)
    bottom, top = _bottom_top(second)
    # rest: the bottom skin's vertices (measure.rest picks them by model y; here by w, which
    # refinement keeps exact)
    figures = rest(second.mesh.vertices, placed, terrains, thick, index=bottom)
    figures.update(penetration(placed, terrains, thick))
    low1 = first_mesh.vertices[first_mesh.vertices[:, 1] < 0.5 * thick]
    centre = low1.mean(axis=0)
    axis = np.linalg.svd(low1 - centre)[2][0] * np.array([1.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    across = np.cross(axis, [0.0, 1.0, 0.0])
    along1 = (first_mesh.vertices - centre) @ axis
    lo, hi = along1.min() + 2 * thick, along1.max() - 2 * thick

    def over(index):
        a = (second.mesh.vertices[index] - centre) @ axis
        return index[(a > lo) & (a < hi)]

    bottom_faces = np.all(np.isin(second.mesh.faces, bottom), axis=1)
    underside = trimesh.Trimesh(second.mesh.vertices, second.mesh.faces[bottom_faces], process=False)
    inner = top[np.abs(second.uvw[top, 1] - 0.5) < 0.4]
    _, thickness, _ = trimesh.proximity.closest_point(underside, second.mesh.vertices[over(inner)])
    error = np.abs(thickness / thick - 1.0) * 100.0
    shift = (np.median((second.mesh.vertices[over(bottom)] - centre) @ across)
             - np.median((low1 - centre) @ across))
    section = second.report["cross_section"]
    springs = second.report.get("springs") or {}
    kept = any("springs kept the unrelaxed surface" in w["message"] for w in second.report["warnings"])
    figures.update(thick_mean=float(error.mean()), thick_max=float(error.max()),
                   shift=100.0 * float(shift) / thick, xsec_mean=100.0 * section.get("mean", 0.0),
                   xsec_max=100.0 * section.get("max", 0.0),
                   springs="kept" if kept else ("relaxed" if springs.get("converged") else "?"))
    return figures


def cell(folder: Path, camera: str, stiffness: float) -> dict[str, dict]:
    view, path = CAMERAS[camera]
    springs = f"springs {{ stiffness {stiffness:g} }}"
    text = STACK.format(camera=view, path=path, extra_solid="", place=f"{ROW}  {springs}")
    rows = {}
    for name, old in (("sketch", True), ("route", False)):
        _rays_through_the_sketch(old)
        try:
            scene, result = _compile(folder, f"{camera}_{stiffness:g}_{name}", text)
        finally:
            _rays_through_the_sketch(False)
        first, second = result.placed
        one = trimesh.Trimesh(first.mesh.vertices, first.mesh.faces, process=False)
        floor = trimesh.Trimesh(scene.solids[0].mesh.vertices, scene.solids[0].mesh.faces, process=False)
        rows[name] = measure_second(one, second, floor)
    # the yardstick: the second slab alone, on the first as a solid mesh, sketched along the
    # image of the route the copy found (where the camera sees it lie)
    one.export(folder / "first.obj")
    grid = second.contact
    seen = scene.camera.project(grid.points[:, grid.points.shape[1] // 2])[0]
    picks = seen[np.linspace(0, len(seen) - 1, 24).round().astype(int)]
    pixels = "pixels " + " ".join(f"<{x:.4f}, {y:.4f}>" for x, y in picks)
    solid = f'solid first {{ mesh "{folder / "first.obj"}" }}\n'
    text = STACK.format(camera=view, path=pixels, extra_solid=solid,
                        place=f"span {second.span[0]:.6f} {second.span[1]:.6f}  {springs}")
    _, single = _compile(folder, f"{camera}_{stiffness:g}_single", text)
    rows["single"] = measure_second(one, single.placed[0], floor)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stiffness", type=float, action="append")
    parser.add_argument("--camera", action="append", choices=list(CAMERAS))
    args = parser.parse_args(argv)
    print(f"{'cell':<20} {'lines':<7} {'rest50':>6} {'rest95':>6} {'pen%':>6} {'thick%':>11} "
          f"{'shift%':>7} {'xsec%':>10} springs")
    with tempfile.TemporaryDirectory() as tmp:
        for stiffness in args.stiffness or [1.0, 4.0, 20.0]:
            for camera in args.camera or list(CAMERAS):
                for name, r in cell(Path(tmp), camera, stiffness).items():
                    print(f"{camera + ' k=' + format(stiffness, 'g'):<20} {name:<7} {r['rest_median']:6.2f} "
                          f"{r['rest_p95']:6.2f} {r['penetration']:6.2f} "
                          f"{r['thick_mean']:5.1f}/{r['thick_max']:5.1f} {r['shift']:+7.1f} "
                          f"{r['xsec_mean']:4.1f}/{r['xsec_max']:4.0f} {r['springs']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
