"""The quality metrics of scenec/measure.py on cases with known answers, then a fast subset of
bench/quality.py's matrix held to issue 9's targets (cells that miss them today are strict
xfails, so a fix shows up as an XPASS)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenec import measure as m

ROOT = Path(__file__).resolve().parents[2]
TUBE = ROOT / "tests" / "assets" / "tube.obj"
H, D = 0.4, 0.2  # the tube's height and half-width: radius 0.2


@pytest.fixture(scope="module")
def tube() -> tuple[np.ndarray, np.ndarray]:
    loaded = trimesh.load(TUBE, process=False)
    return np.asarray(loaded.vertices), np.asarray(loaded.faces)


@pytest.fixture(scope="module")
def floor() -> list[m.Terrain]:
    corners = np.array([[-20, 0, -20], [20, 0, -20], [20, 0, 20], [-20, 0, 20]], float)
    return [m.terrain(corners, np.array([[0, 2, 1], [0, 3, 2]]))]


def test_tube_asset_is_the_documented_tube(tube):
    vertices, faces = tube
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert 2800 <= len(faces) <= 3200
    assert np.allclose(mesh.bounds, [[0, 0, -0.2], [6, 0.4, 0.2]])
    xs, ring = m.ring_ids(vertices)
    assert len(xs) == 61 and np.allclose(np.diff(xs), 0.1)


def test_tube_resting_on_a_plane_is_perfect(tube, floor):
    vertices, faces = tube
    r = m.measure(vertices, faces, vertices + [1.0, 0.0, 0.5], faces, floor, H, D, tube=True)
    assert r["rest_median"] == pytest.approx(0, abs=1e-6) and r["rest_p95"] == pytest.approx(0, abs=1e-6)
    assert r["rest_points"] == 61 and r["unsupported"] == 0
    assert r["penetration"] < 1e-6 and r["area_inside"] == 0
    assert r["radius_mean"] < 1e-6 and r["radius_max"] < 1e-6 and abs(r["length"]) < 1e-9
    assert r["stretch_p5"] == pytest.approx(1) and r["stretch_p95"] == pytest.approx(1)
    assert r["piercing"] == 0 and r["piercing_model"] == 0


def test_lifted_tube_rests_at_its_lift(tube, floor):
    vertices, faces = tube
    r = m.rest(vertices, trimesh.Trimesh(vertices + [0, 0.04, 0], faces, process=False), floor, H)
    assert r["rest_median"] == pytest.approx(10.0) and r["rest_p95"] == pytest.approx(10.0)


def test_tube_past_an_edge_is_unsupported(tube):
    """A table of x < 3 under the tube: the part over the floor 2 h below is left out."""
    vertices, faces = tube
    table = trimesh.creation.box(bounds=[[-5, -1, -2], [3, 0, 2]])
    terrains = [m.terrain(table.vertices, table.faces)]
    r = m.rest(vertices, trimesh.Trimesh(vertices, faces, process=False), terrains, H)
    # rings at x <= 3 of x = 0, 0.1, ... 6 are supported; those within h of the edge are not on
    # flat support (the rest targets are for flat supports) and are counted apart
    assert r["rest_points"] + r["not_flat"] == 31 and r["unsupported"] == 30
    assert 3 <= r["not_flat"] <= 5


def test_flat_support_is_the_plane_h_around():
    table = trimesh.creation.box(bounds=[[-5, -1, -2], [3, 0, 2]])
    terrains = [m.terrain(table.vertices, table.faces)]
    points = np.array([[1.0, 0.01, 0.0], [2.8, 0.01, 0.0], [0.0, 0.01, 1.9], [2.0, 0.01, 0.0]])
    assert m.flat_support(terrains, points, H).tolist() == [True, False, False, True]


@pytest.mark.parametrize("solid", ["plane", "box"])
def test_sunk_tube_penetrates_by_its_sinking(tube, floor, solid):
    vertices, faces = tube
    terrains = floor if solid == "plane" else [
        m.terrain(*(lambda b: (b.vertices, b.faces))(trimesh.creation.box(bounds=[[-5, -1, -2], [9, 0, 2]])))]
    sunk = trimesh.Trimesh(vertices + [1.0, -0.05, 0.0], faces, process=False)
    r = m.penetration(sunk, terrains, H, samples=40000)
    assert r["penetration"] == pytest.approx(0.05 / H * 100, rel=1e-6)
    # the reference: trimesh's own cut of the mesh at the terrain's top, y = 0
    cut_v, cut_f = trimesh.intersections.slice_faces_plane(sunk.vertices, sunk.faces,
                                                           [0, -1, 0], [0, 0, 0])[:2]
    below = trimesh.Trimesh(cut_v, cut_f, process=False).area
    assert r["area_inside"] / 100 == pytest.approx(below / sunk.area, abs=0.006)


def test_ring_radius_and_length_errors(tube):
    vertices, faces = tube
    axis = np.array([0.0, 0.2, 0.0])
    fat = (vertices - axis) * [1.0, 1.1, 1.1] + axis
    r = m.tube_shape(vertices, fat, D, H)
    assert r["radius_mean"] == pytest.approx(10.0) and r["radius_max"] == pytest.approx(10.0)
    assert r["length"] == pytest.approx(0.0, abs=1e-9)
    # an ellipse 2d x h that the placement asked for is no error; stretching along x is length
    flat = (vertices - axis) * [1.05, 0.5, 1.0] + axis
    r = m.tube_shape(vertices, flat, D, 0.5 * H)
    assert r["radius_max"] < 1e-6 and r["length"] == pytest.approx(5.0)
    assert m.axis_length(vertices, flat) == pytest.approx(5.0)


def test_bent_tube_keeps_its_radius(tube):
    """Wrapped round a circle of radius 3 (a closed form bend): radii perpendicular to the
    bent axis stay 0.2; the axis is the arc, as long as the model's."""
    vertices, _ = tube
    angle = vertices[:, 0] / 3.0
    rho = 3.0 + (vertices[:, 1] - 0.2)
    bent = np.c_[rho * np.sin(angle), 3.0 - rho * np.cos(angle), vertices[:, 2]]
    r = m.tube_shape(vertices, bent, D, H)
    assert r["radius_mean"] < 0.1 and r["radius_max"] < 0.5  # chords of 0.1 arcs: a tiny bias
    assert abs(r["length"]) < 0.1


