"""Procedural shapes against closed forms: volumes, areas, watertightness, frames, normals."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from scenec.geometry import ops, shapes
from scenec.geometry.shapes import REQUIRED, SHAPES

# Values for the parameters a shape requires, so that every shape builds in the tests.
SAMPLE = {"jar": {"profile": ((0.0, 0.0), (1.0, 0.0), (1.2, 0.5), (0.8, 1.2), (0.5, 1.4))}}
OPEN = {"plane", "heightfield", "teapot"}  # surfaces that do not bound a volume


def params(name: str, **overrides) -> dict:
    spec = SHAPES[name]
    values = {key: p.default for key, p in spec.params.items()}
    values.update(SAMPLE.get(name, {}))
    values.update(overrides)
    assert all(v is not REQUIRED for v in values.values()), f"give {name}'s required params"
    return values


def build(name: str, **overrides):
    return SHAPES[name].build(params(name, **overrides))


def solid(mesh) -> trimesh.Trimesh:
    """The mesh merged by position (our sharp edges duplicate vertices), for closedness checks."""
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_builds_finite_with_unit_normals(name):
    mesh = build(name)
    assert len(mesh.faces) > 0
    assert np.isfinite(mesh.vertices).all() and np.isfinite(mesh.normals).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-9)
    assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_no_degenerate_faces(name):
    mesh = build(name)
    diagonal2 = float(np.sum(np.ptp(mesh.vertices, axis=0) ** 2))
    area = 0.5 * np.linalg.norm(ops.face_cross(mesh.vertices, mesh.faces), axis=1)
    assert (area > 1e-12 * diagonal2).all()


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_vertex_normals_agree_with_faces(name):
    mesh = build(name)
    face = ops.face_normals(mesh.vertices, mesh.faces)
    vertex = mesh.normals[mesh.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", face, vertex) > 0).all()


@pytest.mark.parametrize("name", sorted(set(SHAPES) - OPEN))
def test_closed_shapes_are_watertight_and_outward(name):
    tm = solid(build(name))
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_deterministic(name):
    a, b = build(name), build(name)
    for field in ("vertices", "faces", "normals"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes()


def test_sphere_volume_and_area():
    tm = solid(build("sphere", radius=2.0, center=(1.0, 2.0, 3.0), segments=48))
    assert tm.volume == pytest.approx(4 / 3 * math.pi * 8, rel=0.01)
    assert tm.area == pytest.approx(4 * math.pi * 4, rel=0.01)
    np.testing.assert_allclose(tm.bounds.mean(axis=0), (1.0, 2.0, 3.0), atol=1e-12)


def test_sphere_normals_are_radial():
    mesh = build("sphere", center=(0.0, 0.0, 0.0), radius=3.0)
    np.testing.assert_allclose(mesh.normals, mesh.vertices / 3.0, atol=1e-12)


def polygon_factor(segments: int) -> float:
    """Area of a regular polygon inscribed in the unit circle, over pi."""
    return segments * math.sin(2 * math.pi / segments) / (2 * math.pi)


def test_cylinder_volume_on_a_slanted_axis():
    base, cap = np.array([1.0, 0.0, -1.0]), np.array([2.0, 3.0, 1.0])
    mesh = build("cylinder", base=tuple(base), cap=tuple(cap), radius=0.5, segments=48)
    height = np.linalg.norm(cap - base)
    exact = math.pi * 0.25 * height * polygon_factor(48)
    assert solid(mesh).volume == pytest.approx(exact, rel=1e-9)
    # The side normals are perpendicular to the axis.
    axis = (cap - base) / height
    side = np.abs(mesh.normals @ axis) < 0.5
    np.testing.assert_allclose(mesh.normals[side] @ axis, 0.0, atol=1e-12)


def test_open_cylinder_is_not_closed():
    assert not solid(build("cylinder", capped=False)).is_watertight


@pytest.mark.parametrize("r0, r1", [(1.0, 0.0), (1.0, 0.4), (0.0, 0.7)])
def test_cone_volume_and_slant_normals(r0, r1):
    mesh = build("cone", base_radius=r0, cap_radius=r1, base=(0.0, 0.0, 0.0), cap=(0.0, 2.0, 0.0))
    exact = math.pi * 2.0 / 3 * (r0 * r0 + r0 * r1 + r1 * r1) * polygon_factor(48)
    assert solid(mesh).volume == pytest.approx(exact, rel=1e-9)
    side = np.abs(np.abs(mesh.normals[:, 1]) - 1) > 1e-9
    slope = (r0 - r1) / 2.0
    radial = np.hypot(mesh.normals[side, 0], mesh.normals[side, 2])
    np.testing.assert_allclose(mesh.normals[side, 1] / radial, slope, atol=1e-12)


def test_torus_volume():
    R, r = 1.0, 0.25
    tm = solid(build("torus", major=R, minor=r, segments=96, sides=48))
    assert tm.volume == pytest.approx(2 * math.pi**2 * R * r * r, rel=0.01)
    assert np.ptp(tm.vertices[:, 1]) == pytest.approx(2 * r)


def test_box_volume_and_faces():
    mesh = build("box", corner1=(2.0, 1.0, 0.5), corner2=(-1.0, 0.0, -0.5))
    assert len(mesh.faces) == 12
    assert solid(mesh).volume == pytest.approx(3.0, abs=1e-12)
    assert set(map(tuple, np.abs(mesh.normals).astype(int))) == {(1, 0, 0), (0, 1, 0), (0, 0, 1)}


def test_stairs_volume_and_frame():
    mesh = build("stairs", steps=6, width=3.0, depth=0.4, rise=0.3)
    assert solid(mesh).volume == pytest.approx(0.4 * 0.3 * 3.0 * 6 * 7 / 2, rel=1e-12)
    np.testing.assert_allclose(mesh.bounds, [[0, 0, -1.5], [2.4, 1.8, 1.5]], atol=1e-12)


def test_dodecahedron_volume_and_circumradius():
    mesh = build("dodecahedron", center=(0.0, 0.0, 0.0), radius=2.0)
    edge = 4 * 2.0 / (math.sqrt(3) * (1 + math.sqrt(5)))
    assert solid(mesh).volume == pytest.approx((15 + 7 * math.sqrt(5)) / 4 * edge**3, rel=1e-9)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), 2.0)
    assert len(np.unique(np.round(mesh.normals, 9), axis=0)) == 12


def test_jar_volume_by_pappus_and_profile_direction():
    profile = ((0.5, 0.0), (0.5, 1.0))  # a plain cylinder, either way round
    up = solid(build("jar", profile=profile, segments=64))
    down = solid(build("jar", profile=profile[::-1], segments=64))
    exact = math.pi * 0.25 * polygon_factor(64)
    assert up.volume == pytest.approx(exact, rel=1e-9)
    assert down.volume == pytest.approx(exact, rel=1e-9)


def test_open_jar():
    assert not solid(build("jar", closed=False)).is_watertight


@pytest.mark.parametrize("profile", [((1.0, 0.0),), ((0.0, 0.0), (0.0, 1.0)),
                                     ((1.0, 0.0), (1.0, 0.0), (1.0, 1.0)),
                                     ((1.0, 0.0), (-1.0, 1.0)),
                                     ((1.0, 0.0), (0.0, 0.5), (1.0, 1.0))])
def test_jar_rejects_bad_profiles(profile):
    with pytest.raises(ValueError):
        build("jar", profile=profile)


@pytest.mark.parametrize("bad", [dict(torus=dict(major=0.5, minor=0.5)),
                                 dict(cylinder=dict(cap=(0.0, 0.0, 0.0))),
                                 dict(cone=dict(base_radius=0.0, cap_radius=0.0)),
                                 dict(box=dict(corner2=(1.0, 0.0, 1.0))),
                                 dict(snake=dict(length=0.2))])
def test_impossible_combinations_raise(bad):
    ((name, overrides),) = bad.items()
    with pytest.raises(ValueError):
        build(name, **overrides)


def test_plane():
    mesh = build("plane", size=4.0, y=0.5, divisions=3)
    np.testing.assert_allclose(mesh.bounds, [[-2, 0.5, -2], [2, 0.5, 2]])
    assert len(mesh.faces) == 18
    assert (ops.face_normals(mesh.vertices, mesh.faces)[:, 1] > 0.999).all()
    assert solid(mesh).area == pytest.approx(16.0)


def test_heightfield_noise():
    mesh = build("heightfield", size=(8.0, 6.0), resolution=32, amplitude=2.0)
    lo, hi = mesh.bounds
    np.testing.assert_allclose([lo[0], hi[0], lo[2], hi[2]], [-4, 4, -3, 3])
    assert 0.0 <= lo[1] < hi[1] <= 2.0
    assert (mesh.normals[:, 1] > 0).all()
    other = build("heightfield", size=(8.0, 6.0), resolution=32, amplitude=2.0, seed=2)
    assert not np.array_equal(mesh.vertices, other.vertices)


def test_heightfield_from_grid_is_bilinear():
    heights = ((0.0, 1.0), (2.0, 3.0))  # h = x-ish + 2 z-ish: a plane
    mesh = build("heightfield", size=(2.0, 2.0), resolution=4, heights=heights)
    x, h, z = mesh.vertices.T
    np.testing.assert_allclose(h, (x + 1) / 2 + (z + 1), atol=1e-12)
    expected = ops.normalize(np.array([-0.5, 1.0, -1.0]))
    np.testing.assert_allclose(mesh.normals, np.tile(expected, (len(h), 1)), atol=1e-12)
    with pytest.raises(ValueError):
        build("heightfield", heights=((0.0, 1.0), (2.0,)))


@pytest.mark.parametrize("size", [1.0, 2.5])
def test_teapot_stands_on_the_floor(size):
    mesh = build("teapot", size=size, subdivisions=6)
    lo, hi = mesh.bounds
    assert lo[1] == pytest.approx(0.0, abs=1e-12)
    assert hi[1] - lo[1] == pytest.approx(size, rel=1e-12)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert tm.is_winding_consistent and tm.volume > 0  # body, lid and bottom enclose most of it
    # The spout points to +x and the lid's knob is on the y axis.
    assert hi[0] > -lo[0]
    top = mesh.vertices[np.argmax(mesh.vertices[:, 1])]
    np.testing.assert_allclose(top[[0, 2]], 0.0, atol=1e-9)
    np.testing.assert_allclose(mesh.normals[np.argmax(mesh.vertices[:, 1])], (0, 1, 0), atol=1e-6)


MODELS = sorted(name for name, spec in SHAPES.items() if spec.model)


def test_the_models():
    assert MODELS == ["ant", "car", "rug", "snake"]


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("length", [1.0, 3.0])
def test_model_frame(name, length):
    extra = {"radius": 0.05} if name == "snake" else {}
    mesh = build(name, length=length, **extra)
    lo, hi = mesh.bounds
    assert lo[0] == pytest.approx(0.0, abs=1e-12)
    assert lo[1] == pytest.approx(0.0, abs=1e-12)
    assert lo[2] + hi[2] == pytest.approx(0.0, abs=1e-12)
    assert hi[0] == pytest.approx(length, rel=0.02)


def test_models_are_fine_along_x():
    snake = build("snake", rings=96)
    assert len(np.unique(np.round(snake.vertices[:, 0], 9))) >= 90
    rug = build("rug", divisions=32)
    assert len(np.unique(np.round(rug.vertices[:, 0], 9))) == 33


def test_snake_profile():
    mesh = build("snake", length=4.0, radius=0.15, head=1.4)
    lo, hi = mesh.bounds
    assert hi[2] - lo[2] == pytest.approx(2 * 0.15 * 1.4, rel=0.02)  # the head is widest
    tail = mesh.vertices[:, 0] < 0.1
    assert np.ptp(mesh.vertices[tail, 2]) < 0.15  # tapered


def test_rug_is_a_thin_slab():
    mesh = build("rug", length=2.0, width=1.0, thickness=0.02)
    np.testing.assert_allclose(mesh.bounds, [[0, 0, -0.5], [2, 0.02, 0.5]], atol=1e-12)
    assert solid(mesh).volume == pytest.approx(0.04, rel=1e-9)


def test_car_is_coarse():
    plain = build("car", wheels=False)
    assert len(plain.faces) == 24  # two boxes of 12 triangles
    assert len(build("car", wheels=False, divisions=2).faces) == 96
    car = build("car")
    np.testing.assert_allclose(car.bounds[1] - car.bounds[0], (4.0, 1.4, 1.8), rtol=0.02)
    assert len(car.faces) < 400


def test_ant_legs_reach_the_ground():
    mesh = build("ant", length=1.0)
    low = mesh.vertices[mesh.vertices[:, 1] < 0.02]
    # Feet on both sides, well away from the body axis.
    assert (low[:, 2] > 0.3).any() and (low[:, 2] < -0.3).any()


def test_cached_cylinder_is_the_frustum_bit_for_bit():
    """An ant's legs come from a cached unit cylinder (shapes._cylinder): the same vertices,
    faces and normals as building the frustum, for axes near every direction (both of
    _world_from_axis's helper vectors), lengths and radii over decades."""
    rng = np.random.default_rng(11)
    axes = np.concatenate([rng.normal(size=(40, 3)), np.eye(3), -np.eye(3),
                           [[0.95, 0.1, 0.0], [0.85, 0.5, 0.1]]])
    for k, axis in enumerate(axes):
        base = rng.normal(size=3)
        cap = base + axis * 10.0 ** rng.uniform(-3, 2)
        radius, segments = 10.0 ** rng.uniform(-4, 1), (6, 8, 12)[k % 3]
        ours = shapes._cylinder(base, cap, radius, segments)
        theirs = shapes._frustum(base, cap, radius, radius, segments, True)
        for a, b in ((ours.vertices, theirs.vertices), (ours.faces, theirs.faces),
                     (ours.normals, theirs.normals)):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="same point"):
        shapes._cylinder((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), 0.1, 8)


def test_cross_of_two_vectors_is_numpys_bit_for_bit():
    """shapes._cross (every leg's frame) against np.cross on vectors of mixed scales and signs."""
    rng = np.random.default_rng(5)
    for _ in range(500):  # random pairs, a small loop
        a, b = rng.normal(size=(2, 3)) * 10.0 ** rng.integers(-8, 8, size=(2, 3))
        assert np.array_equal(shapes._cross(a, b), np.cross(a, b))


def test_posed_ants_share_their_body_and_antennae_unchanged():
    """ant_mesh's cached body and antennae (_ant_fixed): a pose after other poses is the pose
    built first in a fresh cache, array for array, and the shared parts are read-only."""
    p = {"length": 1.2}
    feet = shapes.ant_legs(p)[2] + np.array([0.05, 0.02, 0.0])
    later = [shapes.ant_mesh(p, feet + 0.01 * k) for k in range(3)][0]
    shapes._ant_fixed.cache_clear()
    first = shapes.ant_mesh(p, feet)
    for name in ("vertices", "faces", "normals", "parts"):
        assert np.array_equal(getattr(later, name), getattr(first, name))
    body, antennae = shapes._ant_fixed(1.2)
    assert not any(part.vertices.flags.writeable for part in body + antennae)
