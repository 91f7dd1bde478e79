"""Springs (§3.2, issue 10): the sheet's energy against closed forms, the bounded solver against
scipy's L-BFGS-B, bridging by stiffness, the invariants and the fallback, the width rescale."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from scenec.camera import Camera
from scenec.place.springs import bounded_minimum, energy, keep_world_width
from tests.place.test_placement import _compile

GAP = """
image  { width 240 height 80 }
camera { location <0, 20, 0>  look_at <0, 0, 0>  angle 40  sky <0, 0, 1>  orthographic }
light  { location <0, 30, 0> }
solid floor { plane { size 60 } }
solid left  { box { corner1 <-7, 0, -2>  corner2 <-1, 1, 2> } }
solid right { box { corner1 <1, 0, -2>  corner2 <7, 1, 2> } }
model rug { rug { length 8  width 1  thickness 0.05 } }
path across { fractions <0.1, 0.5> <0.9, 0.5> }
"""


def _bottom_over_gap(result) -> float:
    placed = result.placed[0]
    v = placed.mesh.vertices
    bottom = placed.uvw[:, 2] < 1e-9
    middle = bottom & (np.abs(v[:, 0]) < 0.2)
    return float(v[middle, 1].min())


def _place(tmp_path, settings: str):
    text = GAP + f"place rug along across {{ volume extrude  height 0.1  span 0 1  {settings} }}\n"
    return _compile(text, tmp_path)


def test_plate_energy_matches_the_integral_of_a_parabola():
    """E(s) of a net bent into y = c x^2 (straight across v) is the plate's integral
    D/w / 2 * int |p''|^2 dA = D/w / 2 * (2c)^2 * area plus the weight int y dA, D/w = k^4 h^3 / 8."""
    nu, nv, length, width, c, k, h = 41, 5, 4.0, 1.0, 0.05, 3.0, 0.2
    x, z = np.meshgrid(np.linspace(0, length, nu), np.linspace(0, width, nv), indexing="ij")
    ctrl = np.stack([x, np.zeros_like(x), z], axis=-1)
    dirs = np.tile([0.0, 1.0, 0.0], (nu, nv, 1))
    H, g = energy(ctrl, dirs, k, 0.0, h)
    s = (c * x**2).ravel()
    plate = k**4 * h**3 / 8
    # interior rows only carry second differences: (length - 2 a) of the length, a quadrature
    a = length / (nu - 1)
    expected_bend = 0.5 * plate * (2 * c) ** 2 * (length - a) * width
    assert 0.5 * s @ (H @ s) == pytest.approx(expected_bend, rel=0.03)
    expected_weight = np.trapezoid(np.trapezoid(c * x**2, z[0], axis=1), x[:, 0])
    assert g @ s == pytest.approx(expected_weight, rel=1e-9)
    # a plane in any orientation costs no bending
    tilt = (0.3 * x + 0.7 * z).ravel()
    assert abs(tilt @ (H @ tilt)) < 1e-9 * (s @ (H @ s))


def test_bending_term_is_blind_to_parabolas_and_sees_cubics():
    nu, nv = 30, 4
    x, z = np.meshgrid(np.linspace(0, 3, nu), np.linspace(0, 1, nv), indexing="ij")
    ctrl = np.stack([x, np.zeros_like(x), z], axis=-1)
    dirs = np.tile([0.0, 1.0, 0.0], (nu, nv, 1))
    H, _ = energy(ctrl, dirs, 0.0, 2.0, 0.1)
    quad, cubic = (x**2).ravel(), (x**3).ravel()
    assert abs(quad @ (H @ quad)) < 1e-8 * (cubic @ (H @ cubic)) and cubic @ (H @ cubic) > 0


def test_bounded_minimum_agrees_with_lbfgsb():
    """The active-set solver against scipy's L-BFGS-B on the same bound-constrained energy."""
    rng = np.random.default_rng(5)
    nu, nv = 12, 4
    x, z = np.meshgrid(np.linspace(0, 3, nu), np.linspace(0, 0.5, nv), indexing="ij")
    ctrl = np.stack([x, np.where(np.abs(x - 1.5) < 0.6, 0.0, 1.0), z], axis=-1)
    dirs = rng.normal([0.0, 1.0, 0.3], 0.05, (nu, nv, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    H, g = energy(ctrl, dirs, 4.0, 1.0, 0.25)
    H = (H + 1e-9 * sp.identity(nu * nv)).tocsr()
    lo = -rng.uniform(0, 0.2, nu * nv)
    hi = lo + 2.0
    free = np.ones(nu * nv, bool)
    ours, iterations, converged = bounded_minimum(H, g, lo, hi, free, lo.copy(), 100)
    assert converged and iterations < 30
    f = lambda s: (0.5 * s @ (H @ s) + g @ s, H @ s + g)  # noqa: E731
    ref = minimize(f, np.clip(np.zeros_like(lo), lo, hi), jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo, hi, strict=True)), options={"maxiter": 20000, "ftol": 1e-15,
                                                                     "gtol": 1e-12})
    assert f(ours)[0] <= ref.fun + 1e-7 * abs(ref.fun)
    assert np.abs(ours - ref.x).max() < 2e-3


