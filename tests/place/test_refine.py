"""scenec.place.refine: certified refinement (§4.2) against dense sampling of F, never compose.

Deformed edges F(e(t)) are sampled with scipy's NdBSpline on the volume's lattice and knots, and
faces with Trivariate.evaluate, so the certificates are checked by something independent of the
Bezier construction they rest on. An edge's deviation is its distance from the emitted straight
segment (not the segment's line: a folded volume can carry the curve on past an end).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.compile import compile_scene
from scenec.geometry.mesh import Mesh
from scenec.geometry.ops import weld
from scenec.geometry.shapes import SHAPES
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from scenec.place.deform import model_to_uvw
from scenec.place.refine import RefineOptions, edge_bounds, face_bounds, refine, refine_mesh
from scenec.spline.compose import chord_deviation, compose_line
from scenec.spline.trivariate import Trivariate

REFINE_FIELDS = {"method", "tolerance", "triangles_in", "triangles_out", "edges_split", "rounds",
                 "certified_max_bound", "edges_over_tolerance", "seconds"}


def shape(name: str, **params) -> Mesh:
    spec = SHAPES[name]
    values = {k: p.default for k, p in spec.params.items()}
    values.update(params)
    return spec.build(values)


MODELS = {
    "car": lambda: shape("car"),
    "snake": lambda: shape("snake", rings=10, segments=6),
    "box": lambda: shape("box", corner1=(0, 0, 0), corner2=(4, 1, 1)),
}


def bending_volume(seed: int = 0) -> Trivariate:
    """A cubic FFD over [0, 4] x [0, 1] x [0, 1] bent up and down along u, with a twist."""
    rng = np.random.default_rng(seed)
    base = Trivariate.identity((9, 4, 3), (3, 2, 2), box=[[0, 0, 0], [4, 1, 1]])
    lattice = base.lattice.copy()
    x = lattice[..., 0]
    lattice[..., 1] += 0.35 * np.sin(2.2 * x) + 0.15 * (lattice[..., 2] - 0.5) * x
    lattice += 0.03 * rng.normal(size=lattice.shape)
    return Trivariate(lattice, base.knots, base.degrees)


def dome_volume() -> Trivariate:
    """A dome inside the box's top and bottom triangles, off their diagonals and sides."""
    base = Trivariate.identity((9, 7, 3), (3, 3, 2), box=[[0, 0, 0], [4, 1, 1]])
    lattice = base.lattice.copy()
    lattice[2:4, 3:5, :, 2] += 0.25
    return Trivariate(lattice, base.knots, base.degrees)


def corner_bump_volume() -> Trivariate:
    """Deformation concentrated near u = 0.1 (the paper's Fig. 9): straight elsewhere."""
    base = Trivariate.identity((14, 2, 2), (3, 1, 1), box=[[0, 0, 0], [4, 1, 1]])
    lattice = base.lattice.copy()
    lattice[1:3, :, :, 1] += 0.4
    return Trivariate(lattice, base.knots, base.degrees)


def folded_volume(seed: int = 2) -> Trivariate:
    """A crumpled lattice like a bad contact surface: six columns of control points in reverse
    order along u (F folds, det J < 0), one control point 4.7 off, jitter everywhere."""
    rng = np.random.default_rng(seed)
    base = Trivariate.identity((20, 4, 2), (3, 3, 1), box=[[0, 0, 0], [4, 1.2, 1]])
    lattice = base.lattice.copy()
    lattice[6:12, :, :, 0] = lattice[6:12, :, :, 0][::-1]
    lattice[4, 1, 0] += [0.0, -0.3, -4.7]
    lattice += 0.01 * rng.normal(size=lattice.shape)
    return Trivariate(lattice, base.knots, base.degrees)


def placed(model_name: str, span=(0.0, 1.0)):
    model = MODELS[model_name]()
    uvw, _ = model_to_uvw(model, span, False)
    return model, uvw


