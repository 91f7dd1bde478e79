"""Springs (§3.2, issue 10): the beam's energy against closed forms (a circle's curvature, straight
lines free on converging rays however spaced, Euler-Bernoulli sag and droop), the box solver
against scipy's L-BFGS-B, and on scenes: bridging by stiffness, a tube across a gap seen at an
angle, an end past a table edge, the checks and the fallback."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from scenec.compile import compile_scene
from scenec.lang.resolve import load_scene
from scenec.place.springs_beam import Beam, coefficients, rigid, settle, taut, upper_hull
from scenec.place.springs_check import _row_violation
from scenec.place.springs_solve import box_minimum, interior_minimum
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

TUBE = Path(__file__).resolve().parents[1] / "assets" / "tube.obj"


def _angled(terrain: str, elevation: float, keys: str) -> str:
    """The tube (radius 0.2, length 6) along a straight sketch, camera `elevation` degrees up."""
    e = math.radians(elevation)
    return (f"image {{ width 160 height 120 }}\n"
            f"camera {{ location <0, {1 + 9 * math.sin(e):.4f}, {-9 * math.cos(e):.4f}> "
            "look_at <0, 0.8, 0> angle 50 }\n"
            "light { location <-10, 20, -10> }\nsolid floor { plane { size 40 } }\n"
            f"{terrain}model tube {{ mesh \"{TUBE}\" }}\n"
            "path across { fractions <0.1, 0.5> <0.9, 0.5> }\n"
            f"place tube along across {{ {keys} }}\n")


BLOCKS = ("solid left { box { corner1 <-4, 0, -1> corner2 <-0.75, 1.5, 1> } }\n"
          "solid right { box { corner1 <0.75, 0, -1> corner2 <4, 1.5, 1> } }\n")
TABLE = "solid table { box { corner1 <-4, 0, -1> corner2 <0.8, 1, 1> } }\n"


def _bottom_over_gap(result) -> float:
    placed = result.placed[0]
    v = placed.mesh.vertices
    bottom = placed.uvw[:, 2] < 1e-9
    middle = bottom & (np.abs(v[:, 0]) < 0.2)
    return float(v[middle, 1].min())


def _place(tmp_path, settings: str):
    text = GAP + f"place rug along across {{ volume extrude  height 0.1  span 0 1  {settings} }}\n"
    return _compile(text, tmp_path)


def _line(K: int, length: float) -> np.ndarray:
    x = np.linspace(0.0, length, K)
    return np.stack([x, np.zeros(K), np.zeros(K)], axis=1)


def _vertical(K: int) -> np.ndarray:
    return np.tile([0.0, 1.0, 0.0], (K, 1))


def _bending(beam: Beam, s: np.ndarray) -> float:
    beam.lag(s)
    return beam.value(s) - float(beam.load @ beam.points(s)[:, 1])


def test_bending_energy_of_a_circle_is_d_over_2_kappa_squared_times_length():
    """Masses on an arc of radius R: (D/w)/2 int kappa^2 ds = D / (2 R^2) times the arc length
    between the first and last joints, to the discretisation's O(angle^2)."""
    R, K, arc = 2.0, 401, 1.5
    theta = np.linspace(0.0, arc / R, K)
    c = np.stack([R * np.sin(theta), R * (1 - np.cos(theta)), np.zeros(K)], axis=1)
    D, _ = coefficients(7.0, 0.0, 0.1)
    beam = Beam(c, _vertical(K), D, 0.0, 0.1)
    step = arc / (K - 1)
    expected = D / (2 * R**2) * (K - 2) * step
    assert _bending(beam, np.zeros(K)) == pytest.approx(expected, rel=1e-4)


def test_a_straight_line_on_converging_rays_costs_no_bending_however_spaced():
    """Masses on camera rays through a straight line at random spacings: the beam's bending is
    zero wherever along the rays the line lies; a bent one costs."""
    rng = np.random.default_rng(3)
    K = 40
    x = np.sort(rng.uniform(-2, 2, K))
    c = np.stack([x, np.zeros(K), np.full(K, 4.0)], axis=1)
    eye = np.array([0.3, 3.0, -2.0])
    V = eye - c
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    beam = Beam(c, V, *coefficients(5.0, 2.0, 0.1), 0.1)
    # another straight line, nearer the eye, tilted: where each ray meets the plane y = 0.5 + 0.1 x
    t = (0.5 + 0.1 * c[:, 0] - c[:, 1]) / (V[:, 1] - 0.1 * V[:, 0])
    steps = np.diff(beam.points(t), axis=0)
    assert np.allclose(np.diff(steps[:, 1] / steps[:, 0]), 0)  # the points are on one line
    assert abs(_bending(beam, t)) < 1e-18
    assert _bending(beam, t + 0.05 * np.sin(np.arange(K))) > 1e-3


