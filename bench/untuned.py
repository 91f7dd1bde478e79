"""Springs on scenes nobody tuned (issue 10's habit: judge a change by scenes you did not write it
for): terrains x cameras x models x springs, written once from scratch and never adjusted to the
results. Each cell's line says whether the springs relaxed or fell back (and why), what the
placement warned about, the cross-section's largest distortion, the folded vertices and how
much of the model lies outside the frame.

    .venv/bin/python bench/untuned.py                  # every cell (~1-2 minutes)
    .venv/bin/python bench/untuned.py --filter log     # cells whose name contains it
    .venv/bin/python bench/untuned.py --render DIR     # + each terrain's cells tiled in DIR

The matrix found three bugs the sweep (bench/springs.py) did not: a soft snake along a log's
flank stood on its edge and left the frame; a rug sketched down a box's face was lifted 18
units by the clearance; stiff rugs over a log or a ring fell back, crumpled, for a fraction of
a pixel off the sketch.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
from pathlib import Path

import numpy as np

from scenec.compile import compile_scene
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve

TERRAINS = {
    "log": "solid log { cylinder { base <0, 0.35, -1.2> cap <0, 0.35, 1.2> radius 0.35 } }\n",
    "ramp": ("solid ramp { box { corner1 <-1, 0, -1> corner2 <1, 0.25, 1> } rotate <0, 0, 14> "
             "translate <0.3, 0, 0> }\nsolid step { box { corner1 <0.9, 0, -1> corner2 <2.5, 0.7, 1> } }\n"),
    "torus": "solid ring { torus { major 0.9 minor 0.25 } translate <0, 0.25, 0> }\n",
    "cone": "solid hill { cone { base <0, 0, 0> base_radius 1.3 cap <0, 0.9, 0> cap_radius 0.05 } }\n",
    "steps2": ("solid low { box { corner1 <-2.5, 0, -1> corner2 <0, 0.3, 1> } }\n"
               "solid high { box { corner1 <0, 0, -1> corner2 <2.5, 0.8, 1> } }\n"),
    "halfball": "solid ball { sphere { center <0.4, -0.4, 0.3> radius 1.0 } }\n",
}
CAMERAS = {"az30": "<-3.2, 3.8, -5.6>", "az-40": "<4.0, 2.6, -4.8>", "az60e30": "<-5.0, 3.4, -2.9>",
           "e70": "<0.3, 6.6, -2.4>"}
MODELS = {"snake": "snake { length 3.4 radius 0.12 }",
          "rug": "box { corner1 <-1.7, 0, -0.35> corner2 <1.7, 0.05, 0.35> }"}
SPRINGS = {"soft": "stiffness 1 bending 2", "stiff": "stiffness 30"}
IMAGE = (160, 120)


def scene_text(terrain: str, camera: str, model: str, springs: str) -> str:
    return (f"image {{ width {IMAGE[0]} height {IMAGE[1]} }}\n"
            f"camera {{ location {CAMERAS[camera]} look_at <0, 0.4, 0> angle 48 }}\n"
            "light { location <-6, 10, -8> }\nsolid floor { plane { size 40 } }\n"
            f"{TERRAINS[terrain]}model m {{ {MODELS[model]} }}\n"
            "path p { fractions <0.15, 0.55> <0.5, 0.5> <0.85, 0.47> }\n"
            f"place m along p {{ springs {{ {SPRINGS[springs]} }} }}\n")


def _tag(message: str) -> str:
    """A warning's first words, as a short tag."""
    for key, tag in (("springs kept", "fell back"), ("folds at", "folds"), ("cross-section", "xsec"),
                     ("floats", "floats"), ("rests nowhere", "rests nowhere"), ("cuts", "cuts"),
                     ("volume offset", "lowered"), ("folded", None)):
        if key in message:
            return tag
    return message.split(":")[0][:20]


def run_cell(terrain: str, camera: str, model: str, springs: str, folder: Path) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "cell.place"
    text = scene_text(terrain, camera, model, springs)
    path.write_text(text)
    scene = resolve(SceneFile(path, parse_text(text, str(path)), (path,)))
    result = compile_scene(scene, folder / "out", "cell.place")
    placed = result.placed[0]
    report = placed.report
    pixels, _ = scene.camera.project(placed.mesh.vertices)
    inside = ((pixels >= -1) & (pixels <= np.array(IMAGE) + 1)).all(axis=1)
    tags = [t for t in (_tag(w["message"]) for w in report["warnings"]) if t]
    spring = report["springs"] or {}
    return {"relaxed": spring.get("converged"), "failed": spring.get("failed", []),
            "warnings": tags, "xsec_max": 100 * (report.get("cross_section") or {}).get("max", np.nan),
            "folded": report["folds"]["vertices_folded"], "outside": 100 * float(1 - inside.mean()),
            "pov": str(result.pov)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--filter", default="", help="only cells whose name contains this")
    parser.add_argument("--render", type=Path, help="render every cell and tile each terrain's cells here")
    args = parser.parse_args(argv)
    names = [c for c in itertools.product(TERRAINS, CAMERAS, MODELS, SPRINGS)
             if args.filter in "/".join(c)]
    print(f"{'cell':<28} {'springs':<34} {'xmax%':>6} {'folded':>6} {'out%':>5}  warnings")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, cell in enumerate(names):
            name = "/".join(cell)
            r = run_cell(*cell, Path(tmp) / f"c{i}")
            rows.append((name, r))
            state = "relaxed" if r["relaxed"] else "fell back: " + ", ".join(r["failed"])
            print(f"{name:<28} {state[:34]:<34} {r['xsec_max']:>6.1f} {r['folded']:>6} "
                  f"{r['outside']:>5.1f}  {', '.join(r['warnings']) or '-'}", flush=True)
        quiet = sum(not r["warnings"] for _, r in rows)
        fell = sum(not r["relaxed"] for _, r in rows)
        out = sum(r["outside"] > 0 for _, r in rows)
        print(f"\n{quiet} of {len(rows)} cells with no warning; {fell} fell back; {out} with part of "
              "the model outside the frame")
        if args.render is not None:
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from quality import contact_sheets

            for sheet in contact_sheets(rows, args.render):
                print(f"sheet: {sheet}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
