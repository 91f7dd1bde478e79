"""scenec.place.deform: the closed-form normal transform against numpy's inverse."""

from __future__ import annotations

import numpy as np

from scenec.geometry.ops import normalize
from scenec.place.deform import normals_through


def test_normals_through_matches_inverse_transpose():
    rng = np.random.default_rng(7)
    total = rng.normal(size=(5000, 3, 3))
    normals = normalize(rng.normal(size=(5000, 3)))
    got, det = normals_through(total, normals)
    expected = normalize(np.einsum("nij,nj->ni", np.linalg.inv(total).transpose(0, 2, 1), normals))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(det, np.linalg.det(total), rtol=1e-12, atol=1e-12)


def test_normals_stay_perpendicular_to_mapped_tangents():
    rng = np.random.default_rng(8)
    total = rng.normal(size=(2000, 3, 3))
    normals = normalize(rng.normal(size=(2000, 3)))
    tangent = np.cross(normals, rng.normal(size=(2000, 3)))  # any vector with n . t = 0
    mapped = np.einsum("nij,nj->ni", total, tangent)
    got, _ = normals_through(total, normals)
    scale = np.linalg.norm(mapped, axis=1)
    np.testing.assert_allclose(np.einsum("ij,ij->i", got, mapped) / scale, 0.0, atol=1e-9)


def test_singular_map_falls_back():
    total = np.zeros((1, 3, 3))
    got, det = normals_through(total, np.array([[0.0, 0.0, 1.0]]))
    assert det[0] == 0.0
    np.testing.assert_array_equal(got, [[0.0, 1.0, 0.0]])


def test_the_jacobian_deform_returns_is_the_maps_own_and_the_checks_reuse_it():
    """J A at every vertex against central differences of F over the model's own coordinates,
    and cross_section given it equals cross_section evaluating F itself."""
    from scenec.camera import Camera
    from scenec.geometry.shapes import SHAPES
    from scenec.place.checks import cross_section
    from scenec.place.deform import deform, deform_with_jacobian, model_to_uvw
    from scenec.spline.trivariate import Trivariate

    spec = SHAPES["snake"]
    model = spec.build({**{k: p.default for k, p in spec.params.items()}, "rings": 12, "segments": 8})
    base = Trivariate.identity((8, 4, 3), (3, 3, 2), box=[[0, 0, 0], [4, 1, 0.5]])
    lattice = base.lattice.copy()
    lattice[..., 1] += 0.3 * np.sin(1.7 * lattice[..., 0])
    volume = Trivariate(lattice, base.knots, base.degrees)
    uvw, A = model_to_uvw(model, (0.05, 0.95), False)
    mesh, total = deform_with_jacobian(volume, model, uvw, A)
    np.testing.assert_array_equal(mesh.vertices, deform(volume, model, uvw, A).vertices)
    h = 1e-6
    inner = np.all((uvw > 1e-4) & (uvw < 1 - 1e-4), axis=1)
    for k in range(3):  # column k: d(world)/d(model x_k), through uvw = A (x - low) + u0
        step = A[:, k] * h
        diff = (volume.evaluate(uvw[inner] + step) - volume.evaluate(uvw[inner] - step)) / (2 * h)
        np.testing.assert_allclose(total[inner, :, k], diff, rtol=1e-6, atol=1e-6)
    camera = Camera((-3.0, 4.0, -6.0), (2.0, 0.3, 0.0), 55.0, 320, 240)
    given = cross_section(volume, uvw, A, 0.2, 0.2, camera, mesh.vertices, total)
    fresh = cross_section(volume, uvw, A, 0.2, 0.2, camera)
    assert given[0] == fresh[0]
    assert (given[1] is None) == (fresh[1] is None)


def _snake_in_a_wavy_volume():
    """(model, volume, uvw, A): the built-in snake (40 rings) in a cubic volume whose lattice is
    waved along y and z, mapped over u 0.05 .. 0.95."""
    from scenec.geometry.shapes import SHAPES
    from scenec.place.deform import model_to_uvw
    from scenec.spline.trivariate import Trivariate

    spec = SHAPES["snake"]
    model = spec.build({**{k: p.default for k, p in spec.params.items()}, "rings": 40, "segments": 12})
    base = Trivariate.identity((8, 4, 3), (3, 3, 2), box=[[0, 0, 0], [4, 1, 0.5]])
    lattice = base.lattice.copy()
    lattice[..., 1] += 0.3 * np.sin(1.7 * lattice[..., 0])
    lattice[..., 2] += 0.2 * np.cos(2.3 * lattice[..., 1])
    volume = Trivariate(lattice, base.knots, base.degrees)
    uvw, A = model_to_uvw(model, (0.05, 0.95), False)
    return model, volume, uvw, A


def test_deform_in_blocks_is_the_one_pass_formulation(monkeypatch):
    """deform_with_jacobians makes J A and the normals a block at a time, over J in place:
    the very numbers (bit for bit) of J @ A and normals_through over all vertices at once, for
    blocks of 97 vertices (ragged last one)."""
    import scenec.place.deform as deform_module
    from scenec.spline.trivariate import det3

    model, volume, uvw, A = _snake_in_a_wavy_volume()
    points, jac = volume.evaluate_with_jacobian(uvw)
    total = jac @ A
    normals, det = normals_through(total, model.normals)
    monkeypatch.setattr(deform_module, "_BLOCK", 97)
    assert len(uvw) > 3 * 97
    mesh, got_total, det_f = deform_module.deform_with_jacobians(volume, model, uvw, A)
    for got, want in ((mesh.vertices, points), (got_total, total), (mesh.normals, normals),
                      (det_f, det3(jac))):
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    assert (mesh.faces == (model.faces if np.median(det) > 0 else model.faces[:, ::-1])).all()


def test_deform_measured_is_deform_with_jacobians_and_the_section_figure(monkeypatch):
    """deform_measured evaluates F and J a block at a time and keeps measure(J A), not J A:
    the mesh, det J_F and cross_section's distortion are those of the whole-array pass (J A
    over every vertex, then checks._distortion_numpy's figure) bit for bit, blocks of 97."""
    import scenec.place.deform as deform_module
    from scenec.camera import Camera
    from scenec.place.checks import _distortion_numpy, cross_section, section_distortion

    model, volume, uvw, A = _snake_in_a_wavy_volume()
    want_mesh, total, want_det = deform_module.deform_with_jacobians(volume, model, uvw, A)
    monkeypatch.setattr(deform_module, "_EVAL_BLOCK", 97)
    assert len(uvw) > 3 * 97
    mesh, distortion, det_f = deform_module.deform_measured(
        volume, model, uvw, A, lambda t: section_distortion(t, 0.3, 0.2))
    for got, want in ((mesh.vertices, want_mesh.vertices), (mesh.normals, want_mesh.normals),
                      (det_f, want_det), (distortion, _distortion_numpy(total, 0.3, 0.2))):
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    np.testing.assert_array_equal(mesh.faces, want_mesh.faces)
    camera = Camera((-3.0, 4.0, -6.0), (2.0, 0.3, 0.0), 55.0, 320, 240)
    given = cross_section(volume, uvw, A, 0.3, 0.2, camera, mesh.vertices, distortion=distortion)
    assert given[0] == cross_section(volume, uvw, A, 0.3, 0.2, camera)[0]
