"""numba's `njit` and `prange`, deferred to a kernel's first call.

Importing numba costs ~0.3 s and setting up its CPU target for the first kernel (cached or not)
another ~0.5 s, which is most of a rigid scene's compile. Modules that every compile imports
(geometry, emit) declare their kernels with this `njit`: numba is imported, and the kernel
compiled or loaded from numba's on-disk cache, when the kernel is first called, so a compile
that calls none (small rigid scenes: see emit._text) never starts numba.

On that first call the kernel's module globals that name other deferred kernels (the ones it
calls) are replaced by their numba dispatchers, and `prange` by numba's, so that numba types
them as it would have; the cache files are the same ones `numba.njit(cache=True)` writes (they
are keyed by the function's file, name and line).

Where `./run setup` built scenec.aot's extension, a call whose argument types it was built for
runs the extension's code (the same bits; numba never imported): see scenec/aot.py.
"""

from __future__ import annotations

import functools


def prange(*args):
    """numba.prange inside a deferred kernel once it compiles (a parallel loop); range here."""
    return range(*args)


#: Every deferred kernel, for scenec.aot's build.
REGISTRY: list = []
_UNSET = object()


def kernel_id(py_func) -> str:
    """"module:qualname": how scenec.aot's index names a kernel."""
    return f"{py_func.__module__}:{py_func.__qualname__}"


class LazyKernel:
    """A function to be compiled by `numba.njit(**options)` on its first call."""

    def __init__(self, py_func, options: dict):
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self._options = options
        self._dispatcher = None
        self._variants = _UNSET
        self.called = False  # called from Python (an entry point), not only by other kernels
        REGISTRY.append(self)

    def dispatcher(self):
        """The numba dispatcher (numba imported and the kernels this one calls bound first)."""
        if self._dispatcher is None:
            import numba

            scope = self.py_func.__globals__
            for name in self.py_func.__code__.co_names:
                value = scope.get(name)
                if isinstance(value, LazyKernel):
                    scope[name] = value.dispatcher()
                elif value is prange:
                    scope[name] = numba.prange
            self._dispatcher = numba.njit(**self._options)(self.py_func)
        return self._dispatcher

    def _lookup(self):
        """scenec.aot's variants of this kernel (None without a build), looked up once."""
        if self._variants is _UNSET:
            from . import aot

            self._variants = aot.variants(kernel_id(self.py_func), self.dispatcher)
        return self._variants

    def serves(self, *args) -> bool:
        """Whether the ahead-of-time build runs a call with arguments of these types: then the
        call starts no numba (a caller may prefer numpy or Python for a small input otherwise)."""
        variants = self._lookup()
        return variants is not None and variants.pick(args) is not None

    def __call__(self, *args):
        self.called = True
        variants = self._lookup()
        if variants is not None:
            function = variants.pick(args)
            if function is not None:
                return function(*args)
        return self.dispatcher()(*args)


def njit(*args, **options):
    """`@njit(cache=True, ...)` as numba's, compiled on first call (explicit signatures, which
    numba compiles at decoration, are not supported here: use numba's own njit for those)."""
    if args and callable(args[0]) and len(args) == 1 and not options:
        return LazyKernel(args[0], {})
    if args:
        raise TypeError("scenec.jit.njit takes options only (no signatures)")
    return lambda py_func: LazyKernel(py_func, options)
