"""Springs (§3.2, issue 10): the sheet's energy against closed forms (a parabola's curvature,
straight sheets free however spaced and wherever along the rays), the interior-point solver against
scipy's SLSQP, bridging by stiffness, the invariants and the fallback, the width rescale."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from scenec.camera import Camera
from scenec.place.springs import _row_violation, keep_world_width, no_stretch, untangle
from scenec.place.springs_energy import SheetEnergy
from scenec.place.springs_solve import interior_minimum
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


def _flat_net(nu: int, nv: int, length: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    x, z = np.meshgrid(np.linspace(0, length, nu), np.linspace(0, width, nv), indexing="ij")
    return x, z


def test_plate_energy_matches_the_integral_of_a_parabola():
    """Vertical lines (parallel), the net bent into y = c x^2: E is the small-deflection plate's
    (D/w)/2 int (y'')^2 dA = (D/w)/2 (2c)^2 A over the interior nodes' footprint, plus the weight
    int y dA, D/w = k^4 h^3 / 8."""
    nu, nv, length, width, c, k, h = 81, 5, 4.0, 1.0, 0.05, 3.0, 0.2
    x, z = _flat_net(nu, nv, length, width)
    ctrl = np.stack([x, np.zeros_like(x), z], axis=-1)
    dirs = np.tile([0.0, 1.0, 0.0], (nu, nv, 1))
    sheet = SheetEnergy(ctrl, dirs, k, 0.0, h, None)
    s = (c * x**2).ravel()
    a, b = length / (nu - 1), width / (nv - 1)
    plate = k**4 * h**3 / 8
    expected_bend = 0.5 * plate * (2 * c) ** 2 * (nu - 2) * a * (nv - 2) * b
    expected_weight = np.trapezoid(np.trapezoid(c * x**2, z[0], axis=1), x[:, 0])
    bend = sheet.value(s) - sheet.gravity @ s
    assert bend == pytest.approx(expected_bend, rel=1e-3)
    assert sheet.gravity @ s == pytest.approx(expected_weight, rel=1e-9)


def test_a_straight_sheet_costs_nothing_seen_in_perspective_however_spaced():
    """Masses on camera rays at uneven spacings: any plane that cuts the rays (tilted, moved toward
    the eye, scaled about it) has zero bending energy, a bent one does not; at the plane the
    Gauss-Newton model's gradient is the weight alone."""
    rng = np.random.default_rng(3)
    nu, nv = 20, 5
    x = np.cumsum(rng.uniform(0.1, 0.4, nu))
    z = np.linspace(-0.3, 0.3, nv)
    X, Z = np.meshgrid(x - x.mean(), z, indexing="ij")
    ctrl = np.stack([X, np.zeros_like(X), Z + 4.0], axis=-1)  # the floor y = 0, ahead of the eye
    eye = np.array([0.3, 3.0, -2.0])
    dirs = eye - ctrl
    t0 = np.linalg.norm(dirs, axis=-1)
    dirs /= t0[..., None]
    sheet = SheetEnergy(ctrl, dirs, 5.0, 2.0, 0.1, eye)
    normal, offset = np.array([0.2, 1.0, -0.4]), 0.7  # the plane normal . p = offset
    along = np.einsum("ijk,k->ij", dirs, normal)
    s = ((offset - ctrl @ normal) / along).ravel()  # where each ray meets the plane
    moved = ctrl + s.reshape(nu, nv)[..., None] * dirs
    assert np.allclose(moved @ normal, offset)
    bend = lambda s: sheet.value(s) - sheet.gravity @ s  # noqa: E731
    bent = s + 0.05 * np.sin(np.arange(nu * nv) / 3.0)
    assert abs(bend(s)) < 1e-12 * bend(bent) and bend(bent) > 0
    H, g = sheet.model(s)
    assert np.abs(H @ s + g - sheet.gravity).max() < 1e-6 * np.abs(sheet.gravity).max()


