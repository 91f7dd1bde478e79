"""Handing freed memory back to the system between a compile's stages (glibc's malloc_trim).

A stage's large temporaries are freed when it ends, but glibc keeps freed heap pages (and each
thread's arena: Embree's probes run on a thread pool) for reuse, and the next stage's large
arrays are fresh mmaps beside them, so the resident peak counted a stage's leftovers under the
next one's work (1M triangles: 30-50 MB at the refinement, the skin check and the writer).
`release_freed()` trims every arena; elsewhere than glibc it does nothing. It costs 0.2-12 ms a
call (it walks the free lists), so it runs only for models of LARGE_TRIANGLES or more, whose
stages free tens of MB (`worth_releasing`): ant_row's 198 laps of small placements spent 95 ms
in it, a 1M-triangle tube's 11 laps 18 ms.
"""

from __future__ import annotations

import ctypes

__all__ = ["LARGE_TRIANGLES", "release_freed", "worth_releasing"]

LARGE_TRIANGLES = 1 << 17  # a model this large frees ~10 MB or more per array a stage drops

_trim = None  # glibc's malloc_trim, once looked up; False where there is none


def release_freed() -> None:
    """Return the heap's free pages to the system (malloc_trim(0)); a no-op without glibc."""
    global _trim
    if _trim is None:
        try:
            _trim = ctypes.CDLL(None).malloc_trim  # the process's own symbols: libc's
            _trim.argtypes, _trim.restype = [ctypes.c_size_t], ctypes.c_int
        except (OSError, AttributeError):
            _trim = False
    if _trim:
        _trim(0)


def worth_releasing(triangles: int) -> bool:
    """Whether a stage over a model of `triangles` frees enough to trim after it."""
    return triangles >= LARGE_TRIANGLES
