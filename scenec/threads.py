"""The one place where scenec limits native thread pools (BLAS), through threadpoolctl.

OpenBLAS wakes its threads for every call, which on a busy two-core machine turned 30 µs numpy
calls into 3-11 ms ones right after a numba parallel kernel, and slowed skinny products ~50x
(DESIGN.md). Small solves and products therefore run under `one_blas_thread()`:

    from scenec.threads import one_blas_thread

    with one_blas_thread():           # a block
        x = spsolve(A, b)

    @one_blas_thread()                # or a whole function
    def lift_out_of_terrain(...): ...

The user sets no environment variable; numba's own pool (prange kernels) is not touched.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["one_blas_thread", "blas_threads"]

#: (number of modules loaded when it was built, controller): rebuilt after new imports, since a
#: BLAS library (numpy's and scipy's each bring one) is only ever loaded by an import.
_controller: tuple[int, object] | None = None


def _get_controller():
    """A threadpoolctl.ThreadpoolController over the libraries loaded now (built once, ~2 ms)."""
    global _controller
    if _controller is None or _controller[0] != len(sys.modules):
        from threadpoolctl import ThreadpoolController

        _controller = (len(sys.modules), ThreadpoolController())
    return _controller[1]


@contextmanager
def blas_threads(limit: int) -> Iterator[None]:
    """Run the block (or decorated function) with every loaded BLAS limited to `limit` threads,
    restoring the previous counts after it; costs ~0.1 ms per entry."""
    with _get_controller().limit(limits=int(limit), user_api="blas"):
        yield


def one_blas_thread():
    """blas_threads(1): for the small solves and products of a compile (context or decorator)."""
    return blas_threads(1)
