"""scenec.jit: kernels compiled on first call, numba not imported by a compile that needs none."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from scenec.jit import LazyKernel, njit, prange

ROOT = Path(__file__).resolve().parents[1]


@njit(inline="always")
def _twice(x):
    return 2.0 * x


@njit(parallel=True)
def _double_all(x):
    out = np.empty_like(x)
    for i in prange(x.size):
        out[i] = _twice(x[i])
    return out


def test_a_kernel_compiles_on_first_call_with_the_kernels_it_calls():
    x = np.arange(1000.0)
    assert isinstance(_double_all, LazyKernel)
    np.testing.assert_array_equal(_double_all(x), 2.0 * x)
    dispatcher = _double_all.dispatcher()
    assert dispatcher.signatures  # numba compiled it (not run as Python)
    assert type(_twice).__module__.startswith("numba")  # the callee bound as numba's dispatcher
    # prange was bound to numba's: the loop is a parfor, so numba reports a parallel region
    import numba

    assert globals()["prange"] is numba.prange
    assert dispatcher.get_metadata(dispatcher.signatures[0])["parfor_diagnostics"].has_setup


def test_a_rigid_compile_never_imports_numba(tmp_path):
    code = ("import sys\nfrom scenec.cli import main\n"
            f"assert main(['compile', 'scenes/stairs.place', '-o', {str(tmp_path)!r}, '-q']) == 0\n"
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False", out.stderr
    assert (tmp_path / "stairs.inc").is_file()


def _modules_after(argv: list[str]) -> set[str]:
    code = ("import sys\nfrom scenec.cli import main\n"
            f"assert main({argv!r}) == 0\n"
            "print(' '.join(sorted(m for m in sys.modules if m.startswith('scipy'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True)
    return set(out.stdout.split())


def test_a_placement_compile_imports_only_the_scipy_it_needs(tmp_path):
    """scipy.interpolate (0.2-0.3 s to import with optimize, fft, special, spatial), ndimage
    and spatial stay out of a compile with placements, springs and keyed settings: the sketch,
    the PCHIP keys and the springs' sliding max are numpy (spline.interp, springs)."""
    for scene in ("bridge", "snake_slide"):
        loaded = _modules_after(["compile", f"scenes/{scene}.place", "-o", str(tmp_path / scene),
                                 "-q"])
        assert "scipy.linalg" in loaded  # numba's start-up and the banded solves need it
        heavy = {"scipy.interpolate", "scipy.ndimage", "scipy.optimize", "scipy.fft"}
        assert not heavy & loaded, (scene, heavy & loaded)
        if scene == "snake_slide":  # no dodecahedron (its hull is scipy.spatial's); the
            assert "scipy.spatial" not in loaded  # gait's elliptic integrals are scipy.special's


def test_the_teapot_compiles_without_scipy(tmp_path):
    loaded = _modules_after(["compile", "scenes/teapot.place", "-o", str(tmp_path), "-q"])
    assert not loaded, loaded