def test_gradient_matches_finite_differences():
    """The model's gradient against central differences of value(), with bending, the
    stretch past the longest length and the weight all active."""
    rng = np.random.default_rng(1)
    K = 30
    c = np.cumsum(rng.normal(size=(K, 3)) * 0.1 + [0.1, 0, 0], axis=0)
    V = rng.normal(size=(K, 3))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    beam = Beam(c, V, 0.7, 0.01, 0.2)
    beam.longest *= 0.9  # every segment stretched past it
    beam.scale = np.sqrt(beam.axial / beam.longest)
    s = rng.normal(size=K) * 0.02
    _, g = beam.model(s)
    step = 1e-6
    numeric = np.array([(beam.value(s + step * e) - beam.value(s - step * e)) / (2 * step)
                        for e in np.eye(K)])
    assert np.abs(numeric - g).max() < 1e-6 * np.abs(g).max()


def test_box_minimum_agrees_with_lbfgsb():
    """The projected Newton solver against scipy's L-BFGS-B on a banded quadratic with bounds
    pressing on about half the variables."""
    rng = np.random.default_rng(7)
    n = 60
    D2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)).tocsr()
    A = (50 * D2.T @ D2 + 0.01 * sp.identity(n)).tocsr()
    b = rng.normal(size=n)
    lo = np.where(rng.uniform(size=n) < 0.5, rng.normal(size=n), -np.inf)
    hi = np.where((rng.uniform(size=n) < 0.4) & np.isfinite(lo), lo + 0.5, np.inf)
    ours, iterations, ok = box_minimum(A, b, lo, hi, np.zeros(n), 200, 1e-12)
    ref = minimize(lambda x: 0.5 * x @ (A @ x) + b @ x, np.clip(np.zeros(n), lo, hi),
                   jac=lambda x: A @ x + b, bounds=list(zip(lo, hi, strict=True)), method="L-BFGS-B",
                   options={"maxiter": 100000, "ftol": 1e-15, "gtol": 1e-12})
    f = lambda x: 0.5 * x @ (A @ x) + b @ x  # noqa: E731
    assert ok and iterations < 30
    assert f(ours) <= ref.fun + 1e-9 * abs(ref.fun)
    assert (ours >= lo - 1e-12).all() and (ours <= hi + 1e-12).all()