def test_piercing_edges_of_two_crossing_triangles():
    """Triangle B's vertical edge p-q passes through A's interior, and A's hypotenuse passes
    through B; no other edge crosses a non-incident triangle."""
    vertices = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],
                         [0.5, 0.5, -1], [0.5, 0.5, 1], [0.5, 3, 0]], float)
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    found = {tuple(sorted(e)) for e in m.piercing_edges(vertices, faces).tolist()}
    assert found == {(3, 4), (1, 2)}
    apart = vertices + np.r_[np.zeros((3, 3)), np.tile([5.0, 0, 0], (3, 1))]
    assert len(m.piercing_edges(apart, faces)) == 0


def test_piercing_edges_of_a_tube_pushed_through_itself(tube):
    vertices, faces = tube
    assert len(m.piercing_edges(vertices, faces)) == 0
    # fold the far half back over the near half, shifted so that its rings cut the near ones
    folded = vertices.copy()
    far = folded[:, 0] > 3.0
    folded[far, 0] = 6.0 - folded[far, 0]
    folded[far, 2] += 0.2
    assert len(m.piercing_edges(folded, faces)) > 0


def _bezier_ffd(x_coefficients) -> dict:
    """A one-cell cubic x linear x linear FFD: x(u) with the given 4 Bezier coefficients, y = v,
    z = w (an identity when the coefficients are 0, 1/3, 2/3, 1)."""
    lattice = np.zeros((4, 2, 2, 3))
    lattice[..., 0] = np.asarray(x_coefficients, float)[:, None, None]
    lattice[:, 1, :, 1] = 1.0
    lattice[:, :, 1, 2] = 1.0
    u = np.linspace(0.0, 1.0, 1001)
    uvw = np.c_[u, np.full_like(u, 0.5), np.full_like(u, 0.5)]
    return {"lattice": lattice, "knots_u": np.r_[np.zeros(4), np.ones(4)],
            "knots_v": np.array([0.0, 0, 1, 1]), "knots_w": np.array([0.0, 0, 1, 1]),
            "degrees": np.array([3, 1, 1]), "uvw": uvw}


