"""springs_solve's dense system for small problems (interior_minimum below _DENSE unknowns)
against scipy's sparse products and numpy's formulas that it replaces, bit for bit: the
clearance's lifts, and so every placement's .inc bytes, depend on those bits."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from scenec.place import springs_solve
from scenec.place.springs_solve import (
    _banded_solver,
    _dense_solver,
    _to_boundary,
    _weighted_gram,
    interior_minimum,
)


def _messy_rows(rng, m: int, n: int, density: float, scales: int = 3) -> sp.csr_matrix:
    """C (m, n) CSR as the clearance builds it: indices unsorted within rows (scipy's products
    leave them so), some explicit zeros, some empty rows, entries of mixed sign and scale."""
    dense = rng.normal(size=(m, n)) * 10.0 ** rng.integers(-scales, scales + 1, size=(m, n))
    dense *= rng.uniform(size=(m, n)) < density
    C = sp.csr_matrix(dense)
    C.data[rng.uniform(size=C.nnz) < 0.05] = 0.0  # explicit zeros, kept in the structure
    for k in range(m):  # a loop over a test's few rows: shuffle each row's entries
        lo, hi = C.indptr[k], C.indptr[k + 1]
        order = lo + rng.permutation(hi - lo)
        C.indices[lo:hi], C.data[lo:hi] = C.indices[order], C.data[order]
    C.has_sorted_indices = False
    return C


@pytest.mark.parametrize("seed, m, n", [(0, 300, 12), (1, 2000, 40), (2, 50, 90)])
def test_weighted_gram_is_scipys_product_bit_for_bit(seed, m, n):
    """A + C^T diag(w) C formed dense equals scipy's `A + C.T.tocsr() @ sp.diags(w) @ C` entry
    for entry (`==`, not a tolerance), with zero weights and explicit zeros in C."""
    rng = np.random.default_rng(seed)
    C = _messy_rows(rng, m, n, 0.15)
    w = rng.uniform(0.0, 1e6, size=m) * (rng.uniform(size=m) < 0.9)
    A = sp.random(n, n, density=0.2, random_state=seed, format="csr")
    A = (A + A.T).tocsr()
    reference = (A + C.T.tocsr() @ sp.diags(w) @ C).toarray()
    ours = A.toarray() + _weighted_gram(C.indptr, C.indices, C.data, w, n)
    assert np.array_equal(ours, reference)
    # summed in another order the bits differ: the test can tell
    assert not np.array_equal(A.toarray() + (C.T @ (w[:, None] * C.toarray())), reference)


@pytest.mark.parametrize("band", [3, 60])
def test_dense_solver_solves_as_the_sparse_one(band):
    """_dense_solver (band from the nonzero entries; SuperLU past _BAND) gives the bits of
    _banded_solver on the same matrix as scipy CSR, and numpy's solution to rounding."""
    rng = np.random.default_rng(band)
    n = 120
    L = np.tril(np.triu(rng.normal(size=(n, n)), -band))
    M = L @ L.T + n * np.eye(n)
    M[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > band] = 0.0
    rhs = rng.normal(size=n)
    ours = _dense_solver(M)(rhs)
    assert np.array_equal(ours, _banded_solver(sp.csr_matrix(M))(rhs))
    np.testing.assert_allclose(ours, np.linalg.solve(M, rhs), rtol=1e-9)


def test_to_boundary_is_the_numpy_formula():
    """The step to the boundary: min(1, min over dv < 0 of -v / dv), 1 with nothing falling or
    a NaN quotient (what numpy's min and Python's min(1.0, nan) gave)."""
    rng = np.random.default_rng(4)
    for _ in range(200):  # random cases, a small loop
        v = rng.uniform(1e-6, 2.0, size=rng.integers(1, 50))
        dv = rng.normal(size=v.size) * 10.0 ** rng.integers(-2, 3)
        falling = dv < 0
        expected = float(min(1.0, (-v[falling] / dv[falling]).min())) if falling.any() else 1.0
        assert _to_boundary(v, dv) == expected
    assert _to_boundary(np.ones(3), np.ones(3)) == 1.0
    assert _to_boundary(np.array([np.inf, 0.1]), np.array([-np.inf, -1.0])) == 1.0  # inf / inf


def test_interior_minimum_dense_and_sparse_systems_agree(monkeypatch):
    """The whole interior-point solve with the system formed dense and by scipy's sparse
    products (_DENSE 0): the same offsets, iterations and convergence, bit for bit."""
    rng = np.random.default_rng(1)
    n, m = 40, 600
    D2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)).tocsr()
    H = (50 * D2.T @ D2).tocsr()
    g = np.full(n, 0.1)
    C = _messy_rows(rng, m, n, 0.05, scales=0)
    C.data = np.abs(C.data)
    lo = np.where((rng.uniform(size=m) < 0.5) & (np.diff(C.indptr) > 0), rng.normal(size=m) - 1, -np.inf)
    args = (H, g, C, lo, np.ones(n, bool), np.zeros(n), 10.0, 1.0, float(g.sum()), 200)
    dense = interior_minimum(*args)
    monkeypatch.setattr(springs_solve, "_DENSE", 0)
    sparse = interior_minimum(*args)
    assert dense[1:] == sparse[1:] and dense[2]
    assert np.array_equal(dense[0], sparse[0])


def test_box_minimum_dense_and_sparse_free_blocks_agree(monkeypatch):
    """The projected Newton solve (the springs' beam) with each free block's factor from the
    dense matrix and from scipy's sliced CSR (_DENSE 0): the same bits, with bounds held."""
    from scenec.place.springs_solve import box_minimum

    rng = np.random.default_rng(3)
    n = 80
    D2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)).tocsr()
    A = (40 * D2.T @ D2 + sp.identity(n)).tocsr()
    b = rng.normal(size=n) * 5
    lo, hi = np.full(n, -0.5), np.full(n, 0.5)
    lo[::7] = -np.inf
    dense = box_minimum(A, b, lo, hi, np.zeros(n), 200, 1e-10)
    monkeypatch.setattr(springs_solve, "_DENSE", 0)
    sparse = box_minimum(A, b, lo, hi, np.zeros(n), 200, 1e-10)
    assert dense[2] and dense[1:] == sparse[1:] and dense[1] > 1
    assert np.array_equal(dense[0], sparse[0])
    assert ((dense[0] <= lo + 1e-12) | (dense[0] >= hi - 1e-12)).any()  # some bounds held