def edges_of(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def segment_distance(points, p1, p2) -> np.ndarray:
    """Distance of points (n, s, 3) from the segments P1 P2 (n, 3) (from P1 where P1 = P2)."""
    axis = p2 - p1
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    unit = np.divide(axis, length, out=np.zeros_like(axis), where=length > 0)
    rel = points - p1[:, None]
    along = np.clip(np.einsum("nsd,nd->ns", rel, unit), 0.0, length)
    return np.linalg.norm(rel - along[..., None] * unit[:, None], axis=2)


def sampled_edge_deviation(volume, uvw, faces, samples: int = 64, vertices=None) -> np.ndarray:
    """(E,) largest distance of `samples` points of F(e(t)) (scipy NdBSpline) from the segment
    between the edge's ends: F at them, or the emitted `vertices` (n, 3) when given."""
    spline = NdBSpline(volume.knots, volume.lattice, volume.degrees)
    e = edges_of(faces)
    a, b = uvw[e[:, 0]], uvw[e[:, 1]]
    t = np.linspace(0.0, 1.0, samples)
    x = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 3)
    curve = spline(x).reshape(len(e), samples, 3)
    ends = (spline(a), spline(b)) if vertices is None else (vertices[e[:, 0]], vertices[e[:, 1]])
    return segment_distance(curve, *ends).max(axis=1)


