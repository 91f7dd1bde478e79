"""Compile every numba kernel into its on-disk cache: `python -m scenec._warm` (run by `./run setup`).

Numba's `cache=True` keeps compiled code in `__pycache__` beside each module (it does not look at
PYTHONDONTWRITEBYTECODE), so one run here makes every later process load the kernels instead of
compiling them (tens of seconds on a busy two-core machine). The warm-up compiles a tiny scene
that reaches every kernel: ray casting, the trivariate kernel with and without the Jacobian, both
refinement rules, and a plain OBJ model's reader, weld and crease normals. Then scenec.aot
builds the kernels it called, for the argument types it called them with, ahead of time.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SCENE = """\
image  { width 64 height 48 }
camera { location <0, 4.2, -9.5>  look_at <0, 0.3, 0>  angle 50 }
light  { location <-8, 12, -9> }
solid floor { plane { size 60 } }
solid bump { cylinder { base <0, -2.2, -2>  cap <0, -2.2, 2>  radius 2.5  segments 24 } }
model car { car { length 2.6  width 1.2  height 1.0 } }
model snake { snake { length 3  radius 0.1 } }
path left  { fractions <0.2, 0.54> <0.5, 0.54> }
path right { fractions <0.5, 0.54> <0.8, 0.54> }
place car along left  { lattice 8 4 2  refine { tolerance 0.05  method midpoint } }
place car along right { lattice 8 4 2  refine { tolerance 0.05  method maxerror } }
place snake along right { }
model cube { mesh "cube.obj" }
place cube along left { lattice 8 4 2 }
"""
# a plain OBJ model: its reader, weld and crease normals are compiled kernels too
CUBE = """\
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
"""


def _warm_writer(scene) -> None:
    """The writer's kernels: the warm-up scene's meshes are small, and small meshes are written
    by Python's `%` (emit._text.SMALL), so compile the kernels here on a textured mesh and on a
    plain one (its face rows are another kernel, _int_rows: without it a large untextured
    model's faces started numba's JIT in the writer, ~100 MB and ~0.5 s at 1M triangles)."""
    import numpy as np

    from .emit import _text, pov
    from .geometry.mesh import Material

    solid = scene.solids[0]
    plain = solid.mesh
    parts = np.arange(len(plain.faces)) % 2 - 1
    textured = type(plain)(plain.vertices, plain.faces, plain.normals, parts=parts,
                           materials=(Material("warm", (1.0, 0.5, 0.25)),))
    saved = _text.SMALL, pov.SMALL, _text.SERVED_SMALL, pov.SERVED_SMALL
    _text.SMALL = pov.SMALL = _text.SERVED_SMALL = pov.SERVED_SMALL = -1
    try:
        for mesh in (textured, plain):
            pov.mesh2_include_bytes(pov.EmitObject("warm", mesh, solid.appearance, "warm-up"),
                                    "warm")
    finally:
        _text.SMALL, pov.SMALL, _text.SERVED_SMALL, pov.SERVED_SMALL = saved


def main() -> None:
    import os

    os.environ["SCENEC_AOT"] = "0"  # numba's JIT runs every kernel here: the build records them
    from .compile import compile_scene
    from .lang.resolve import load_scene

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "warm.place"
        path.write_text(SCENE)
        (Path(tmp) / "cube.obj").write_text(CUBE)
        scene = load_scene(path)
        compile_scene(scene, Path(tmp) / "out", str(path))
        _warm_writer(scene)
    import numpy as np

    from .geometry.ops import rows_box  # Mesh.bounds' pass, called from 65k vertices only

    rows_box(np.zeros((2, 3)))
    print(f"scenec: numba kernels compiled and cached in {time.perf_counter() - start:.1f} s")
    from . import aot

    try:
        print(aot.build())
    except Exception as error:  # no C compiler or Python headers: numba's JIT runs the kernels
        print(f"scenec: kernels not compiled ahead of time ({type(error).__name__}: {error}); "
              "numba's JIT runs them (each compile ~0.9 s slower)")


if __name__ == "__main__":
    main()
