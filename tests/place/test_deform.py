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
