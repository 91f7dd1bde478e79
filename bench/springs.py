"""Springs (issue 10): the sweep of stiffness x bending x camera elevation x terrain, with the
invariants each run held or failed, and the solver's time on 128 x 16 and 512 x 64 nets against a
yardstick measured in the same process (one sparse LU of a 2D Laplacian of the same size), since
this machine is shared and absolute times are noisy.

    .venv/bin/python bench/springs.py            # scale rows and the sweep (15-25 minutes)
    .venv/bin/python bench/springs.py --scale    # scale rows only
    .venv/bin/python bench/springs.py --quick    # elevation 35 only, stiffness 0/20/1000, bending 0/2
    .venv/bin/python bench/springs.py --render DIR   # + each terrain's sweep corners tiled in DIR

Each cell's verdict (last column) holds it to issue 10's targets: relaxed (or stiffness and
bending 0), resting within 2% of h, cross-section within 3% mean / 10% max, length within 5%, and
on the gap a belly at the blocks' height (>= 95%) at the stiffest setting. The path runs across
the image; over the gap, the table and the bump it runs along the top's centre line or crest as
the camera sees it (TOPS), as a user sketches it (at 15 degrees the middle of the image is on the
blocks' front faces; from 35 degrees up it passes above the bump). `rest` is the skin's median
gap where it lies on terrain, or, where it lies nowhere flat (a stiff plank on stair noses or
across a ball), its least gap (report.json's skin `touch`).
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from scenec.compile import compile_scene
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve

TUBE = Path(__file__).resolve().parents[1] / "tests" / "assets" / "tube.obj"
TERRAINS = {
    "gap": (("solid left { box { corner1 <-4, 0, -1> corner2 <-0.75, 1.5, 1> } }\n"
             "solid right { box { corner1 <0.75, 0, -1> corner2 <4, 1.5, 1> } }\n"), 1.5),
    "stairs": (("solid stairs { stairs { steps 4 width 2 depth 0.8 rise 0.3 } "
               "translate <-1.6, 0, -1> }\n"), 0.0),
    "bump": ("solid bump { sphere { center <0, -1.2, 0> radius 1.6 } }\n", 0.0),
    "table": ("solid table { box { corner1 <-4, 0, -1> corner2 <0.8, 1, 1> } }\n", 1.0),
    "sphere": ("solid ball { sphere { center <0, 0, 0> radius 1.5 } }\n", 0.0),
}


#: the terrains a user sketches along the top of (its centre line or crest, z = 0, as the camera
#: sees it); the others are sketched across the middle of the image (from 35 degrees up that
#: line passes above the bump and met the floor behind it, the strip straddling the bump's foot)
TOPS = {"gap": 1.5, "table": 1.0, "bump": 0.4}


def _scene_text(terrain: str, elevation: float, springs_keys: str) -> str:
    e = math.radians(elevation)
    eye = (0.0, 1.0 + 9.0 * math.sin(e), -9.0 * math.cos(e))
    head = (f"image {{ width 160 height 120 }}\n"
            f"camera {{ location <{eye[0]:.4f}, {eye[1]:.4f}, {eye[2]:.4f}> "
            "look_at <0, 0.8, 0> angle 50 }\n")
    y = 0.5
    if terrain in TOPS:  # along the top's centre line as the camera sees it (at 15 degrees the
        # middle of the image is on the blocks' front faces, a wall no model rests on)
        camera = resolve(SceneFile(Path("s.place"), parse_text(head, "s.place"), ())).camera
        pixel, _ = camera.project(np.array([[0.0, TOPS[terrain], 0.0]]))
        y = round(float(pixel[0, 1]) / 120.0, 4)
    return (head + "light { location <-10, 20, -10> }\nsolid floor { plane { size 40 } }\n"
            f"{TERRAINS[terrain][0]}model tube {{ mesh \"{TUBE}\" }}\n"
            f"path across {{ fractions <0.1, {y}> <0.9, {y}> }}\n"
            f"place tube along across {{ {springs_keys} }}\n")


def _compile(text: str, where: Path):
    where.mkdir(parents=True, exist_ok=True)
    path = where / "s.place"
    path.write_text(text)
    scene = resolve(SceneFile(path, parse_text(text, str(path)), (path,)))
    return compile_scene(scene, where / "out", "s.place")


def _yardstick(nu: int, nv: int) -> float:
    lap = sp.kronsum(sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(nv, nv)),
                     sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(nu, nu))).tocsc()
    start = time.perf_counter()
    splu(lap - 1e-3 * sp.identity(nu * nv, format="csc")).solve(np.ones(nu * nv))
    return time.perf_counter() - start


def scale(tmp: Path) -> None:
    """The springs stage's seconds (report.json) on the gap at 35 degrees with 128 x 16 and
    512 x 64 lattices, against the yardstick, and per mass (the cost should grow linearly)."""
    print("springs stage vs a same-run yardstick (one sparse LU of a Laplacian of the net's size); "
          "goal (issue 11): 512 x 64 converged (failed: []) in <= 2 s")
    print(f"{'net':>8} {'masses':>6} {'seconds':>8} {'x yard':>7} {'us/mass':>8} {'iters':>6} {'failed'}")
    for nu, nv in ((128, 16), (512, 64)):
        keys = f"lattice {nu} {nv} 2 samples {2 * nu} {2 * nv} springs {{ stiffness 20 }}"
        result = _compile(_scene_text("gap", 35, keys), tmp / f"scale{nu}")
        report = result.placed[0].report
        seconds, spring = report["seconds"]["springs"], report["springs"]
        masses = spring["masses"] + spring["followers"]
        yard = _yardstick(nu, nv)
        print(f"{nu:>4}x{nv:<3} {masses:>6} {seconds:>8.3f} {seconds / yard:>7.1f} "
              f"{1e6 * seconds / masses:>8.1f} {spring['iterations']:>6} {spring['failed']}")


def _rest(skin: dict) -> float:
    """The skin's gap to its supports: the median where it lies on terrain, or where it lies
    nowhere flat (a stiff plank on stair noses, a ball) the least gap of its bottom, which
    must touch."""
    for key in ("rest_median", "touch"):
        if skin.get(key) is not None:
            return skin[key]
    return np.nan


def measure(result, terrain: str) -> dict:
    """Issue 10's criteria for one compiled cell, from the placed mesh and report.json's figures:
    springs' own checks (converged, failed), the belly's lowest point over the middle (|x| < 0.2)
    against the support height (gap), the skin's median gap where it lies on the terrain (% of
    h), the cross-section distortion (% mean and max, checks.cross_section), the axis length
    against the model's (%: centroids of 40 slices along u), and the springs stage's seconds."""
    placed = result.placed[0]
    report = placed.report
    v, uvw = placed.mesh.vertices, placed.uvw
    middle = (np.abs(v[:, 0]) < 0.2) & (uvw[:, 2] < 0.05)
    belly = float(v[middle, 1].min()) if middle.any() else float("nan")
    bins = np.clip(((uvw[:, 0] - uvw[:, 0].min()) / max(np.ptp(uvw[:, 0]), 1e-12) * 40).astype(int), 0, 39)
    counts = np.bincount(bins, minlength=40)
    centres = np.stack([np.bincount(bins, weights=v[:, k], minlength=40) for k in range(3)], 1)
    centres = centres[counts > 0] / counts[counts > 0, None]
    length = float(np.linalg.norm(np.diff(centres, axis=0), axis=1).sum())
    model = placed.placement.model.mesh
    low, high = model.bounds
    # the slice centroids span the model's length less one slice
    model_length = float(high[0] - low[0]) * (1 - 1 / 40)
    spring = report["springs"] or {}
    section = report.get("cross_section") or {}
    return {"converged": spring.get("converged"), "failed": spring.get("failed", []),
            "belly": belly, "support": TERRAINS[terrain][1],
            "rest": 100 * _rest(report["contact"]["skin"]) / report["height"],
            "xsec": 100 * section.get("mean", np.nan), "xsecmax": 100 * section.get("max", np.nan),
            "length": 100 * (length / model_length - 1), "seconds": report["seconds"].get("springs", 0.0)}


def verdict(m: dict, k: float, kb: float, stiffest: bool, terrain: str) -> str:
    """The cell against issue 10's targets: `ok`, or the targets it misses."""
    misses = []
    if m["failed"] and (k > 0 or kb > 0):
        misses.append("fell back")
    if not m["rest"] <= 2.0:
        misses.append("rest")
    if not (m["xsec"] <= 3.0 and m["xsecmax"] <= 10.0):
        misses.append("xsec")
    if not abs(m["length"]) <= 5.0:
        misses.append("len")
    if terrain == "gap" and stiffest and not m["belly"] >= 0.95 * m["support"]:
        misses.append("belly")
    return ",".join(misses) or "ok"


