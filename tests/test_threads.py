"""scenec.threads: BLAS pools limited inside the block and restored after it (threadpoolctl's view)."""

import numpy as np
from threadpoolctl import threadpool_info

from scenec.threads import blas_threads, one_blas_thread


def _blas_counts() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_limit_inside_restored_after():
    np.ones(4) @ np.ones(4)  # numpy's BLAS is loaded
    before = _blas_counts()
    with one_blas_thread():
        assert all(n == 1 for n in _blas_counts())
    assert _blas_counts() == before


def test_decorator_and_new_libraries():
    import scipy.linalg  # noqa: F401  (a second BLAS, loaded after a controller may exist)

    @one_blas_thread()
    def inside() -> list[int]:
        return _blas_counts()

    assert all(n == 1 for n in inside())
    with blas_threads(2):
        assert all(n <= 2 for n in _blas_counts())