def test_bending_term_is_blind_to_parabolas_and_sees_cubics():
    """Bending resists changes of curvature: y'' constant (a parabola, small deflection) costs
    nothing, a cubic does."""
    nu, nv = 30, 4
    x, z = _flat_net(nu, nv, 3.0, 1.0)
    ctrl = np.stack([x, np.zeros_like(x), z], axis=-1)
    dirs = np.tile([0.0, 1.0, 0.0], (nu, nv, 1))
    sheet = SheetEnergy(ctrl, dirs, 0.0, 2.0, 0.1, None)
    bend = lambda s: sheet.value(s) - sheet.gravity @ s  # noqa: E731
    quad, cubic = 0.01 * (x**2).ravel(), 0.01 * (x**3).ravel()
    assert abs(bend(quad)) < 1e-8 * bend(cubic) and bend(cubic) > 0


def test_interior_minimum_agrees_with_slsqp():
    """The interior-point solver against scipy's SLSQP on a beam over samples of random terrain."""
    rng = np.random.default_rng(1)
    n, m = 40, 120
    D2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)).tocsr()
    H = (50 * D2.T @ D2).tocsr()
    g = np.full(n, 0.1)
    C = sp.csr_matrix(rng.uniform(0, 1, (m, n)) * (rng.uniform(size=(m, n)) < 0.05))
    lo = np.where((rng.uniform(size=m) < 0.5) & (np.diff(C.indptr) > 0), rng.normal(size=m) - 1, -np.inf)
    ours, iterations, converged = interior_minimum(H, g, C, lo, np.ones(n, bool), np.zeros(n), 10.0,
                                                   1.0, float(g.sum()), 200)
    assert converged and iterations < 60
    keep = np.isfinite(lo)
    ref = minimize(lambda x: 0.5 * x @ (H @ x) + g @ x, np.zeros(n), jac=lambda x: H @ x + g,
                   constraints=[{"type": "ineq", "fun": lambda x: C[keep] @ x - lo[keep],
                                 "jac": lambda x: C[keep].toarray()}],
                   bounds=[(-10, 10)] * n, method="SLSQP", options={"maxiter": 1000, "ftol": 1e-14})
    assert ref.success
    f = lambda x: 0.5 * x @ (H @ x) + g @ x  # noqa: E731
    assert f(ours) <= ref.fun + 1e-4 * abs(ref.fun)
    assert (C[keep] @ ours - lo[keep]).min() > -1e-8
    assert np.abs(ours - ref.x).max() < 1e-3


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


def _profile(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([x, y, np.zeros_like(x)], axis=1)


def test_row_check_tells_a_hanging_end_from_a_ski_jump():
    """A cantilever under its weight lies below its tangent at the support: held. The same end
    curving up (a ski jump) rises above the line from its support: caught, by the hand-computed
    amount (the quadratic's rise over the line through the support and the sample h out)."""
    h = 0.1
    x = np.linspace(0.0, 2.0, 201)
    rest = x <= 1.0
    hang = np.where(rest, 0.0, -0.3 * (x - 1.0) ** 2)
    above, lift, _ = _row_violation(_profile(x, hang), rest, h)
    assert above == 0.0 and lift <= 1e-12
    jump = np.where(rest, 0.0, 0.3 * (x - 1.0) ** 2)
    _, lift, _ = _row_violation(_profile(x, jump), rest, h)
    # the line runs from (1, 0) through (1.1, 0.003): at x = 2 it is 0.03 below 0.3
    assert lift == pytest.approx(0.3 - 0.03, rel=1e-6)


def test_row_check_lets_a_bridge_sag_but_not_float():
    """Between two resting stretches a sheet may sag (held) but not rise above the higher one."""
    h = 0.1
    x = np.linspace(-2.0, 2.0, 401)
    rest = np.abs(x) >= 1.0
    sag = np.where(rest, 1.0, 1.0 - 0.05 * (1 - x**2))
    assert _row_violation(_profile(x, sag), rest, h) == (0.0, 0.0, 0.0)
    hump = np.where(rest, 1.0, 1.0 + 0.05 * (1 - x**2))
    above, _, _ = _row_violation(_profile(x, hump), rest, h)
    assert above == pytest.approx(0.05, rel=1e-9)


def test_row_check_holds_a_sag_to_what_the_stiffness_allows():
    """Over a span L = 2 (supports at x = -1 and 1, h = 0.1) the check allows twice the simply
    supported beam's L^4 / (9.6 k^4 h^3) plus 2% of h: stiffness 20 allows 32 / 1536 + 0.002
    = 0.02283, so a sag of 0.015 holds and one of 0.05 exceeds it by 0.02717; stiffness 0 checks
    none."""
    h, k = 0.1, 20.0
    x = np.linspace(-2.0, 2.0, 401)
    rest = np.abs(x) >= 1.0
    allowed = 2 * 2.0**4 / (9.6 * k**4 * h**3) + 0.02 * h
    assert allowed == pytest.approx(0.022833, rel=1e-4)
    for depth, excess in ((0.015, 0.0), (0.05, 0.05 - allowed)):
        y = np.where(rest, 1.0, 1.0 - depth * (1 - x**2))
        _, _, sag = _row_violation(_profile(x, y), rest, h, k)
        assert max(sag, 0.0) == pytest.approx(excess, abs=1e-9)
    assert _row_violation(_profile(x, np.where(rest, 1.0, 0.0)), rest, h, 0.0)[2] == 0.0


def test_untangle_takes_out_backward_steps_and_keeps_the_ends():
    """A row whose points step back (stacked control points laid side by side by a bridge) comes
    out with no step backward (the backward one becomes a standstill), its ends where they were."""
    x = np.array([0.0, 1.0, 2.0, 1.8, 1.9, 2.1, 3.0, 4.0, 5.0])
    row = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)
    net = np.stack([row, row + [0.0, 0.0, 1.0]], axis=1)  # (9, 2, 3)
    fixed = untangle(net)
    assert (np.diff(fixed[:, :, 0], axis=0) >= -1e-12).all()
    assert np.diff(fixed[:, :, 0], axis=0).min() < np.diff(net[:, :, 0], axis=0).min() + 0.25
    assert np.allclose(fixed[[0, -1]], net[[0, -1]])


