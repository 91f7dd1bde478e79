"""contact.py's two helpers for rows of copies, against hand-built terrain: a route found on the
terrain under a row is lifted onto what the row's earlier copies add above it (also a copy that
is no closed solid, and not onto the base terrain's own overhang), and a strip sample flush
with a ledge's edge rests on the ledge, while one on a slope keeps its own drop."""

from __future__ import annotations

import numpy as np
import trimesh

from scenec.geometry.mesh import Mesh
from scenec.place.contact import _FLUSH, _drop_supported, _lift_route
from scenec.raycast import Raycaster

UP = np.array([0.0, 1.0, 0.0])


def _mesh(t: trimesh.Trimesh) -> Mesh:
    return Mesh(np.asarray(t.vertices, float), np.asarray(t.faces, np.int64),
                np.asarray(t.vertex_normals, float))


def _quad(y: float, x0: float, x1: float, z0: float, z1: float) -> Mesh:
    """An open, upward-facing square at height y (no inside: a copy that is no closed solid)."""
    v = np.array([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]], float)
    f = np.array([[0, 2, 1], [0, 3, 2]], np.int64)  # normal +y in the left-handed scene
    return Mesh(v, f, np.tile(UP, (4, 1)))


def test_a_route_is_lifted_onto_the_added_copy_only():
    floor = _quad(0.0, -5, 5, -5, 5)
    table = _quad(1.0, -5, 5, 2, 5)  # an overhang of the base terrain over z in 2..5
    base = Raycaster([floor, table])
    copy = _quad(0.3, -1, 1, -1, 4)  # open, added by the row: under the table too at z 2..4
    full = base.with_mesh(copy)
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3.0], [3.0, 0.0, 0.0], [0.0, 0.0, 4.5]])
    lifted = _lift_route(full, base, points, np.tile(UP, (4, 1)))
    # onto the copy, also under the table (not onto the table top); beside it and past its end
    # (still under the table) on the floor
    np.testing.assert_allclose(lifted[:, 1], [0.3, 0.3, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(lifted[:, [0, 2]], points[:, [0, 2]], atol=1e-9)


def test_a_sample_flush_with_a_ledge_rests_on_it():
    floor = _quad(0.0, -5, 5, -5, 5)
    ledge = trimesh.creation.box(extents=(2.0, 0.12, 0.6))
    ledge.apply_translation((0.0, 0.06, 0.0))  # top at 0.12, sides at z = +-0.3
    ramp = trimesh.creation.box(extents=(1.0, 0.2, 1.0))
    ramp.apply_transform(trimesh.transformations.rotation_matrix(np.radians(30), (1, 0, 0)))
    ramp.apply_translation((3.0, 0.0, 0.0))
    raycaster = Raycaster([floor, _mesh(ledge), _mesh(ramp)])
    spacing = 0.05
    flush = _FLUSH * spacing
    points = np.array([[0.0, 0.2, 0.3],         # exactly over the ledge's side face
                       [0.0, 0.2, 0.3 + 0.3 * flush],  # a hair outside it
                       [0.0, 0.2, 0.3 + 3 * flush],    # clear of it: falls to the floor
                       [0.0, 0.2, 0.0],         # on the centre line (no flush test)
                       [3.0, 0.6, 0.2]])        # over the 30-degree ramp
    outward = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 0], [0, 0, 1]], float)
    down = np.tile(UP, (5, 1))
    dropped, ok = _drop_supported(raycaster, points, down, 1.0, outward, flush)
    assert ok.all()
    np.testing.assert_allclose(dropped[:2, 1], 0.12, atol=1e-9)  # on the ledge,
    assert np.all(dropped[:2, 2] < 0.3)  # just inside its edge, so no probe runs down its side
    np.testing.assert_allclose(dropped[2], [0.0, 0.0, 0.3 + 3 * flush], atol=1e-9)
    np.testing.assert_allclose(dropped[3], [0.0, 0.12, 0.0], atol=1e-9)
    # the ramp rises toward the strip's centre, but by a slope, not a ledge: its own drop
    hit = raycaster.first_hits(points[4:], -down[4:])
    np.testing.assert_allclose(dropped[4], hit.points[0], atol=1e-9)
