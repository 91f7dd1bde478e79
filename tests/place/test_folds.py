"""The fold check (place/folds.py) and F2's fold limit (place/volume.py), against det J sampled
densely from scipy's NdBSpline (an independent reference)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import trimesh
from scipy.interpolate import NdBSpline

from scenec.camera import Camera
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from scenec.place import stage, volume
from scenec.place.folds import check_folds, fold_warnings, merge_ranges
from scenec.spline.trivariate import Trivariate

CAMERA = Camera(location=(0.5, 0.5, -4.0), look_at=(0.5, 0.5, 0.5), angle=40, width=160, height=120)

# Issue 9 item 3: a capsule climbing from the floor onto a jar; with `volume offset` its normals
# turn 90 degrees at the jar's foot, a concave crease far tighter than the height.
JAR = """
image {{ width 160 height 120 }}
camera {{ location <-2, 3.5, -9> look_at <0, 1.2, 0> angle 50 }}
light {{ location <-5, 9, -5> }}
solid floor {{ plane {{ size 30 }} }}
solid jar {{ jar {{ profile <0, 0> <2.1, 0> <2.55, 1.2> <2.4, 2.4> <1.6, 3.0> <1.6, 3.3>  segments 64 }} }}
model cap {{ mesh "capsule.obj" }}
path p {{ fractions <0.45, 0.95> <0.47, 0.8> <0.5, 0.6> <0.52, 0.4> }}
place cap along p {{ span 0 1  samples 48 9  height 0.6 {extra} }}
"""


def nd_det(tri: Trivariate, uvw: np.ndarray) -> np.ndarray:
    nd = NdBSpline(tri.knots, tri.lattice, tri.degrees)
    J = np.stack([nd(uvw, nu=tuple(int(a == axis) for a in range(3))) for axis in range(3)], axis=-1)
    return np.linalg.det(J)


def dense_uvw(span, n=(60, 12, 8)) -> np.ndarray:
    axes = [np.linspace(span[0], span[1], n[0]), np.linspace(0, 1, n[1]), np.linspace(0, 1, n[2])]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def folded_on_purpose() -> Trivariate:
    tri = Trivariate.identity((5, 5, 5), (1, 1, 1))
    lattice = tri.lattice.copy()
    lattice[2, 2, 2, 0] += 0.375  # past lattice[3, 2, 2]: the cells u in [0.5, 0.75] around it fold
    return Trivariate(lattice, tri.knots, tri.degrees)


def test_merge_ranges():
    low = np.array([0.5, 0.0, 0.2, 0.9, 0.25])
    high = np.array([0.6, 0.2, 0.3, 1.0, 0.35])
    starts, ends, label = merge_ranges(low, high)
    assert starts.tolist() == [0.0, 0.5, 0.9] and ends.tolist() == [0.35, 0.6, 1.0]
    assert label.tolist() == [1, 0, 0, 2, 0]
    assert [a.size for a in merge_ranges(np.zeros(0), np.zeros(0))] == [0, 0, 0]


def test_check_folds_locates_the_fold():
    tri = folded_on_purpose()
    uvw = dense_uvw((0.0, 1.0), (21, 21, 21))
    report = check_folds(tri, (0.0, 1.0), CAMERA, model_uvw=uvw)
    assert (report.cells, report.folded) == (64, 4)
    assert report.positive + report.uncertain + report.folded == report.cells
    assert len(report.regions) == 1
    region = report.regions[0]
    assert (region.u0, region.u1) == (0.5, 0.75)
    # the pixel is F at the centre of one of the folded cells, through the camera
    centres = np.array([[0.625, v, w] for v in (0.375, 0.625) for w in (0.375, 0.625)])
    expected = CAMERA.project(tri.evaluate(centres))[0]
    assert np.min(np.linalg.norm(expected - region.pixel, axis=1)) < 1e-9
    assert report.vertices == len(uvw)
    assert report.vertices_folded == int(np.count_nonzero(nd_det(tri, uvw) <= 0)) > 0
    # outside the folded u-range nothing is reported
    away = check_folds(tri, (0.0, 0.45), CAMERA)
    assert away.folded == 0 and away.regions == [] and away.vertices_folded is None
    texts = fold_warnings(report)
    assert texts[0][0].startswith("folds at u 0.50..0.75 (pixel ")
    assert "inside out" in texts[0][0] and "height" in texts[0][1]
    assert "model vertices" in texts[1][0]
    assert fold_warnings(away) == []
    as_dict = report.as_dict()
    assert as_dict["folded"] == 4 and as_dict["folded_u"] == [[0.5, 0.75]]


def test_check_folds_counts_given_det_with_the_volume_orientation():
    tri = Trivariate.identity((4, 4, 2), (2, 2, 1))
    mirrored = Trivariate(tri.lattice * np.array([1.0, -1.0, 1.0]), tri.knots, tri.degrees)
    uvw = dense_uvw((0.0, 1.0), (5, 5, 5))
    report = check_folds(mirrored, (0.0, 1.0), CAMERA, det_at_vertices=nd_det(mirrored, uvw))
    assert report.orientation == -1 and report.ok
    assert report.folded == 0 and report.positive == report.cells and report.vertices_folded == 0


@pytest.fixture
def jar_scene(tmp_path):
    capsule = trimesh.creation.capsule(height=3.0, radius=0.25, count=[12, 12])
    capsule.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    capsule.export(tmp_path / "capsule.obj")

    def load(extra: str = ""):
        path = tmp_path / "jar.place"
        text = JAR.format(extra=extra)
        path.write_text(text)
        return resolve(SceneFile(path, parse_text(text, str(path)), (path,)))
    return load


def test_offset_folds_at_the_jar_foot_unless_limited(jar_scene, monkeypatch):
    scene = jar_scene()
    with monkeypatch.context() as patch:
        patch.setattr(stage, "build_volume", functools.partial(volume.build_volume, limit=False))
        (raw,), _ = stage.run_placements(scene)
    uvw = dense_uvw(raw.span)
    assert np.any(nd_det(raw.volume, uvw) <= 0)  # the fold is real, seen from outside
    raw_report = check_folds(raw.volume, raw.span, scene.camera, model_uvw=raw.uvw)
    assert raw_report.folded > 0
    foot = raw_report.regions[0]
    assert 0.1 < foot.u0 < foot.u1 < 0.7  # at the foot, between the floor and the jar's body

    (placed,), _ = stage.run_placements(scene)
    report = check_folds(placed.volume, placed.span, scene.camera, model_uvw=placed.uvw)
    assert report.folded == 0 and report.ok
    det = nd_det(placed.volume, uvw)
    assert np.all(report.orientation * det > 0)
    # only the columns near the foot were lowered (not below half); the rest keeps the full height
    tri = placed.volume
    top = np.linalg.norm(tri.lattice[:, :, -1] - tri.lattice[:, :, 0], axis=-1)
    assert np.isclose(np.max(top), 0.6) and 0.3 - 1e-9 <= np.min(top) < 0.6
    assert np.mean(np.isclose(top, 0.6)) > 0.5


def test_build_volume_records_the_limit(jar_scene, monkeypatch):
    records = []

    def recording(*args, record=None, **kwargs):
        records.append({})
        return volume.build_volume(*args, **kwargs, record=records[-1])
    monkeypatch.setattr(stage, "build_volume", recording)
    stage.run_placements(jar_scene())
    stage.run_placements(jar_scene("volume extrude"))
    offset, extrude = records
    # the jar's foot is untangled by smoothing the normals there; the height is lowered only
    # where smoothing is not enough, and never below half of it
    assert offset["offset_smoothed"] > 0
    assert 0.3 - 1e-9 <= offset["offset_min_height"] <= 0.6
    if offset["offset_limited"]:
        u0, u1 = offset["offset_limited_u"]
        assert 0.0 < u0 < u1 < 1.0
    assert extrude == {"offset_smoothed": 0, "offset_limited": 0, "offset_min_height": 0.6,
                       "offset_limited_u": None}


def _fold_pixels(image: np.ndarray) -> np.ndarray:
    return (image[..., 0] > 0.8) & (image[..., 1] < 0.05) & (image[..., 2] < 0.05)


def test_preview_draws_folded_cells_in_red(jar_scene, monkeypatch):
    from scenec.preview import preview_image

    scene = jar_scene()
    with monkeypatch.context() as patch:
        patch.setattr(stage, "build_volume", functools.partial(volume.build_volume, limit=False))
        folded, _ = stage.run_placements(scene)
    image = preview_image(scene, folded)
    red = _fold_pixels(image)
    assert red.sum() > 20
    # around the pixel check_folds names for the fold
    region = check_folds(folded[0].volume, folded[0].span, scene.camera).regions[0]
    ys, xs = np.nonzero(red)
    assert np.min(np.hypot(xs + 0.5 - region.pixel[0], ys + 0.5 - region.pixel[1])) < 3
    assert np.all(np.abs(ys + 0.5 - region.pixel[1]) < 25)
    unfolded, _ = stage.run_placements(scene)
    assert not _fold_pixels(preview_image(scene, unfolded)).any()