def test_folds_of_a_lattice_with_a_known_fold():
    """x(u) with Bezier coefficients 0, 1, -0.5, 1 has x' = 3 (5.5u^2 - 5u + 1) < 0 exactly on
    u in ((5 - sqrt 3)/11, (5 + sqrt 3)/11): that many of the 1001 uniform vertices fold."""
    ffd = _bezier_ffd([0.0, 1.0, -0.5, 1.0])
    lo, hi = (5 - math.sqrt(3)) / 11, (5 + math.sqrt(3)) / 11
    u = ffd["uvw"][:, 0]
    expected = int(((u >= lo) & (u <= hi)).sum())
    r = m.folds(ffd)
    assert r["folded_vertices"] == expected and r["folded_cells"] == r["cells"] == 1
    det = m.det_jacobian(ffd, ffd["uvw"])
    assert np.allclose(det, 3 * (5.5 * u**2 - 5 * u + 1))
    straight = m.folds(_bezier_ffd([0.0, 1 / 3, 2 / 3, 1.0]))
    assert straight["folded_vertices"] == 0 and straight["folded_cells"] == 0


def test_fold_orientation_follows_the_model_map():
    """The box map (x, y, z) -> (x, 1 - z, y) has det +1, so an identity F must have det J > 0
    to keep the model unmirrored: no fold; F mirrored in v folds every vertex."""
    ffd = _bezier_ffd([0.0, 1 / 3, 2 / 3, 1.0])
    model = np.random.default_rng(1).random((500, 3))
    ffd["uvw"] = np.c_[model[:, 0], 1.0 - model[:, 2], model[:, 1]]
    assert m.orientation(model, ffd["uvw"]) == 1.0
    assert m.folds(ffd, model)["folded_vertices"] == 0
    ffd["lattice"][..., 1] = 1.0 - ffd["lattice"][..., 1]
    assert m.folds(ffd, model)["folded_vertices"] == 500 and m.folds(ffd, model)["folded_cells"] == 1


# ---- a fast subset of the matrix ------------------------------------------------------------


def _bench():
    spec = importlib.util.spec_from_file_location("bench_quality", ROOT / "bench" / "quality.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    return module


def _xfail(name: str, reason: str):
    return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=f"issue 9: {reason}"))


# Cells that meet every target, and strict xfails for cells that do not (yet), with the figures
# bench/quality.py printed for them (% of h unless said): an XPASS says a fix landed.
SUBSET: list = [
    "stairs_a/e60/tube/offset",
    "stairs_a/e35/car/offset",
    "bump/e35/tube/offset",  # the bump's far side is hidden from this camera
    "heightfield/e35/car/offset",
    _xfail("stairs_a/side/tube/offset", "ring radius error max 16 at the step noses seen edge-on"),
    _xfail("stairs_a/side/tube/extrude", "F1 leans the tube toward the camera: penetration 10, ring "
           "radius error mean 23 / max 99, 319 folded vertices"),
    _xfail("bump/e35/car/offset", "axis 9% shorter: the length is kept at the car's centroid height "
           "while its slice centroids sink over the bump"),
    _xfail("jar/e35/tube/offset", "ring radius error max 22 where the route turns up the jar's shoulder"),
    _xfail("rug_edge/e35/snake/offset", "ring radius error mean 7 / max 23 along the rug's edge"),
    _xfail("heightfield/e35/tube/extrude", "F1 shear: ring radius error mean 25 / max 58"),
]


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    module = _bench()
    module.warm_up(tmp_path_factory.mktemp("warm"))
    return module


@pytest.mark.parametrize("name", SUBSET)
def test_matrix_cell_meets_the_targets(bench, name, tmp_path):
    cell = next(c for c in bench.cells() if c.name == name)
    r = bench.run_cell(cell, tmp_path)
    missed = {k: round(r[k], 3) for k, ok in bench.marks(r).items() if ok is False and k != "seconds"}
    assert not missed, f"{name} misses {missed}"


@pytest.mark.parametrize("name", [p.values[0] for p in SUBSET if not isinstance(p, str)])
def test_a_cell_that_misses_a_target_says_so(bench, name, tmp_path):
    """Issue 9: where a placement cannot meet the targets it must print a located warning
    (and list it in report.json), never stay silent."""
    cell = next(c for c in bench.cells() if c.name == name)
    r = bench.run_cell(cell, tmp_path)
    assert bench.verdict(r) != "SILENT", f"{name} misses a target and printed no warning"