def test_no_stretch_linearisation_bounds_the_true_length():
    """E s >= lo is the first-order form of |p_b - p_a| <= rest: at the offsets it was built at
    it is met with slack rest - length; along a step that keeps the linear form exactly tight
    the true length is at least rest (|.| is convex), so each pass can only overshoot and the next
    one tightens."""
    rng = np.random.default_rng(5)
    P = rng.normal(size=(6, 3))
    V = rng.normal(size=(6, 3))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    edges = (np.array([0, 1, 2, 3, 4]), np.array([1, 2, 3, 4, 5]))
    length0 = np.linalg.norm(P[edges[1]] - P[edges[0]], axis=1)
    rest = 1.1 * length0
    s = np.zeros(6)
    E, lo = no_stretch(P, V, s, edges, rest)
    assert np.allclose(E @ s - lo, rest - length0)
    step = rng.normal(size=6)
    step *= np.min((rest - length0) / np.maximum(-(E @ step), 1e-12))
    p = P + step[:, None] * V
    true = np.linalg.norm(p[edges[1]] - p[edges[0]], axis=1)
    tight = np.argmin(E @ step - lo)
    assert (E @ step - lo).min() == pytest.approx(0.0, abs=1e-12)
    assert true[tight] >= rest[tight] - 1e-12


@pytest.mark.parametrize("band", [5, 120])
def test_factor_solves_like_numpy_for_narrow_and_wide_bands(band):
    """The interior-point factor (banded Cholesky below springs_solve._BAND, SuperLU above it)
    against numpy's dense solve on a random symmetric positive definite banded matrix; a
    singular one raises LinAlgError either way."""
    from scipy.linalg import LinAlgError

    from scenec.place.springs_solve import _banded_solver

    rng = np.random.default_rng(band)
    n = 400
    B = sp.random(n, n, density=0.02, random_state=rng, format="coo")
    keep = np.abs(B.row - B.col) <= band
    B = sp.csr_matrix((B.data[keep], (B.row[keep], B.col[keep])), shape=(n, n))
    M = (B @ B.T + sp.identity(n)).tocsr()
    rhs = rng.normal(size=n)
    assert np.allclose(_banded_solver(M)(rhs), np.linalg.solve(M.toarray(), rhs), rtol=1e-9, atol=1e-12)
    singular = M.tolil()
    singular[:, 0] = 0.0
    singular[0, :] = 0.0
    with pytest.raises(LinAlgError):
        _banded_solver(singular.tocsr())
