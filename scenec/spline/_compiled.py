"""spline._kernels (numba) imported on first use, or its names from an ahead-of-time build.

Importing numba and setting up its CPU target costs ~0.5-0.9 s of CPU, more than a small
placement's work. A host package may register a build of the kernels with `provide(lookup)`:
`lookup(module, name)` returns the module's value for that name (a compiled kernel with the same
bits as numba's, a constant, a plain function) or MISSING. Names the build lacks come from the
real module, imported then (numba with it), so a stale or absent build is only slower.
"""

from __future__ import annotations

import importlib

#: `lookup`'s answer for a name the build does not provide.
MISSING = object()
_lookup = None


def provide(lookup) -> None:
    """Register `lookup(module, name) -> value or MISSING` (scenec.aot does, on import)."""
    global _lookup
    _lookup = lookup


class LazyModule:
    """Stands for a kernel module: names from the registered build first, else the module."""

    def __init__(self, name: str):
        self._name = name
        self._module = None

    def __getattr__(self, attr: str):
        value = MISSING if _lookup is None else _lookup(self._name, attr)
        if value is MISSING:
            if self._module is None:
                self._module = importlib.import_module(self._name)
            value = getattr(self._module, attr)
        setattr(self, attr, value)  # later look-ups skip __getattr__
        return value


kernels = LazyModule(__package__ + "._kernels")