def test_without_springs_the_rug_follows_the_terrain_into_the_gap(tmp_path):
    assert _bottom_over_gap(_place(tmp_path, "")) < 0.2


def test_bridges_monotonically_with_stiffness(tmp_path):
    """0 lies on the floor, the stiffest stays >= 95% of the blocks' height, none in between is
    lower than a softer one; every run either held all invariants or warned."""
    heights = []
    for k in (0, 5, 10, 20, 60):
        result = _place(tmp_path / str(k), f"springs {{ stiffness {k} }}")
        heights.append(_bottom_over_gap(result))
        report = result.report["placements"]["rug_along_across"]["springs"]
        assert report["converged"] == (not report["failed"])
        if report["failed"]:
            assert any("springs kept the unrelaxed surface" in w.message for w in result.warnings)
    assert heights[0] < 0.05 and heights[-1] >= 0.95, heights
    assert all(b >= a - 1e-6 for a, b in zip(heights, heights[1:], strict=False)), heights


def test_a_solver_that_stops_short_keeps_the_unrelaxed_surface_with_a_warning(tmp_path):
    unrelaxed = _bottom_over_gap(_place(tmp_path / "none", ""))
    result = _place(tmp_path / "short", "springs { stiffness 60  steps 1 }")
    report = result.report["placements"]["rug_along_across"]["springs"]
    assert not report["converged"] and "solver converged" in report["failed"]
    assert _bottom_over_gap(result) == pytest.approx(unrelaxed, abs=1e-9)
    warning = next(w for w in result.warnings if "springs kept the unrelaxed surface" in w.message)
    assert "solver converged" in warning.message and warning.loc is not None


@pytest.mark.parametrize("stiffness", [0.0, 1e-3, 10, 1e4, 1e300])
def test_stiffness_sweep_never_flies_off(tmp_path, stiffness):
    result = _place(tmp_path / "springs", f"springs {{ stiffness {stiffness} bending {stiffness / 10} }}")
    v = result.placed[0].mesh.vertices
    assert np.isfinite(v).all()
    # block tops plus the height (or where the unrelaxed surface already rings): nothing flew away
    top = max(1.0 + 0.1, _place(tmp_path / "none", "").placed[0].mesh.vertices[:, 1].max())
    assert v[:, 1].max() < top + 0.02 * 0.1
    assert v[:, 1].min() > -1e-6  # nothing fell through the floor


def test_keep_world_width_restores_a_row_moved_toward_the_eye():
    """A row across the strip at depth 10, moved along its camera rays to depth 6, shrinks to
    6/10 of its world width; the rescale gives the width back (closed form: similar triangles)."""
    camera = Camera(location=(0.0, 0.0, 0.0), look_at=(0.0, 0.0, 1.0), angle=60.0, width=160, height=120)
    z = np.linspace(-0.5, 0.5, 7)
    before = np.stack([np.zeros(7), z, np.full(7, 10.0)], axis=-1)[None].repeat(3, axis=0)
    after = before * 0.6  # the rays all start at the eye
    fixed = keep_world_width(before, after, camera)
    width = np.linalg.norm(fixed[:, -1] - fixed[:, 0], axis=-1)
    assert np.allclose(width, 1.0) and np.allclose(fixed[:, 3], after[:, 3])