def test_simply_supported_beam_sags_as_euler_bernoulli():
    """Vertical lines, supports at both ends only: the middle sags 5 w L^4 / (384 D)."""
    K, L, k, h = 201, 2.0, 20.0, 0.1
    D, _ = coefficients(k, 0.0, h)
    beam = Beam(_line(K, L), _vertical(K), D, 0.0, h)
    lo = np.full(K, -np.inf)
    lo[[0, -1]] = 0.0
    s, _, _, ok = settle(beam, lo, np.full(K, np.inf), np.ones(K, bool), 3000, h)
    assert ok
    assert -s[K // 2] == pytest.approx(5 * L**4 / (384 * D), rel=2e-3)


def test_stiffness_k_means_a_free_end_k_h_long_droops_by_h_in_the_small_deflection_limit():
    """A cantilever clamped along a table (held masses) droops w l^4 / (8 D) at its tip; with
    D / w = k^4 h^3 / 8 that is h (l / (k h))^4: here l = k h / 4, a droop of h / 256."""
    k, h = 8.0, 0.1
    D, _ = coefficients(k, 0.0, h)
    reach = k * h / 4
    K = 601  # the held joint at the root is first order in the spacing: 8%, 4%, 2% at 151, 301, 601
    c = _line(K, 2 * reach) - [reach, 0.0, 0.0]  # the table under x < 0
    free = c[:, 0] > 0
    beam = Beam(c, _vertical(K), D, 0.0, h)
    s, _, _, ok = settle(beam, np.where(free, -np.inf, 0.0), np.full(K, np.inf), free, 3000, h)
    assert ok
    assert -s[-1] == pytest.approx(h / 256, rel=3e-2)


def test_upper_hull_lays_a_string_over_the_points():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([0.0, 2.0, 1.0, 2.0, 0.0])
    assert np.allclose(upper_hull(x, y), [0.0, 2.0, 2.0, 2.0, 0.0])


def test_without_springs_the_rug_follows_the_terrain_into_the_gap(tmp_path):
    assert _bottom_over_gap(_place(tmp_path, "")) < 0.2


def test_bridges_monotonically_with_stiffness(tmp_path):
    """0 lies on the floor, the stiffest stays >= 95% of the blocks' height, none in between is
    lower than a softer one; every run held all its checks."""
    heights = []
    for k in (0, 1, 2, 5, 60):
        result = _place(tmp_path / str(k), f"springs {{ stiffness {k} }}")
        heights.append(_bottom_over_gap(result))
        report = result.report["placements"]["rug_along_across"]["springs"]
        assert report["converged"] and not report["failed"], report["failed"]
    assert heights[0] < 0.05 and heights[-1] >= 0.95, heights
    assert all(b >= a - 1e-6 for a, b in zip(heights, heights[1:], strict=False)), heights
    assert heights[1] < heights[-1] - 0.05, heights  # a soft rug sags into the gap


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
    top = max(1.0 + 0.1, _place(tmp_path / "none", "").placed[0].mesh.vertices[:, 1].max())
    assert v[:, 1].max() < top + 0.02 * 0.1
    assert v[:, 1].min() > -1e-6  # nothing fell through the floor


def _ring_errors(placed, x_range: tuple[float, float]) -> np.ndarray:
    """The tube's cross-section error at each of its vertex rings whose centre lies in x_range:
    the largest |distance to the ring's centroid - 0.2| / 0.2 (the tube's radius)."""
    v, u = placed.mesh.vertices, np.round(placed.uvw[:, 0], 6)
    errors = []
    for value in np.unique(u):
        ring = v[u == value]
        centre = ring.mean(axis=0)
        if len(ring) >= 8 and x_range[0] <= centre[0] <= x_range[1]:
            errors.append(np.abs(np.linalg.norm(ring - centre, axis=1) - 0.2).max() / 0.2)
    return np.array(errors)


@pytest.mark.parametrize("elevation", [35, 45, 60])
def test_tube_bridges_a_gap_seen_at_an_angle_and_rests_on_the_blocks(tmp_path, elevation):
    """Issue 10's third case: a tube (radius 0.2) across a 1.5-wide gap between two 1.5-high
    blocks, stiffness 50, the camera 35 to 60 degrees up. Its belly stays at the blocks' height,
    its skin rests on the blocks (median gap under 2% of h), and over the gap it keeps its round
    cross-section (error under 3% on every ring)."""
    result = _compile(_angled(BLOCKS, elevation, "springs { stiffness 50 }"), tmp_path)
    placed = result.placed[0]
    report = placed.report
    assert report["springs"]["converged"], report["springs"]["failed"]
    v, uvw = placed.mesh.vertices, placed.uvw
    belly = v[(np.abs(v[:, 0]) < 0.3) & (uvw[:, 2] < 0.05), 1].min()
    assert belly >= 0.95 * 1.5
    assert report["contact"]["skin"]["rest_median"] <= 0.02 * report["height"]
    rings = _ring_errors(placed, (-0.6, 0.6))
    assert rings.size >= 5 and rings.max() <= 0.03, rings
    # and on the blocks too, the whole length (the strip's width was up to 13% off at one edge
    # while the contact surface's parameters across were the rows' mean)
    section = report["cross_section"]
    assert section["mean"] <= 0.03 and section["max"] <= 0.10, section
    # nothing of it floats above the blocks: its highest point is the tube's diameter over them
    assert v[:, 1].max() <= 1.5 + report["height"] * 1.05


def test_an_end_past_a_table_edge_sticks_out_when_stiff_and_goes_down_when_soft(tmp_path):
    """Past the table's edge (x = 0.8, top y = 1) a stiff tube sticks out nearly straight, a
    softer one droops lower, and no end rises above the table top (no ski jump)."""
    tips = {}
    for k in (8, 20):
        result = _compile(_angled(TABLE, 35, f"springs {{ stiffness {k} }}"), tmp_path / str(k))
        placed = result.placed[0]
        assert placed.report["springs"]["converged"], placed.report["springs"]["failed"]
        v, uvw = placed.mesh.vertices, placed.uvw
        past = (v[:, 0] > 1.2) & (uvw[:, 2] < 0.05)
        tips[k] = float(v[past, 1].mean())
        assert v[past, 1].max() <= 1.0 + 0.02 * placed.report["height"]
    assert tips[20] >= 1.0 - 0.05 and tips[8] < tips[20] - 0.02, tips


def _ray_plane_terrain(K: int = 121, box: tuple[float, float] = (-0.15, 0.15)):
    """A floor 2 below an eye at the origin, looking along +z, and a box 0.5 high in front of it
    (seen over `box` of the image line y = -0.5): the masses start where the rays through that
    image line meet the terrain and move along them toward the eye (one plane of rays)."""
    x = np.linspace(-1.0, 1.0, K)
    d = np.stack([x, np.full(K, -0.5), np.ones(K)], axis=1)
    depth = np.where((x > box[0]) & (x < box[1]), 3.0, 4.0)  # the box's top at y = -1.5, floor -2
    c = d * depth[:, None]
    V = -d / np.linalg.norm(d, axis=1, keepdims=True)
    return x, c, V


def _potential(beam: Beam, s: np.ndarray) -> float:
    """The weight's potential of the beam at s with its own segment lengths as loads."""
    p = beam.points(s)
    length = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return 0.5 * float(length @ (p[:-1, 1] + p[1:, 1]))


def test_a_rigid_beam_rests_as_the_lowest_of_all_straight_lines_over_the_terrain():
    """rigid() takes the hull's edges only (the potential is concave in the line): against every
    line through two terrain points that stays out of the terrain (brute force over all pairs,
    straight in 3D: 1 / depth affine in the image), its potential is the least, and its masses
    lie on one straight line."""
    x, c, V = _ray_plane_terrain()
    h = 0.1
    beam = Beam(c, V, *coefficients(1000, 0, h), h)
    eye, view = np.zeros(3), np.array([0.0, 0.0, 1.0])
    lo, hi = np.zeros(len(x)), np.full(len(x), np.inf)
    plank = rigid(beam, x, eye, view, lo, hi)
    assert plank is not None and (plank >= -1e-9).all()
    key = 1.0 / c[:, 2]
    best = np.inf
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            line = key[i] + (key[j] - key[i]) / (x[j] - x[i]) * (x - x[i])
            if (line >= key - 1e-12).all() and (line > 0).all():
                s = (1.0 / line - c[:, 2]) / V[:, 2]
                best = min(best, _potential(beam, s))
    assert _potential(beam, plank) <= best + 1e-9 * abs(best)
    p = beam.points(plank)
    chord = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    off = (p - p[0]) - np.outer((p - p[0]) @ chord, chord)
    assert np.abs(off).max() < 1e-9  # straight
    # it rests on the box's edge and the floor at one end: a plank, not balanced in the air
    assert np.isclose(plank, 0.0, atol=1e-9).sum() >= 2


def test_a_stiff_beam_started_from_the_taut_string_comes_to_the_plank():
    """settle()'s continuation (a beam as stiff as its own length first, then stiffer): from the
    taut string, whose kinks a stiff beam must straighten first, stiffness 1000 comes to rest
    where the rigid plank lies, within 1e-3 of the potential: tipped off the box (set off the
    middle: over the middle it would balance, an equilibrium no descent leaves) onto the floor."""
    x, c, V = _ray_plane_terrain(box=(-0.45, -0.15))
    h = 0.1
    eye, view = np.zeros(3), np.array([0.0, 0.0, 1.0])
    length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
    beam = Beam(c, V, *coefficients(1000, 0, h, length), h)
    lo, hi, free = np.zeros(len(x)), np.full(len(x), np.inf), np.ones(len(x), dtype=bool)
    start = taut(beam, x, eye, view, free)
    s, _, _, solved = settle(beam, lo, hi, free, 3000, h, start)
    plank = rigid(beam, x, eye, view, lo, hi)
    assert solved
    assert abs(_potential(beam, s) - _potential(beam, plank)) <= 1e-3 * abs(_potential(beam, plank))


def test_a_stiff_tube_across_a_ball_rests_on_it_straight(tmp_path):
    """A tube across a ball (radius 1.5) seen from 35 degrees, stiffness 1000: it relaxes (it
    stopped 0.87 above the ball before, its solve lost to rounding, and fell back), its belly line
    is straight (within 2% of h of its axis), and it rests on the ball (its bottom's least distance
    to the sphere within 2% of h, never inside)."""
    result = _compile(_angled("solid ball { sphere { center <0, 0, 0> radius 1.5 } }\n", 35,
                              "springs { stiffness 1000 }"), tmp_path)
    placed = result.placed[0]
    report, h = placed.report, placed.report["height"]
    assert report["springs"]["converged"], report["springs"]["failed"]
    assert not any("springs" in w["message"] for w in report["warnings"]), report["warnings"]
    v, uvw = placed.mesh.vertices, placed.uvw
    gap = np.linalg.norm(v[uvw[:, 2] < 1e-9], axis=1) - 1.5
    assert -0.01 * h <= gap.min() <= 0.02 * h
    line = v[(np.abs(uvw[:, 1] - 0.5) < 0.02) & (uvw[:, 2] < 1e-9)]
    centred = line - line.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    assert np.linalg.norm(centred - np.outer(centred @ axis, axis), axis=1).max() < 0.02 * h


def test_a_stiff_tube_sketched_past_the_stairs_silhouette_leans_on_them_as_a_plank(tmp_path):
    """The sweep's stairs seen from 35 degrees: the sketch runs over the lower steps, where the
    rays land on the floor behind the staircase, and across the top step. Stiff (20 and 1000:
    the same rest state), the tube is a straight plank from the floor behind up over the top
    step's nose: its belly line straight to 2% of h, one end on the floor, never inside the
    stairs and within half a mass spacing (5% of h) of the nose; its parts in the air, lifted by
    the springs, are no "floats" warning (it hung level in the air over the top step before, with
    that warning, or fell back)."""
    stairs = "solid stairs { stairs { steps 4 width 2 depth 0.8 rise 0.3 } translate <-1.6, 0, -1> }\n"
    ends = []
    for k in (20, 1000):
        placed = _compile(_angled(stairs, 35, f"springs {{ stiffness {k} }}"), tmp_path / str(k)).placed[0]
        report, h = placed.report, placed.report["height"]
        assert report["springs"]["converged"], report["springs"]["failed"]
        assert not report["warnings"], report["warnings"]
        v, uvw = placed.mesh.vertices, placed.uvw
        line = v[(np.abs(uvw[:, 1] - 0.5) < 0.02) & (uvw[:, 2] < 1e-9)]
        centred = line - line.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        assert np.linalg.norm(centred - np.outer(centred @ axis, axis), axis=1).max() < 0.02 * h
        x, y, z = line.T
        on = (x > -1.6) & (x < 1.6) & (z > -1) & (z < 1)  # over the staircase: its treads' height
        gap = y - np.where(on, 0.3 * np.ceil((x + 1.6) / 0.8 - 1e-9), 0.0)
        assert gap.min() >= -0.01 * h and abs(y.min()) <= 0.02 * h  # on the floor at one end
        assert on.any() and gap[on].min() <= 0.05 * h  # and leaning on the top step's nose
        ends.append(line[np.argmax(x)])
    np.testing.assert_allclose(ends[0], ends[1], atol=0.02 * h)


def test_bridged_names_the_stretches_the_springs_lifted():
    from scenec.place.springs import Relaxed

    new_u = np.linspace(0.0, 1.0, 11)
    # lifted is a fraction of 0.1 h: 0.2 and up is 2% of h, the skin checks' rest limit
    lifted = np.array([0, 0, 1, 1, 0.1, 0, 0.6, 1, 0, 0.19, 0.2], dtype=float)
    relaxed = Relaxed(np.zeros((2, 2, 3)), None, None, new_u, new_u, {}, [], None, lifted)
    np.testing.assert_allclose(relaxed.bridged(), [[0.2, 0.3], [0.6, 0.7], [1.0, 1.0]])
    assert Relaxed(np.zeros((2, 2, 3)), None, None, new_u, new_u, {}, []).bridged().shape == (0, 2)


STAIRS_UP = (
    "image { width 160 height 120 }\n"
    "camera { location <-3.6, 3.6, -4.2>  look_at <1.0, 0.5, 0.4>  angle 55 }\n"
    "light { location <-10, 14, -8> }\nsolid floor { plane { size 80 } }\n"
    "solid stairs { stairs { steps 4  width 3.6  depth 0.5  rise 0.3 } }\n"
    f"model tube {{ mesh \"{TUBE}\" scale 0.5 }}\n"
    "path up { fractions <0.274, 0.786> <0.464, 0.604> <0.515, 0.520> <0.564, 0.442> <0.610, 0.367> }\n")


def _belly_curvature(placed) -> float:
    """The largest curvature of the tube's bottom line (v = 1/2, w = 0) along u: turn of the unit
    tangent per length between its vertices."""
    v, uvw = placed.mesh.vertices, placed.uvw
    line = (np.abs(uvw[:, 1] - 0.5) < 0.02) & (uvw[:, 2] < 0.02)
    points = v[line][np.argsort(uvw[line, 0])]
    d = np.diff(points, axis=0)
    length = np.linalg.norm(d, axis=1)
    t, length = d[length > 1e-6] / length[length > 1e-6, None], length[length > 1e-6]
    return float((np.linalg.norm(np.diff(t, axis=0), axis=1) / (0.5 * (length[1:] + length[:-1]))).max())


def test_no_dents_at_step_noses_with_bending(tmp_path):
    """Issue 10's fourth case: the tube (radius 0.1 here) up the stairs. Unrelaxed, its belly
    bends sharply round every nose (curvature over 40 per unit); with bending 2 its curvature
    stays under 1 / (bending h), soft or stiff."""
    unrelaxed = _compile(STAIRS_UP + "place tube along up { span 0 1 }\n", tmp_path / "none")
    assert _belly_curvature(unrelaxed.placed[0]) > 40
    for k in (5, 50):
        keys = f"springs {{ stiffness {k} bending 2 }}"
        result = _compile(STAIRS_UP + f"place tube along up {{ span 0 1  {keys} }}\n", tmp_path / str(k))
        placed = result.placed[0]
        assert placed.report["springs"]["converged"], placed.report["springs"]["failed"]
        assert _belly_curvature(placed) < 1.0 / (2 * placed.report["height"])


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
    # the check lets a beam lift a little behind a support it is bent over, not fly off
    from scenec.place.springs_check import check

    for rise, ok in ((0.1 * h, True), (0.5 * h, False)):
        centre = _profile(x, np.where(rest, 1.0, 1.0 + rise * (1 - x**2)))
        gap = np.where(rest, 0.0, np.inf)
        held, failed, _ = check(centre, gap, np.where(rest, 0.0, 1.0), np.zeros(x.size), 100.0,
                                True, h, 0.0)
        assert ("hangs between its supports" in held) is ok, (rise, failed)


def test_row_check_holds_a_sag_to_what_the_stiffness_allows():
    """Over a span L = 2 (supports at x = -1 and 1, h = 0.1) the check allows eight times the
    simply supported beam's L^4 / (9.6 k^4 h^3) plus 2% of h: stiffness 20 allows 128 / 1536 +
    0.002 = 0.08533, so a sag of 0.06 holds and one of 0.12 exceeds it by 0.03467; stiffness 0
    checks none, nor a beam with held masses."""
    h, k = 0.1, 20.0
    x = np.linspace(-2.0, 2.0, 401)
    rest = np.abs(x) >= 1.0
    allowed = 8 * 2.0**4 / (9.6 * k**4 * h**3) + 0.02 * h
    assert allowed == pytest.approx(0.085333, rel=1e-4)
    for depth, excess in ((0.06, 0.0), (0.12, 0.12 - allowed)):
        y = np.where(rest, 1.0, 1.0 - depth * (1 - x**2))
        _, _, sag = _row_violation(_profile(x, y), rest, h, k)
        assert max(sag, 0.0) == pytest.approx(excess, abs=1e-9)
    deep = np.where(rest, 1.0, 0.0)
    assert _row_violation(_profile(x, deep), rest, h, 0.0)[2] == 0.0
    held = np.ones_like(rest)
    held[200] = False
    assert _row_violation(_profile(x, deep), rest, h, k, held)[2] == 0.0


def test_interior_minimum_agrees_with_slsqp():
    """The interior-point solver (the clearance stage's) against scipy's SLSQP on a beam over
    samples of random terrain."""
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


@pytest.mark.parametrize("band", [5, 120])
def test_factor_solves_like_numpy_for_narrow_and_wide_bands(band):
    """The solvers' factor (banded Cholesky below springs_solve._BAND, SuperLU above it) against
    numpy's dense solve on a random symmetric positive definite banded matrix; a singular one
    raises LinAlgError either way."""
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


def _row(profile_a: np.ndarray, profile_n: np.ndarray) -> np.ndarray:
    """One row (1, J, 3) across z at x = 0: offsets a across (z) and n up (y)."""
    return np.stack([np.zeros_like(profile_a), profile_n, profile_a], axis=1)[None]


def test_a_stiff_row_rests_across_as_a_straight_level_plank_of_its_own_width():
    from scenec.place.springs_rows import rest_across as _rest_across

    # a row lying on a table top, its last third bent down over the front edge at 45 degrees
    a = np.array([-0.2, -0.1333, -0.0667, 0.0, 0.0667, 0.1, 0.1 + 0.0667 / np.sqrt(2)])
    n = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.0667 / np.sqrt(2)])
    row = _row(a, n)
    width = np.linalg.norm(np.diff(row[0], axis=0), axis=1).sum()
    args = (row[:, 3], np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]), np.array([[0, 1.0, 0]]), 0.4)
    soft = _rest_across(row, *args, False)
    np.testing.assert_array_equal(soft, row)  # bent by more than 2% of h: a soft row keeps it
    plank = _rest_across(row, *args, True)[0]
    np.testing.assert_allclose(plank[:, 1], 0.0, atol=1e-12)  # level, on the top
    np.testing.assert_allclose(plank[:, 0], 0.0, atol=1e-12)  # square to the centre line
    assert np.linalg.norm(plank[-1] - plank[0]) == pytest.approx(width, rel=1e-9)


