"""Mass-spring relaxation on a 128 x 16 contact grid: time to converge, sag over a gap for a
sweep of stiffness, the final penetration, and a yardstick measured in the same process (a
sparse direct solve of the unconstrained equilibrium of the same grid), since this machine is
shared and absolute times are noisy.

    .venv/bin/python bench/springs.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from scenec.lang.errors import Collector
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from scenec.place import stage
from scenec.place.springs import SpringSettings, relax
from scenec.raycast import Raycaster

GAP = """
image  { width 640 height 160 }
camera { location <0, 20, 0>  look_at <0, 0, 0>  angle 40  sky <0, 0, 1>  orthographic }
light  { location <0, 30, 0> }
solid floor { plane { size 60 } }
solid left  { box { corner1 <-7, 0, -2>  corner2 <-1, 1, 2> } }
solid right { box { corner1 <1, 0, -2>  corner2 <7, 1, 2> } }
model rug { rug { length 8  width 1  thickness 0.05 } }
path across { fractions <0.1, 0.5> <0.9, 0.5> }
place rug along across { volume extrude  height 0.1  span 0 1  samples 256 32  lattice 128 16 2 }
"""


def _scene():
    statements = parse_text(GAP, "bench.place")
    return resolve(SceneFile(Path("bench.place"), statements, ()))


def _net(scene):
    """The fitted 128 x 16 contact net and its directions, exactly as the stage builds them."""
    captured = {}
    original = stage.relax

    def spy(ctrl, dirs, raycaster, settings):
        captured.update(ctrl=ctrl, dirs=dirs, raycaster=raycaster)
        return original(ctrl, dirs, raycaster, settings)

    stage.relax = spy
    try:
        placement = scene.placements[0]
        springs = {**placement.settings, "springs": {"direction": "ray"}}
        from dataclasses import replace

        stage.place_one(scene.camera, Raycaster([s.mesh for s in scene.solids]),
                        replace(placement, settings=springs), Collector())
    finally:
        stage.relax = original
    return captured["ctrl"], captured["dirs"], captured["raycaster"]


def _yardstick(nu: int, nv: int) -> float:
    """Seconds for a sparse direct solve of a 2D Laplacian equilibrium of the same grid."""
    lap = sp.kronsum(sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(nv, nv)),
                     sp.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(nu, nu))).tocsc()
    rhs = np.ones(nu * nv)
    start = time.perf_counter()
    for _ in range(5):
        spsolve(lap - 1e-3 * sp.identity(nu * nv, format="csc"), rhs)
    return (time.perf_counter() - start) / 5


def main() -> None:
    scene = _scene()
    ctrl, dirs, raycaster = _net(scene)
    nu, nv, _ = ctrl.shape
    yard = _yardstick(nu, nv)
    gap = (np.abs(ctrl[..., 0]) < 0.2)
    print(f"contact net {nu} x {nv}; yardstick (sparse solve of the same grid) {yard * 1e3:.1f} ms")
    print(f"{'stiffness':>10} {'bending':>8} {'seconds':>8} {'x yard':>7} {'steps':>6} {'conv':>5} "
          f"{'bottom over gap':>16}")
    for k, kb in ((0.5, 0), (2, 0), (8, 0), (32, 0), (128, 0), (200, 0.01), (1e4, 1e3)):
        settings = SpringSettings(stiffness=k, bending=kb)
        relax(ctrl, dirs, raycaster, settings)  # warm caches
        start = time.perf_counter()
        out, stats = relax(ctrl, dirs, raycaster, settings)
        seconds = time.perf_counter() - start
        print(f"{k:>10g} {kb:>8g} {seconds:>8.3f} {seconds / yard:>7.1f} {stats['steps']:>6} "
              f"{str(stats['converged']):>5} {out[..., 1][gap].min():>16.3f}")


if __name__ == "__main__":
    main()
