"""scenec.spline.trivariate (numba kernel and numpy evaluator) against scipy's NdBSpline."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from scenec.spline.knots import clamped_uniform_knots
from scenec.spline.surface import surface_eval
from scenec.spline.trivariate import _MAX_BINS, Trivariate, trivariate_eval

from .conftest import assert_close, random_knots

# Each degree triple compiles (and caches) one kernel specialisation: keep the list short.
DEGREES = [(3, 3, 3), (1, 2, 1), (2, 4, 5)]


def random_trivariate(rng, degrees, uniform=False):
    shape = tuple(p + 1 + int(rng.integers(1, 6)) for p in degrees)
    make = (clamped_uniform_knots if uniform
            else lambda n, p: random_knots(rng, n, p))
    knots = tuple(make(n, p) for n, p in zip(shape, degrees, strict=True))
    return Trivariate(rng.normal(size=shape + (3,)), knots, degrees)


def sample_uvw(rng, tri, n=2000):
    """Random points plus every knot combination on the diagonal and the cube's corners."""
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    m = max(t.size for t in tri.knots)
    on_knots = np.stack([np.resize(t, m) for t in tri.knots], axis=1)
    return np.concatenate([rng.random((n, 3)), corners, on_knots])


@pytest.mark.parametrize("degrees", DEGREES)
@pytest.mark.parametrize("uniform", [True, False])
def test_evaluate_against_ndbspline(rng, degrees, uniform):
    tri = random_trivariate(rng, degrees, uniform)
    uvw = sample_uvw(rng, tri)
    expected = NdBSpline(tri.knots, tri.lattice, degrees)(uvw)
    assert_close(tri.evaluate(uvw), expected)
    assert_close(trivariate_eval(tri.lattice, tri.knots, degrees, uvw), expected)


@pytest.mark.parametrize("degrees", DEGREES)
def test_jacobian_against_ndbspline_and_differences(rng, degrees):
    tri = random_trivariate(rng, degrees)
    uvw = sample_uvw(rng, tri)
    F, J = tri.evaluate_with_jacobian(uvw)
    nd = NdBSpline(tri.knots, tri.lattice, degrees)
    assert_close(F, nd(uvw))
    for axis in range(3):
        nu = tuple(int(a == axis) for a in range(3))
        expected = nd(uvw, nu=nu)
        scale = np.max(np.abs(expected))
        assert_close(J[:, :, axis] / scale, expected / scale)
        assert_close(trivariate_eval(tri.lattice, tri.knots, degrees, uvw, der=nu) / scale,
                     expected / scale)
    inner = np.clip(uvw, 1e-3, 1 - 1e-3)
    h = 1e-6
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        fd = (tri.evaluate(inner + step) - tri.evaluate(inner - step)) / (2 * h)
        near = np.isclose(fd, tri.jacobian(inner)[:, :, axis], rtol=1e-5,
                          atol=1e-5 * np.abs(fd).max())
        assert near.all(axis=1).mean() > 0.95  # all but points within h of a degree-1 kink