def test_a_stiff_row_over_a_ball_is_its_tangent_and_one_in_a_dip_keeps_its_shape():
    from scenec.place.springs_rows import rest_across as _rest_across

    a = np.linspace(-0.2, 0.2, 7)
    args = (np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]), np.array([[0, 1.0, 0]]), 0.4)
    ball = _row(a, np.sqrt(1.5**2 - a**2) - 1.5)  # across the top of a ball of radius 1.5
    plank = _rest_across(ball, *args, True)[0]
    np.testing.assert_allclose(plank[:, 1], 0.0, atol=1e-12)  # the tangent at the top
    assert (plank[:, 1] >= ball[0, :, 1]).all()  # above the ball everywhere
    dip = _row(a, 1.5 - np.sqrt(1.5**2 - a**2))  # across a trough: a plank would float the centre
    np.testing.assert_array_equal(_rest_across(dip, *args, True), dip)


def test_a_stiff_row_on_the_floor_under_a_strip_rising_off_it_stays_level():
    """A tube's end on the floor, the strip rising from it at 17 degrees and turning toward the
    camera: the row on the floor runs across the route (x), not square to the rising tangent,
    and the plank square to the tangent in the floor's plane is level (y = 0). Met along the
    tangent instead of the route, the floor row's points seemed to stand above a level plank,
    which was tilted to the tangent's rise and cut the floor at one edge (a sheared end ring,
    14.7% on the ball at 35 degrees with stiffness 5 and bending 2)."""
    from scenec.place.springs_rows import rest_across

    across = np.linspace(-0.2, 0.2, 7)
    row = np.stack([np.zeros(7), np.zeros(7), across], axis=1)[None]  # on the floor, along z
    tangent = np.array([[1.0, 0.3, 0.3]]) / np.linalg.norm([1.0, 0.3, 0.3])
    route = np.array([[1.0, 0.0, 0.0]])
    plank = rest_across(row, row[:, 3], tangent, np.array([[0, 0, 1.0]]), np.array([[0, 1.0, 0]]),
                        0.4, True, route)[0]
    np.testing.assert_allclose(plank[:, 1], 0.0, atol=1e-12)  # level: on the floor, not into it
    np.testing.assert_allclose(plank @ tangent[0], 0.0, atol=1e-12)  # square to the tangent
    assert np.linalg.norm(plank[-1] - plank[0]) == pytest.approx(0.4, rel=1e-9)  # its width


