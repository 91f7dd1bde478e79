"""The refinement report's certified bound reuses the last round's edge bounds (no second pass
over every edge): it must equal edge_bounds recomputed over the result's edges from scratch."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.geometry.shapes import SHAPES
from scenec.place.deform import model_to_uvw
from scenec.place.refine import RefineOptions, edge_bounds, refine_mesh
from scenec.spline.trivariate import Trivariate


def bent_volume() -> Trivariate:
    rng = np.random.default_rng(3)
    base = Trivariate.identity((9, 4, 3), (3, 2, 2), box=[[0, 0, 0], [4, 1, 1]])
    lattice = base.lattice.copy()
    lattice[..., 1] += 0.35 * np.sin(2.2 * lattice[..., 0])
    lattice += 0.03 * rng.normal(size=lattice.shape)
    return Trivariate(lattice, base.knots, base.degrees)


@pytest.mark.parametrize("tolerance, max_rounds", [(0.02, 30), (0.002, 30), (1e-4, 1)])
def test_report_bound_equals_a_fresh_pass(tolerance, max_rounds):
    spec = SHAPES["car"]
    model = spec.build({k: p.default for k, p in spec.params.items()})
    volume = bent_volume()
    uvw, _ = model_to_uvw(model, (0.0, 1.0), False)
    options = RefineOptions(tolerance=tolerance, method="maxerror", max_rounds=max_rounds)
    mesh, out_uvw, report = refine_mesh(volume, model, uvw, options)
    edges = np.unique(np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]],
                                              mesh.faces[:, [2, 0]]]), axis=1), axis=0)
    # the refinement welds vertices at one uvw (a crease's copies): one edge per pair of uvw
    a, b = out_uvw[edges[:, 0]], out_uvw[edges[:, 1]]
    first = np.array([tuple(x) <= tuple(y) for x, y in zip(a, b, strict=True)])
    pairs = np.where(first[:, None], np.concatenate([a, b], 1), np.concatenate([b, a], 1))
    pairs = np.unique(pairs[np.any(a != b, axis=1)], axis=0)
    bound, _ = edge_bounds(volume, pairs[:, :3], pairs[:, 3:])
    assert report["certified_max_bound"] == pytest.approx(bound.max(), rel=1e-9, abs=1e-15)
    assert report["edges_over_tolerance"] == int(np.count_nonzero(bound > tolerance))
    assert report["converged"] == (max_rounds > 1)