@pytest.mark.parametrize("degrees", DEGREES)
def test_det_jacobian_matches_numpy(rng, degrees):
    tri = random_trivariate(rng, degrees)
    uvw = rng.random((500, 3))
    np.testing.assert_allclose(tri.det_jacobian(uvw), np.linalg.det(tri.jacobian(uvw)),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("degrees", DEGREES)
def test_identity_lattice_maps_points_to_themselves(rng, degrees):
    tri = Trivariate.identity((7, 5, 6), degrees)
    uvw = sample_uvw(rng, tri)
    F, J = tri.evaluate_with_jacobian(uvw)
    np.testing.assert_allclose(F, uvw, rtol=0, atol=1e-14)
    np.testing.assert_allclose(J, np.broadcast_to(np.eye(3), J.shape), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tri.det_jacobian(uvw), 1.0, atol=1e-12)
    box = np.array([[-1.0, 2.0, 0.5], [3.0, 2.5, 4.0]])
    boxed = Trivariate.identity((7, 5, 6), degrees, box=box)
    np.testing.assert_allclose(boxed.evaluate(uvw), box[0] + uvw * (box[1] - box[0]),
                               rtol=0, atol=1e-13)


def test_faces_are_interpolated(rng):
    tri = random_trivariate(rng, (3, 3, 3))
    u, v = rng.random((2, 300))
    bottom = surface_eval(tri.lattice[:, :, 0], tri.knots[0], tri.knots[1], 3, 3, u, v)
    np.testing.assert_allclose(tri.evaluate(np.stack([u, v, np.zeros_like(u)], 1)), bottom,
                               rtol=0, atol=1e-13)
    corner = tri.evaluate([[1.0, 1.0, 1.0], [1.0, 0.0, 1.0]])
    np.testing.assert_allclose(corner, tri.lattice[[-1, -1], [-1, 0], [-1, -1]], atol=1e-14)


def test_any_dimension_numpy_evaluator(rng):
    knots = tuple(random_knots(rng, n, p) for n, p in [(6, 2), (4, 1), (5, 3)])
    lattice = rng.normal(size=(6, 4, 5, 5))
    uvw = rng.random((400, 3))
    expected = NdBSpline(knots, lattice, (2, 1, 3))(uvw)
    assert_close(trivariate_eval(lattice, knots, (2, 1, 3), uvw), expected)


def test_refine_leaves_the_map_unchanged(rng):
    tri = random_trivariate(rng, (3, 3, 3))
    uvw = rng.random((500, 3))
    for axis in range(3):
        finer = tri.refine(axis, [0.3, 0.3, 0.71])
        assert finer.shape[axis] == tri.shape[axis] + 3
        assert_close(finer.evaluate(uvw), tri.evaluate(uvw))


@pytest.mark.parametrize("bad", [[[0.5, 0.5, 1.1]], [[-0.01, 0.5, 0.5]], [[np.nan, 0.5, 0.5]]])
def test_outside_the_cube_raises(bad):
    tri = Trivariate.identity((4, 4, 4), (3, 3, 3))
    with pytest.raises(ValueError, match=r"uvw\[0\]"):
        tri.evaluate(np.concatenate([[[0.5, 0.5, 0.5]], bad])[::-1])


def test_rounding_outside_the_cube_is_clamped():
    tri = Trivariate.identity((4, 4, 4), (3, 3, 3))
    np.testing.assert_allclose(tri.evaluate([[-1e-14, 1 + 1e-14, 0.5]]), [[0, 1, 0.5]], atol=0)


@pytest.mark.parametrize(
    ("lattice_shape", "message"),
    [((4, 4, 4), "shape"), ((4, 4, 4, 2), "shape"), ((3, 4, 4, 3), "at least 4")],
)
def test_constructor_rejects(lattice_shape, message):
    knots = (clamped_uniform_knots(4, 3),) * 3
    with pytest.raises(ValueError, match=message):
        Trivariate(np.zeros(lattice_shape), knots, (3, 3, 3))


def test_lattice_is_read_only():
    tri = Trivariate.identity((4, 4, 4), (3, 3, 3))
    with pytest.raises(ValueError):
        tri.lattice[0, 0, 0, 0] = 1.0


# ---- the compiled kernel's paths (issue 11): degrees the pipeline uses, point layouts ---------

KERNEL_DEGREES = [(1, 1, 1), (2, 2, 1), (3, 3, 1), (3, 3, 3)]


def _kernel_points(rng, tri, layout):
    """(n, 3) parameters: spread over the cube (more than one kernel block, so the threaded
    path runs; with the knots and the faces u, v or w = 1), all inside one knot cell, a single
    point, or none."""
    if layout == "empty":
        return np.empty((0, 3))
    if layout == "single":
        return rng.random((1, 3))
    if layout == "one cell":
        cell = []
        for t in tri.knots:
            edges = np.unique(t)
            s = int(rng.integers(0, edges.size - 1))
            cell.append((edges[s], edges[s + 1]))
        lo, hi = np.array(cell).T
        return lo + (hi - lo) * rng.random((3000, 3))
    on_knots = np.stack(np.meshgrid(*[np.unique(t) for t in tri.knots], indexing="ij"),
                        axis=-1).reshape(-1, 3)
    faces = rng.random((300, 3))
    faces[:100, 0] = faces[100:200, 1] = faces[200:, 2] = 1.0
    return np.concatenate([rng.random((5000, 3)), on_knots, faces, np.ones((1, 3))])


@pytest.mark.parametrize("degrees", KERNEL_DEGREES)
@pytest.mark.parametrize("layout", ["spread", "one cell", "single", "empty"])
def test_kernel_against_ndbspline(rng, degrees, layout):
    tri = random_trivariate(rng, degrees)
    uvw = _kernel_points(rng, tri, layout)
    nd = NdBSpline(tri.knots, tri.lattice, degrees)
    F, J = tri.evaluate_with_jacobian(uvw)
    assert F.shape == (len(uvw), 3) and J.shape == (len(uvw), 3, 3)
    if not len(uvw):
        assert tri.evaluate(uvw).shape == (0, 3)
        return
    assert_close(tri.evaluate(uvw), nd(uvw))
    assert_close(F, nd(uvw))
    for axis in range(3):
        expected = nd(uvw, nu=tuple(int(a == axis) for a in range(3)))
        scale = np.max(np.abs(expected))
        assert_close(J[:, :, axis] / scale, expected / scale)


@pytest.mark.parametrize("degrees", KERNEL_DEGREES)
def test_kernel_end_of_domain_is_the_last_control_layer(rng, degrees):
    """F(1, v, w) is the surface of the lattice's last u layer (clamped knots), likewise v, w."""
    tri = random_trivariate(rng, degrees)
    vw = rng.random((200, 2))
    for axis in range(3):
        uvw = np.insert(vw, axis, 1.0, axis=1)
        layer = np.take(tri.lattice, -1, axis=axis)
        others = [a for a in range(3) if a != axis]
        expected = surface_eval(layer, tri.knots[others[0]], tri.knots[others[1]],
                                degrees[others[0]], degrees[others[1]], vw[:, 0], vw[:, 1])
        assert_close(tri.evaluate(uvw), expected)


@pytest.mark.parametrize("degrees", KERNEL_DEGREES)
def test_kernel_blocks_do_not_change_the_numbers(rng, degrees):
    """One call over many points (threaded blocks) gives the same bits as small calls (one
    block on the calling thread) and as the same points in another order (sorted by cell or
    shuffled): a point's operations do not depend on its batch, block or neighbours, so a
    scene's .inc files cannot depend on how its points were batched."""
    tri = random_trivariate(rng, degrees)
    uvw = rng.random((9000, 3))
    F, J = tri.evaluate_with_jacobian(uvw)
    parts = [tri.evaluate_with_jacobian(uvw[s : s + 700]) for s in range(0, len(uvw), 700)]
    assert np.array_equal(F, np.concatenate([p[0] for p in parts]))
    assert np.array_equal(J, np.concatenate([p[1] for p in parts]))
    cells = np.stack([np.searchsorted(t, uvw[:, a], side="right") for a, t in
                      enumerate(tri.knots)])
    for order in (np.lexsort(cells[::-1]), rng.permutation(len(uvw))):
        F_o, J_o = tri.evaluate_with_jacobian(uvw[order])
        assert np.array_equal(F_o, F[order]) and np.array_equal(J_o, J[order])
        assert np.array_equal(tri.evaluate(uvw[order]), F[order])
    # F alone runs the same sums as F with J: the same bits
    assert np.array_equal(tri.evaluate(uvw), F)


@pytest.mark.parametrize("degrees", KERNEL_DEGREES)
def test_kernel_sorted_by_span_gives_the_same_bits(rng, degrees):
    """The kernel visiting each block's points in order of their u span (sort 1) gives the
    bits of visiting them in their own order (sort 0): sorting changes only which point is
    computed when. Points spread over several blocks, on every knot and on the faces."""
    tri = random_trivariate(rng, degrees)
    uvw = _kernel_points(rng, tri, "spread")
    for with_jac in (False, True):
        F0, J0 = tri._run(uvw, with_jac, 0)
        F1, J1 = tri._run(uvw, with_jac, 1)
        assert np.array_equal(F0, F1) and np.array_equal(J0, J1)
    assert_close(F1, NdBSpline(tri.knots, tri.lattice, degrees)(uvw))
    bad = uvw.copy()
    bad[4321, 1] = 1.5  # a point outside the cube is still found in a sorted block
    with pytest.raises(ValueError, match=r"uvw\[4321\]"):
        tri._run(bad, False, 1)


def test_kernel_sorts_big_lattices_points_that_jump_about(rng):
    """On a lattice whose rows exceed _kernels.SORT_BYTES the default sorts blocks of random
    points (and not a mesh's ordered ones): the same bits as no sorting, NdBSpline's values."""
    from scenec.spline import _kernels

    shape = (128, 16, 4)
    tri = Trivariate(rng.normal(size=shape + (3,)),
                     tuple(clamped_uniform_knots(n, 3) for n in shape), (3, 3, 3))
    assert _kernels.sort_mode(tri._rows, False) == 2 and _kernels.sort_mode(tri._rows, True) == 0
    small = random_trivariate(rng, (3, 3, 3))
    assert _kernels.sort_mode(small._rows, False) == 0
    uvw = rng.random((3 * _kernels.BLOCK + 17, 3))
    F, J = tri.evaluate_with_jacobian(uvw)
    assert np.array_equal(tri.evaluate(uvw), tri._run(uvw, False, 0)[0])
    assert np.array_equal(tri.evaluate(uvw), F)
    assert_close(F, NdBSpline(tri.knots, tri.lattice, 3)(uvw))


def test_by_span_is_a_stable_argsort(rng):
    """_kernels._by_span's counting sort: numpy's stable argsort, and rank its inverse."""
    from scenec.spline._kernels import _by_span

    for n, n_keys in [(0, 3), (1, 1), (2048, 125), (1000, 4000)]:
        key = rng.integers(0, n_keys, n)
        order, rank = _by_span(key, n_keys)
        assert np.array_equal(order, np.argsort(key, kind="stable"))
        assert np.array_equal(rank[order], np.arange(n))


def _one_ulp_around(values):
    """values and their neighbours one ulp below and above, within [0, 1]."""
    values = np.asarray(values, dtype=np.float64)
    around = np.concatenate([values, np.nextafter(values, -1.0), np.nextafter(values, 2.0)])
    return np.clip(around, 0.0, 1.0)


@pytest.mark.parametrize("degrees", KERNEL_DEGREES)
@pytest.mark.parametrize("knots", ["uniform", "uniform, 52", "random", "tiny span"])
def test_kernel_locates_spans_exactly_at_knots_and_bin_edges(rng, degrees, knots):
    """Points on every knot, on every look-up bin's edge and one ulp either side: F and each
    one-sided partial (degree 1 has a kink at every knot, so the wrong span shows in J) equal
    NdBSpline's, whose span is the exact t[s] <= u < t[s + 1]. With 52 uniform control points
    some knots' (u - lo) * bins rounds below the bin edge they lie on (the table alone would
    give the span on their left); 'tiny span' has a span 1e-7 wide, so its axis has more bins
    than the kernel keeps and some bins contain knots."""
    shape = tuple(p + 4 for p in degrees)
    if knots == "uniform":
        tri = random_trivariate(rng, degrees, uniform=True)
    elif knots == "uniform, 52":
        ts = tuple(clamped_uniform_knots(52, p) for p in degrees)
        tri = Trivariate(rng.normal(size=(52, 52, 52, 3)), ts, degrees)
    else:
        ts = [random_knots(rng, n, p) for n, p in zip(shape, degrees, strict=True)]
        if knots == "tiny span":
            p = degrees[0]
            inner = np.sort(np.r_[0.3, 0.3 + 1e-7, rng.uniform(0.4, 1.0, shape[0] - p - 3)])
            ts[0] = np.r_[np.zeros(p + 1), inner, np.ones(p + 1)]
        tri = Trivariate(rng.normal(size=shape + (3,)), tuple(ts), degrees)
    n_bins = tri._tables[4][:, 2]
    if knots == "tiny span":
        assert n_bins[0] == _MAX_BINS and (tri._tables[3][0, : n_bins[0]] < 0).any()
    columns = []
    for a, t in enumerate(tri.knots):
        edges = np.linspace(0.0, 1.0, int(n_bins[a]) + 1)
        columns.append(_one_ulp_around(np.r_[t, edges]))
    m = max(c.size for c in columns)
    uvw = np.stack([np.resize(c, m) for c in columns], axis=1)
    uvw = np.concatenate([uvw, np.roll(uvw, 7, axis=0)])
    nd = NdBSpline(tri.knots, tri.lattice, degrees)
    F, J = tri.evaluate_with_jacobian(uvw)
    assert_close(F, nd(uvw))
    for axis in range(3):
        expected = nd(uvw, nu=tuple(int(a == axis) for a in range(3)))
        scale = np.max(np.abs(expected))
        assert_close(J[:, :, axis] / scale, expected / scale, rel=1e-9)


def test_extraction_operators_are_shared_by_knot_values():
    """Trivariates on equal knots (a copy, not the same array) share one read-only set of
    extraction operators, equal to insert.extraction_operators'; other knots get their own."""
    from scenec.spline.insert import extraction_operators

    rng = np.random.default_rng(4)
    knots = (random_knots(rng, 7, 3), random_knots(rng, 5, 2), clamped_uniform_knots(2, 1))
    a = Trivariate(rng.normal(size=(7, 5, 2, 3)), knots, (3, 2, 1))
    b = Trivariate(rng.normal(size=(7, 5, 2, 3)), tuple(k.copy() for k in knots), (3, 2, 1))
    for axis, (t, p) in enumerate(zip(knots, (3, 2, 1), strict=True)):
        assert a.extraction(axis) is b.extraction(axis)
        for ours, theirs in zip(a.extraction(axis), extraction_operators(t, p), strict=True):
            np.testing.assert_array_equal(ours, theirs)
            assert not ours.flags.writeable
    other = Trivariate(rng.normal(size=(7, 5, 2, 3)), (random_knots(rng, 7, 3),) + knots[1:],
                       (3, 2, 1))
    assert other.extraction(0) is not a.extraction(0)


def test_kernel_bits_do_not_depend_on_numba_compiling_or_loading_it(tmp_path):
    """A process that compiles the kernel (an empty numba cache) and one that loads it from the
    cache give the same bits: the kernel has no fast-math flags for LLVM to reassociate with."""
    script = (
        "import sys, numpy as np\n"
        "from scenec.spline.trivariate import Trivariate\n"
        "from scenec.spline.knots import clamped_uniform_knots\n"
        "rng = np.random.default_rng(3)\n"
        "knots = tuple(clamped_uniform_knots(n, p) for n, p in [(9, 3), (6, 2), (3, 1)])\n"
        "tri = Trivariate(rng.normal(size=(9, 6, 3, 3)), knots, (3, 2, 1))\n"
        "F, J = tri.evaluate_with_jacobian(rng.random((5000, 3)))\n"
        "np.save(sys.argv[1], np.concatenate([F.ravel(), J.ravel()]))\n"
    )
    runs = {}
    for name, env in [("compiled", {"NUMBA_CACHE_DIR": str(tmp_path / "empty-cache")}),
                      ("loaded", {})]:
        out = tmp_path / f"{name}.npy"
        subprocess.run([sys.executable, "-c", script, str(out)], check=True,
                       env={**os.environ, **env})
        runs[name] = np.load(out)
    assert np.array_equal(runs["compiled"], runs["loaded"])