def test_a_stiff_strip_does_not_twist_between_where_it_rests():
    """_twist on rows along x (width 0.4 across z): the first half rest as planks sloping 20
    degrees across (a ball's front slope), the last of them leaning 40 (a row at an edge); the
    rest are in the air, level. After it every row slopes 20 degrees, the edge row too (the
    median of the resting planks within the strip's width, carried on past the last), keeps its
    width and centre, and runs the way it did."""
    from scenec.place.springs_rows import twist as _twist

    K, J = 40, 7
    x = np.linspace(0.0, 4.0, K)
    centre = np.stack([x, np.zeros(K), np.zeros(K)], axis=1)
    tangent = np.tile([1.0, 0.0, 0.0], (K, 1))
    slope = np.where(np.arange(K) < K // 2, 20.0, 0.0)
    slope[K // 2 - 1] = 40.0
    s = np.linspace(-0.2, 0.2, J)

    def rows(degrees):
        a = np.radians(degrees)[:, None]
        return np.stack([np.broadcast_to(x[:, None], (K, J)), s * np.sin(a), s * np.cos(a)], axis=2)

    laid = straight = rows(slope)
    resting = np.arange(K) < K // 2
    new_laid, new_straight = _twist(laid, np.ones(K, dtype=bool), straight, centre, tangent,
                                    np.linalg.norm(centre - centre[0], axis=1), resting)
    for out, where in ((new_laid, np.ones(K, dtype=bool)), (new_straight, ~resting)):
        across = out[where, -1] - out[where, 0]
        np.testing.assert_allclose(np.degrees(np.arctan2(across[:, 1], across[:, 2])), 20.0, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(across, axis=1), 0.4, rtol=1e-9)
        np.testing.assert_allclose(out[where, J // 2], centre[where], atol=1e-12)


def test_a_strip_takes_no_slope_from_planks_standing_nearly_on_edge():
    """_twist with planks resting on a steep flank (80 degrees across, a log's side seen along
    it) in the middle, level ones at the far end, and the start in the air: the steep ones set
    no slope (a plank does not rest across a 45-degree slope), so the free start is level. Taken
    as supports, they stood the start on its edge, and the clearance lifted it sideways."""
    from scenec.place.springs_rows import twist

    K, J = 40, 7
    x = np.linspace(0.0, 4.0, K)
    centre = np.stack([x, np.zeros(K), np.zeros(K)], axis=1)
    tangent = np.tile([1.0, 0.0, 0.0], (K, 1))
    slope = np.where((np.arange(K) >= 15) & (np.arange(K) < 25), 80.0, 0.0)
    s = np.linspace(-0.2, 0.2, J)
    a = np.radians(slope)[:, None]
    laid = np.stack([np.broadcast_to(x[:, None], (K, J)), s * np.sin(a), s * np.cos(a)], axis=2)
    resting = np.arange(K) >= 15  # the flank and the level end rest; the start is in the air
    new_laid, new_straight = twist(laid, np.ones(K, dtype=bool), laid, centre, tangent, x, resting)
    across = new_straight[:15, -1] - new_straight[:15, 0]
    np.testing.assert_allclose(across[:, 1], 0.0, atol=1e-12)  # level
    np.testing.assert_allclose(np.linalg.norm(across, axis=1), 0.4, rtol=1e-9)


def test_a_snake_sketched_along_a_logs_flank_stays_in_the_frame(tmp_path):
    """A scene written from scratch: a log lying across the floor, the camera 40 degrees round to
    the right, a soft snake sketched across the image. Seen from there the sketch runs along the
    log's flank for a stretch, where planks stand nearly on edge; carried to the snake's free
    start they stood it on its edge, the clearance lifted it 26 units sideways and the snake
    left the frame folded (cross-section 2404%). It must lie in the image, unfolded, round."""
    placed = _over_a_log(tmp_path, "<4.0, 2.6, -4.8>", "snake { length 3.4 radius 0.12 }",
                         "stiffness 2 bending 1")
    camera = load_scene(tmp_path / "t.place").camera
    pixels, _ = camera.project(placed.mesh.vertices)
    assert (pixels >= -1).all() and (pixels[:, 0] <= 161).all() and (pixels[:, 1] <= 121).all()


def _over_a_log(tmp_path, eye: str, model: str, springs: str):
    """A log (radius 0.35) lying across the floor along z, the model sketched across the image
    seen from eye; the placement, checked to have relaxed with no fold, its cross-section under
    the 15% warning, and no warning at all."""
    text = ("image { width 160 height 120 }\n"
            f"camera {{ location {eye} look_at <0, 0.4, 0> angle 48 }}\n"
            "light { location <-6, 10, -8> }\nsolid floor { plane { size 40 } }\n"
            "solid log { cylinder { base <0, 0.35, -1.2> cap <0, 0.35, 1.2> radius 0.35 } }\n"
            f"model m {{ {model} }}\n"
            "path p { fractions <0.15, 0.55> <0.5, 0.5> <0.85, 0.47> }\n"
            f"place m along p {{ springs {{ {springs} }} }}\n")
    placed = _compile(text, tmp_path).placed[0]
    assert placed.report["springs"]["converged"], placed.report["springs"]["failed"]
    assert placed.report["folds"]["vertices_folded"] == 0
    assert placed.report["cross_section"]["max"] <= 0.15
    assert not placed.report["warnings"], placed.report["warnings"]
    return placed


def test_off_sketch_is_the_distance_across_the_sketch_not_along_it():
    """_off_sketch on a straight sketch along x (pixels = world x, y): rows 20 pixels wide whose
    centres lie on the sketch but 30 pixels on from their own parameter's point (laid out again by
    arc length) are in the strip; centres 14 pixels off it are 3 beyond a pixel plus the half
    width."""
    from scenec.place.springs import _off_sketch

    class Flat:  # a camera whose image is the world's x, y
        @staticmethod
        def project(points):
            return points[:, :2].copy(), points[:, 2].copy()

    class Line:  # the sketch from (0, 50) to (100, 50)
        @staticmethod
        def evaluate(u):
            u = np.asarray(u, dtype=float)
            return (np.stack([100.0 * u, np.full_like(u, 50.0)], axis=1),
                    np.tile([0.0, 1.0], (len(u), 1)), np.zeros(len(u)))

    image_u = np.linspace(0.1, 0.6, 11)
    x = 100.0 * image_u + 30.0
    def rows(y):
        return np.stack([np.stack([x, np.full_like(x, y + d), np.zeros_like(x)], axis=1)
                         for d in (-10.0, 0.0, 10.0)], axis=1)
    assert _off_sketch(rows(50.0), Flat, Line, image_u) == 0.0
    assert _off_sketch(rows(64.0), Flat, Line, image_u) == pytest.approx(3.0)


def test_a_stiff_rug_over_a_log_seen_at_a_slant_relaxes(tmp_path):
    """A scene written from scratch: a stiff rug sketched across a log lying on the floor, the
    camera 30 degrees round. The relaxed rug lies over the log as a sheet; read against the
    sketch's point at each row's own parameter (the rows slide along the sketch when laid out
    again by arc length), it seemed 2.9 pixels off the strip, and the stage fell back to the
    unrelaxed surface, crumpled over the log (cross-section 286%, folds)."""
    _over_a_log(tmp_path, "<-3.2, 3.8, -5.6>", "box { corner1 <-1.7, 0, -0.35> corner2 <1.7, 0.05, 0.35> }",
                "stiffness 30")


def test_a_soft_snake_up_the_stairs_keeps_its_rows_one_way(tmp_path):
    """neighborhoods.place's middle snake (stiffness 5, neighbourhood 1): where it lifted off a
    riser, its level rows ran the other way from the resting rows they were blended with (their
    way came from the sketch's normal in the image), and the blend was a row of no width: a
    pinch, a folded volume and the skin 6.5% of h into the stairs. Now no vertex is folded and
    the skin stays out of the stairs to 1% of h (scenec.measure's ray parity on the solids)."""
    import trimesh

    from scenec.measure import penetration, terrain

    text = (Path(__file__).resolve().parents[2] / "scenes" / "neighborhoods.place").read_text()
    text = "\n".join(line for line in text.splitlines()
                     if not line.startswith("place") or "along middle" in line)
    path = tmp_path / "middle.place"
    path.write_text(text)
    scene = load_scene(path)
    placed = compile_scene(scene, tmp_path / "out", path.name).placed[0]
    assert placed.report["springs"]["converged"]
    assert placed.report["folds"]["vertices_folded"] == 0
    terrains = [terrain(s.mesh.vertices, s.mesh.faces) for s in scene.solids]
    skin = trimesh.Trimesh(placed.mesh.vertices, placed.mesh.faces, process=False)
    assert penetration(skin, terrains, placed.report["height"])["penetration"] <= 1.0