def sampled_face_deviation(volume, corner_uvw, n: int = 8) -> np.ndarray:
    """Largest distance of F inside each triangle from its flat triangle's plane."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    bary = np.stack([i[keep], j[keep], n - i[keep] - j[keep]], axis=1) / n
    world = volume.evaluate(corner_uvw.reshape(-1, 3)).reshape(corner_uvw.shape)
    normal = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    x = np.einsum("sk,mkd->msd", bary, corner_uvw)
    inside = volume.evaluate(x.reshape(-1, 3)).reshape(x.shape)
    return np.abs(np.einsum("msd,md->ms", inside - world[:, None, 0], normal)).max(axis=1)


@pytest.mark.parametrize("model_name", sorted(MODELS))
@pytest.mark.parametrize("tolerance", [0.02, 0.005])
def test_maxerror_edges_never_leave_their_chords_by_more_than_the_tolerance(model_name, tolerance):
    volume = bending_volume()
    model, uvw = placed(model_name)
    before = sampled_edge_deviation(volume, uvw, model.faces)
    assert before.max() > 1.5 * tolerance  # the test means something
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(tolerance))
    sampled = sampled_edge_deviation(volume, out_uvw, mesh.faces)
    assert sampled.max() <= tolerance * (1 + 1e-9)
    assert report["certified_max_bound"] <= tolerance
    assert report["certified_max_bound"] >= sampled.max() - 1e-12
    assert report["edges_over_tolerance"] == 0 and report["converged"]


@pytest.mark.parametrize("volume_name", ["smooth", "crumpled"])
def test_every_output_edge_sampled_densely_keeps_to_the_tolerance(volume_name):
    """Issue 9: 64 NdBSpline samples on every emitted edge, measured from the segment between
    its emitted ends. The crumpled lattice folds, so curves run on past an end of their edge."""
    tolerance = 0.01
    volume = bending_volume() if volume_name == "smooth" else folded_volume()
    model, uvw = placed("box", (0.0, 0.8))
    assert sampled_edge_deviation(volume, uvw, model.faces).max() > 10 * tolerance
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(tolerance))
    assert report["converged"] and report["edges_over_tolerance"] == 0
    emitted = volume.evaluate(out_uvw)  # what deform emits for these uvw
    sampled = sampled_edge_deviation(volume, out_uvw, mesh.faces, 64, emitted)
    assert sampled.max() <= tolerance
    assert report["certified_max_bound"] >= sampled.max() - 1e-12


def test_edge_bounds_hold_the_curve_to_the_segment_where_it_runs_past_an_end():
    """A fold along u keeps E(t) on its chord's line but carries it past P2 and back: no
    distance from the line, all of it from the emitted edge."""
    base = Trivariate.identity((8, 2, 2), (3, 1, 1))
    lattice = base.lattice.copy()
    lattice[5:, :, :, 0] = lattice[5:, :, :, 0][::-1].copy()
    volume = Trivariate(lattice, base.knots, base.degrees)
    a = np.array([[0.3, 0.5, 0.5], [0.0, 0.2, 0.7], [0.5, 0.0, 1.0]])
    b = np.array([[1.0, 0.5, 0.5], [0.9, 0.2, 0.7], [0.95, 0.0, 1.0]])
    bound, t_split = edge_bounds(volume, a, b)
    t = np.linspace(0.0, 1.0, 2001)
    curve = volume.evaluate((a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 3))
    curve = curve.reshape(3, -1, 3)
    np.testing.assert_allclose(curve[..., 1:], curve[:, :1, 1:].repeat(t.size, axis=1), atol=1e-12)
    overshoot = segment_distance(curve, curve[:, 0], curve[:, -1]).max(axis=1)
    assert np.all(overshoot > 0.01)
    assert np.all(bound >= overshoot - 1e-12)
    assert np.all((t_split > 0.0) & (t_split < 1.0))


def test_options_from_the_settings_block_and_their_checks():
    options = RefineOptions.from_dict({"tolerance": 0.02, "method": "midpoint", "faces": True})
    assert options == RefineOptions(0.02, "midpoint", True)
    assert RefineOptions.from_dict({"tolerance": 1}).method == "maxerror"
    for bad in ({"tolerance": 0.0}, {"tolerance": 0.1, "split_margin": 0.7}):
        with pytest.raises(ValueError):
            RefineOptions(**bad)


@pytest.mark.parametrize("method", ["maxerror", "midpoint"])
def test_faces_yes_bounds_the_inside_of_faces(method):
    volume, tolerance = dome_volume(), 0.1
    model, uvw = placed("box")
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(tolerance, method, True))
    sampled = sampled_face_deviation(volume, out_uvw[mesh.faces])
    certified = face_bounds(volume, out_uvw[mesh.faces])
    assert np.all(certified >= sampled - 1e-12)
    assert report["faces"]["certified_max_bound"] == pytest.approx(certified.max())
    if method == "maxerror":
        assert sampled.max() <= tolerance * (1 + 1e-9)
        assert report["faces"]["faces_over_tolerance"] == 0
        # edges alone leave bulges: faces yes had to refine further
        edges_only, uvw_edges, _ = refine_mesh(volume, model, uvw, RefineOptions(tolerance))
        assert sampled_face_deviation(volume, uvw_edges[edges_only.faces]).max() > tolerance
        assert report["faces"]["faces_split"] > 0


@pytest.mark.parametrize("model_name", ["car", "box", "snake"])
@pytest.mark.parametrize("method", ["maxerror", "midpoint"])
@pytest.mark.parametrize("faces", [False, True])
def test_a_closed_mesh_stays_closed_and_keeps_its_surface(model_name, method, faces):
    model, uvw = placed(model_name)
    mesh, out_uvw, report = refine_mesh(bending_volume(), model, uvw,
                                        RefineOptions(0.01, method, faces))
    assert report["triangles_out"] == len(mesh.faces) > 2 * len(model.faces)
    index, _ = weld(mesh.vertices, 1e-9)  # duplicated crease vertices are one point
    welded = index[mesh.faces]
    e = np.sort(np.concatenate([welded[:, [0, 1]], welded[:, [1, 2]], welded[:, [2, 0]]]), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    assert np.all(count == 2)
    # New vertices lie on the old edges: the model-frame surface, and its volume, are unchanged.
    def volume_of(m):
        v = m.vertices[m.faces]
        return np.einsum("md,md->m", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6
    assert volume_of(mesh) == pytest.approx(volume_of(model), rel=1e-9)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-12)
    # uvw stays the affine image of the model-frame vertices
    fit, *_ = np.linalg.lstsq(np.c_[model.vertices, np.ones(len(uvw))], uvw, rcond=None)
    np.testing.assert_allclose(np.c_[mesh.vertices, np.ones(len(out_uvw))] @ fit, out_uvw,
                               atol=1e-9)


def quality(corners) -> np.ndarray:
    lengths = np.linalg.norm(corners - corners[:, [1, 2, 0]], axis=2)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    return 4 * np.sqrt(3) * area / (lengths**2).sum(axis=1)  # 1 equilateral, 0 degenerate


@pytest.mark.parametrize("method", ["maxerror", "midpoint"])
def test_repeated_splits_make_no_slivers(method):
    """Off-centre splits alone drive the worst deformed triangle below 1/400 of the input's."""
    volume = bending_volume()
    model, uvw = placed("car")
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(0.002, method))
    assert report["rounds"] >= 5
    before = quality(volume.evaluate(uvw)[model.faces]).min()
    after = quality(volume.evaluate(out_uvw)[mesh.faces]).min()
    assert after >= 0.25 * before