def sweep(tmp: Path, elevations=(15, 35, 60), stiffnesses=(0, 5, 20, 100, 1000),
          bendings=(0, 2, 8), terrains=tuple(TERRAINS), render: Path | None = None) -> list[tuple]:
    """Every cell of terrain x elevation x stiffness x bending, one line each; with `render`, the
    corners (lowest and highest elevation, stiffness and bending) of each terrain rendered and
    tiled into render/TERRAIN.png (quality.contact_sheets; the .txt beside it names the tiles)."""
    print(f"\n{'terrain':>7} {'elev':>4} {'stiff':>6} {'bend':>5} {'belly':>6} {'suppt':>5} "
          f"{'rest%h':>6} {'xsec%':>5} {'xmax%':>5} {'len%':>5} {'secs':>5} {'verdict':<12} failed")
    rows, corners = [], []
    ends = ({min(elevations), max(elevations)}, {min(stiffnesses), max(stiffnesses)},
            {min(bendings), max(bendings)})
    for terrain in terrains:
        for elevation in elevations:
            for k in stiffnesses:
                for kb in bendings:
                    keys = f"springs {{ stiffness {k} bending {kb} }}"
                    where = tmp / f"{terrain}{elevation}_{k}_{kb}"
                    result = _compile(_scene_text(terrain, elevation, keys), where)
                    m = measure(result, terrain)
                    m["verdict"] = verdict(m, k, kb, k == max(stiffnesses), terrain)
                    rows.append((terrain, elevation, k, kb, m))
                    if all(x in e for x, e in zip((elevation, k, kb), ends, strict=True)):
                        corners.append((f"{terrain}/e{elevation}/k{k}/b{kb}", {"pov": str(result.pov)}))
                    print(f"{terrain:>7} {elevation:>4} {k:>6g} {kb:>5g} {m['belly']:>6.3f} "
                          f"{m['support']:>5.2f} "
                          f"{m['rest']:>6.2f} {m['xsec']:>5.1f} {m['xsecmax']:>5.1f} {m['length']:>+5.1f} "
                          f"{m['seconds']:>5.2f} {m['verdict']:<12} {', '.join(m['failed']) or '-'}",
                          flush=True)
    ok = sum(r[4]["verdict"] == "ok" for r in rows)
    fell = sum("fell back" in r[4]["verdict"] for r in rows)
    print(f"\n{ok} of {len(rows)} cells meet every target; {fell} fell back to the unrelaxed surface")
    if render is not None:
        from quality import contact_sheets

        for sheet in contact_sheets(corners, render):
            print(f"corners: {sheet}")
    return rows


def main() -> None:
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        render = Path(sys.argv[sys.argv.index("--render") + 1]) if "--render" in sys.argv else None
        if "--quick" in sys.argv:
            sweep(tmp, elevations=(35,), stiffnesses=(0, 20, 1000), bendings=(0, 2), render=render)
            return
        scale(tmp)
        if "--scale" not in sys.argv:
            sweep(tmp, render=render)


if __name__ == "__main__":
    main()