@pytest.mark.parametrize("method", ["maxerror", "midpoint"])
def test_an_affine_ffd_refines_nothing(method):
    volume = Trivariate.identity((6, 5, 3), (3, 3, 2), box=[[-1, 0, 2], [3, 1.5, 2.5]])
    model, uvw = placed("car")
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, RefineOptions(1e-6, method, True))
    assert report["rounds"] == report["edges_split"] == 0
    assert report["triangles_out"] == report["triangles_in"] == len(model.faces)
    np.testing.assert_array_equal(mesh.faces, model.faces)
    np.testing.assert_allclose(mesh.vertices, model.vertices, atol=1e-12)
    assert report["certified_max_bound"] < 1e-12
    assert report["faces"]["certified_max_bound"] < 1e-12


@pytest.mark.parametrize("degrees", [(3, 3, 1), (1, 2, 1), (2, 4, 5)])
def test_edge_bounds_equal_compose_line_and_chord_deviation(degrees):
    rng = np.random.default_rng(sum(degrees))
    lattice_shape = tuple(p + 1 + int(rng.integers(2, 6)) for p in degrees)
    knots = tuple(np.sort(np.concatenate([np.zeros(p + 1), rng.random(n - p - 1), np.ones(p + 1)]))
                  for n, p in zip(lattice_shape, degrees, strict=True))
    volume = Trivariate(rng.normal(size=lattice_shape + (3,)), knots, degrees)
    a, b = rng.random((2, 400, 3))
    b[:100] = np.clip(a[:100] + 0.03 * rng.normal(size=(100, 3)), 0, 1)
    b[100:103, 1:] = a[100:103, 1:]  # along u only
    b[-1] = a[-1]  # a point
    bound, t_split = edge_bounds(volume, a, b)
    expected, expected_t = chord_deviation(compose_line(volume, a, b), volume.evaluate(a),
                                           volume.evaluate(b))
    np.testing.assert_allclose(bound, expected, rtol=1e-10, atol=1e-12)
    general = np.r_[0:100, 103:399]  # off the axis-parallel edges, where control points tie
    general = general[expected[general] > 1e-9]
    np.testing.assert_allclose(t_split[general], expected_t[general], atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_face_bounds_are_never_below_the_sampled_bulge(seed):
    rng = np.random.default_rng(seed)
    volume = bending_volume(seed)
    corners = rng.random((600, 3, 3))
    corners[300:] = np.clip(corners[300:, :1] + 0.05 * rng.normal(size=(300, 3, 3)), 0, 1)
    corners[:50, :, 2] = corners[:50, :1, 2]  # flat in w, the usual case
    bound = face_bounds(volume, corners)
    sampled = sampled_face_deviation(volume, corners, n=16)
    assert np.all(bound >= sampled - 1e-12)
    assert np.median(bound[300:] / sampled[300:]) < 4  # and not uselessly loose when small


def test_midpoint_can_leave_certified_errors_above_the_tolerance_maxerror_cannot():
    volume, tolerance = corner_bump_volume(), 0.01
    model, uvw = placed("car")
    reports = {m: refine_mesh(volume, model, uvw, RefineOptions(tolerance, m))[2]
               for m in ("midpoint", "maxerror")}
    assert reports["midpoint"]["certified_max_bound"] > 2 * tolerance
    assert reports["midpoint"]["edges_over_tolerance"] > 0
    assert reports["maxerror"]["certified_max_bound"] <= tolerance
    assert reports["maxerror"]["edges_over_tolerance"] == 0


def test_the_stage_hook_reads_the_settings_block():
    model, uvw = placed("box")
    mesh, out_uvw, report = refine(bending_volume(), model, uvw,
                                   {"tolerance": 0.02, "method": "midpoint", "faces": False})
    assert report["method"] == "midpoint" and "faces" not in report
    assert REFINE_FIELDS <= set(report) and json.dumps(report)
    with pytest.raises(ValueError, match="method"):
        refine(bending_volume(), model, uvw, {"tolerance": 0.02, "method": "middle", "faces": False})


SCENE = """
image  { width 160 height 120 }
camera { location <0, 4, -8>  look_at <0, 0, 0>  angle 50 }
light  { location <-5, 9, -5> }
solid floor { plane { size 40 } }
solid hump { cylinder { base <0, -1.2, -3>  cap <0, -1.2, 3>  radius 1.5  segments 48 } }
model car { car { length 2.5  width 1  height 0.8 } }
path line { fractions <0.25, 0.55> <0.75, 0.55> }
place car along line { samples 48 9  lattice 10 4 2  refine { tolerance 0.01 } }
"""


def test_compile_scene_reports_the_refinement(tmp_path):
    path = tmp_path / "t.place"
    path.write_text(SCENE)
    scene = resolve(SceneFile(path, parse_text(SCENE, str(path)), (path,)))
    result = compile_scene(scene, tmp_path / "out", "t.place")
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    refined = report["placements"]["car_along_line"]["refine"]
    assert REFINE_FIELDS <= set(refined)
    assert refined["method"] == "maxerror" and refined["rounds"] > 0
    assert refined["certified_max_bound"] <= 0.01 and refined["edges_over_tolerance"] == 0
    assert refined["triangles_out"] > refined["triangles_in"]
    entry = report["placements"]["car_along_line"]
    assert entry["triangles_in"] == refined["triangles_in"] < entry["triangles_out"]
    placed_ = result.placed[0]
    assert len(placed_.mesh.faces) == refined["triangles_out"]
    # the emitted deformed edges keep to the tolerance too
    sampled = sampled_edge_deviation(placed_.volume, placed_.uvw, placed_.mesh.faces)
    assert sampled.max() <= 0.01 * (1 + 1e-9)


CAR_OVER_BUMP = """
image  { width 160 height 120 }
camera { location <-4, 5.5, -6>  look_at <0, 0.3, 0.5>  angle 50 }
light  { location <-8, 12, -9> }
solid floor { plane { size 60 } }
solid bump { cylinder { base <-3, 0, 0>  cap <3, 0, 0>  radius 0.9  segments 96 } }
model car { box { corner1 <0, 0, 0>  corner2 <2.6, 1.0, 1.2> } }
path over { fractions <0.4, 0.85> <0.52, 0.25> }
place car along over { span 0.25 0.75  refine { tolerance 0.005 } }
"""


def test_a_box_car_over_a_half_cylinder_bump_keeps_every_emitted_edge_to_the_tolerance(tmp_path):
    """Issue 9's reproduction: a 12-triangle box over a half-cylinder bump, the camera in front
    and to the left about 35 degrees up, so it does not see the bump's far side."""
    path = tmp_path / "car_bump.place"
    path.write_text(CAR_OVER_BUMP)
    scene = resolve(SceneFile(path, parse_text(CAR_OVER_BUMP, str(path)), (path,)))
    result = compile_scene(scene, tmp_path / "out", "car_bump.place")
    placed_ = result.placed[0]
    refined = placed_.report["refine"]
    assert refined["triangles_in"] == 12 and refined["converged"]
    assert refined["certified_max_bound"] <= 0.005
    mesh = placed_.mesh
    sampled = sampled_edge_deviation(placed_.volume, placed_.uvw, mesh.faces, 64, mesh.vertices)
    assert sampled.size > 1000 and sampled.max() <= 0.005


@pytest.mark.parametrize("seed", range(3))
def test_compiled_edge_table_is_np_uniques(seed):
    """bisect.edge_table (a compiled counting sort) against np.unique of the same edge keys
    with its inverse, on random faces over welded ids (duplicates map to one canonical id),
    a fan hub of hundreds of edges and repeated faces."""
    from scenec.place.refine.bisect import _edge_table_numpy, edge_table

    rng = np.random.default_rng(seed)
    n = 500
    canon = rng.integers(0, 300, size=n)
    faces = rng.integers(0, n, size=(4000, 3))
    faces[:600, 0] = 7  # a hub
    faces[600:700] = faces[700:800]
    ours = edge_table(faces, canon)
    for got, ref in zip(ours, _edge_table_numpy(faces, canon), strict=True):
        np.testing.assert_array_equal(got, ref)
    # the faces' edge ids and the edges' ends in int32 (half the bytes; ids < 2**31), the keys int64
    assert [a.dtype for a in ours] == [np.int32, np.int32, np.int32, np.int64]


def test_compiled_longest_sides_are_numpys():
    """bisect.longest_sides against np.argmax of the gathered np.linalg.norm lengths, ties
    (equal sides: the first) included."""
    from scenec.place.refine.bisect import longest_sides

    rng = np.random.default_rng(3)
    world = rng.normal(size=(300, 3))
    world[150:] = np.round(world[150:], 1)
    lo, hi = rng.integers(0, 300, size=(2, 2000))
    face_edge = rng.integers(0, 2000, size=(5000, 3))
    face_edge[:100, 2] = face_edge[:100, 0]  # equal sides
    length = np.linalg.norm(world[hi] - world[lo], axis=1)
    np.testing.assert_array_equal(longest_sides(world, lo, hi, face_edge),
                                  np.argmax(length[face_edge], axis=1))
