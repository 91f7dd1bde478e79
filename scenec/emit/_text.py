"""Rows of numbers as POV-Ray text, byte for byte what Python's `%.9g` / `%d` write, compiled.

The mesh2 writer spent most of its time in Python's float formatting (one `%` over millions of
floats). Here the nine significant digits are found in numpy, and numba lays the characters out:

  digits: |x| = D * 10^(X - 8) rounded to nine digits, D in [1e8, 1e9). |x| * 10^(8 - X) is
          computed in float64 with an absolute error below 1e-6 for D < 1e9, so rounding it is
          exact unless its fraction lies within 1e-6 of one half; those rare near-ties (and
          values too small or large for the scaling, |X| > 58) are formatted by Python itself.
  layout: C's %g with precision P = 9: fixed notation when -4 <= X < 9, else d.ddde+XX; trailing
          zeros and a trailing point are removed (no `#` flag). -0.0 prints as `-0`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..jit import njit, prange

#: Bytes per formatted number at most: sign, 9 digits, point, `0.000` prefix or `e-308`.
_WIDTH = 24
_NEAR_TIE = 1e-6
#: X of a number whose rounding _digits_kernel leaves to Python.
_UNSURE = -32768
#: Rows per chunk of the parallel layout (each chunk is laid out at its rows' widest, then
#: packed).
_CHUNK_ROWS = 8192
#: Arrays of at most this many numbers are laid out by Python's own `%`: it writes the same
#: bytes, ~0.5 M numbers/s, so 64k numbers take ~0.1 s, less than starting numba's CPU target in
#: a process that has run no kernel yet (~0.5 s; a rigid scene's compile needs no other kernel).
SMALL = 1 << 16
#: ... unless scenec.aot's build lays them out (no numba to start): then only arrays of at most
#: this many numbers, for which the kernels' set-up costs more than Python's `%`.
SERVED_SMALL = 256


#: Exact powers of ten (10^0 .. 10^22 are exactly representable in float64).
_P10 = np.array([10.0**k for k in range(23)])


@njit(cache=True, parallel=True)
def _digits_kernel(x, p10, D, X):
    """D[q], X[q] for each x[q] (see the module docstring); X[q] = _UNSURE where it cannot
    certify the rounding, for Python to settle. The scaling is at most three exact-power steps,
    each rounding once (relative error 1.2e-16 per step, so below 4e-7 on D). Points are
    independent, so both cores share them (prange)."""
    for q in prange(x.size):
        a = abs(x[q])
        if a == 0.0:
            D[q] = 0
            X[q] = 0
            continue
        e = int(np.floor(np.log10(a)))
        ok = -58 <= e <= 58
        m = 0.0
        if ok:
            for _ in range(2):  # log10 may be one off next to a power of ten
                k = 8 - e
                m = a
                while k > 22:
                    m *= p10[22]
                    k -= 22
                while k < -22:
                    m /= p10[22]
                    k += 22
                m = m * p10[k] if k >= 0 else m / p10[-k]
                if m >= 1e9 - 0.5:
                    e += 1
                elif m < 1e8 - 0.5:
                    e -= 1
                else:
                    break
            ok = 1e8 - 0.5 <= m < 1e9 - 0.5 and abs(m - np.floor(m) - 0.5) >= _NEAR_TIE
        if not ok:
            D[q] = 0
            X[q] = _UNSURE
            continue
        D[q] = int(np.rint(m))
        X[q] = e


def _digits(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(D (n,) int32 nine-digit mantissas, X (n,) int16 decimal exponents) of finite x (n,),
    with D = 0 for zeros; exact (Python's formatting settles the uncertain ones)."""
    D = np.empty(x.size, dtype=np.int32)
    X = np.empty(x.size, dtype=np.int16)
    _digits_kernel(x, _P10, D, X)
    for i in np.flatnonzero(X == _UNSURE):  # rare: exact decimal rounding by Python
        mant, exp = (f"{abs(x[i]):.8e}").split("e")
        D[i], X[i] = int(mant.replace(".", "")), int(exp)
    return D, X


@njit(cache=True, inline="always")
def _put_uint(buf, pos, value):
    """Write the decimal digits of value >= 0 at buf[pos:]; returns the new position."""
    value = np.uint64(value)
    n = 1
    v = value
    while v >= 10:
        v //= np.uint64(10)
        n += 1
    for k in range(n - 1, -1, -1):
        buf[pos + k] = np.uint64(48) + value % np.uint64(10)
        value //= np.uint64(10)
    return pos + n


@njit(cache=True, inline="always")
def _put_g9(buf, pos, neg, D, X, digits):
    """`%.9g` of the number (-1)^neg * D * 10^(X - 8) (D = 0 for zero); digits: (9,) scratch."""
    if neg:
        buf[pos] = 45  # '-'
        pos += 1
    if D == 0:
        buf[pos] = 48
        return pos + 1
    v = np.uint32(D)
    for k in range(8, -1, -1):
        digits[k] = v % np.uint32(10)
        v //= np.uint32(10)
    last = 8
    while last > 0 and digits[last] == 0:
        last -= 1
    if -4 <= X < 9:
        if X >= 0:
            for k in range(X + 1):
                buf[pos] = 48 + digits[k]
                pos += 1
            if last > X:
                buf[pos] = 46  # '.'
                pos += 1
                for k in range(X + 1, last + 1):
                    buf[pos] = 48 + digits[k]
                    pos += 1
        else:
            buf[pos] = 48
            buf[pos + 1] = 46
            pos += 2
            for _ in range(-X - 1):
                buf[pos] = 48
                pos += 1
            for k in range(last + 1):
                buf[pos] = 48 + digits[k]
                pos += 1
        return pos
    buf[pos] = 48 + digits[0]
    pos += 1
    if last > 0:
        buf[pos] = 46
        pos += 1
        for k in range(1, last + 1):
            buf[pos] = 48 + digits[k]
            pos += 1
    buf[pos] = 101  # 'e'
    buf[pos + 1] = 45 if X < 0 else 43
    pos += 2
    e = -X if X < 0 else X
    if e < 10:
        buf[pos] = 48
        pos += 1
    return _put_uint(buf, pos, e)


@njit(cache=True, inline="always")
def _row_start(buf, pos, row):
    """`,\\n` between rows (not before the first), then `  <`."""
    if row > 0:
        buf[pos] = 44  # ','
        buf[pos + 1] = 10
        pos += 2
    buf[pos] = 32
    buf[pos + 1] = 32
    buf[pos + 2] = 60  # '<'
    return pos + 3


@njit(cache=True, parallel=True)
def _pack(buf, starts, stops):
    """The chunks buf[starts[c]:stops[c]], in order, in a new array of their total length:
    copied in parallel, and the layout's oversized buffer is freed as the caller returns."""
    offsets = np.zeros(starts.size + 1, dtype=np.int64)
    for c in range(starts.size):
        offsets[c + 1] = offsets[c] + stops[c] - starts[c]
    out = np.empty(offsets[-1], dtype=np.uint8)
    for c in prange(starts.size):
        out[offsets[c] : offsets[c + 1]] = buf[starts[c] : stops[c]]
    return out


@njit(cache=True, parallel=True)
def _float_rows(neg, D, X, n_cols):
    """`,\\n`-joined `  <a,b,c>` rows of the flattened (n_rows * n_cols,) numbers, as bytes:
    chunks of _CHUNK_ROWS rows laid out in parallel at fixed offsets, then packed (_pack)."""
    n_rows = D.size // n_cols
    row_width = n_cols * (_WIDTH + 1) + 5
    n_chunks = (n_rows + _CHUNK_ROWS - 1) // _CHUNK_ROWS
    buf = np.empty(n_rows * row_width, dtype=np.uint8)
    starts = np.empty(n_chunks, dtype=np.int64)
    stops = np.empty(n_chunks, dtype=np.int64)
    for chunk in prange(n_chunks):
        digits = np.empty(9, dtype=np.int64)
        first = chunk * _CHUNK_ROWS
        pos = first * row_width
        starts[chunk] = pos
        for row in range(first, min(n_rows, first + _CHUNK_ROWS)):
            pos = _row_start(buf, pos, row)
            for c in range(n_cols):
                if c > 0:
                    buf[pos] = 44
                    pos += 1
                q = row * n_cols + c
                pos = _put_g9(buf, pos, neg[q], D[q], X[q], digits)
            buf[pos] = 62  # '>'
            pos += 1
        stops[chunk] = pos
    return _pack(buf, starts, stops)


@njit(cache=True, parallel=True)
def _int_rows(values, n_cols):
    """As _float_rows for `%d` of int64 values (n_rows * n_cols,)."""
    n_rows = values.size // n_cols
    row_width = n_cols * 21 + 5
    n_chunks = (n_rows + _CHUNK_ROWS - 1) // _CHUNK_ROWS
    buf = np.empty(n_rows * row_width, dtype=np.uint8)
    starts = np.empty(n_chunks, dtype=np.int64)
    stops = np.empty(n_chunks, dtype=np.int64)
    for chunk in prange(n_chunks):
        first = chunk * _CHUNK_ROWS
        pos = first * row_width
        starts[chunk] = pos
        for row in range(first, min(n_rows, first + _CHUNK_ROWS)):
            pos = _row_start(buf, pos, row)
            for c in range(n_cols):
                if c > 0:
                    buf[pos] = 44
                    pos += 1
                v = values[row * n_cols + c]
                if v < 0:
                    buf[pos] = 45
                    pos += 1
                    v = -v
                pos = _put_uint(buf, pos, v)
            buf[pos] = 62
            pos += 1
        stops[chunk] = pos
    return _pack(buf, starts, stops)


def float_rows_bytes(array: np.ndarray, small: int | None = None) -> memoryview:
    """Rows of a finite (n, k) float array as `  <a,b,c>` lines joined by `,\\n`, each number as
    `%.9g` writes it, as ASCII bytes (a view of the compiled layout's buffer, not copied).
    ValueError for non-finite values. small: arrays of at most this many numbers are laid
    out by Python's `%` (default SMALL)."""
    array = np.asarray(array, dtype=np.float64)
    if array.size == 0:
        return memoryview(b"")
    flat = np.ascontiguousarray(array).ravel()
    if not np.isfinite(flat).all():
        raise ValueError("float_rows needs finite values")
    if flat.size <= _small(small, _digits_kernel.serves(flat, _P10, _D_TYPE, _X_TYPE)
                           and _float_rows.serves(_SIGN_TYPE, _D_TYPE, _X_TYPE, 1)):
        return memoryview(_python_rows(flat, array.shape[1], "%.9g"))
    D, X = _digits(flat)
    return memoryview(_float_rows(np.signbit(flat), D, X, array.shape[1]))


def int_rows_bytes(array: np.ndarray, small: int | None = None) -> memoryview:
    """Rows of an (n, k) integer array as `  <i,j,k>` lines joined by `,\\n` (`%d`), as bytes;
    small as float_rows_bytes'."""
    array = np.asarray(array)
    if array.size == 0:
        return memoryview(b"")
    flat = np.ascontiguousarray(array, dtype=np.int64).ravel()
    if flat.size <= _small(small, _int_rows.serves(flat, 1)):
        return memoryview(_python_rows(flat, array.shape[1], "%d"))
    return memoryview(_int_rows(flat, array.shape[1]))


# argument types of the arrays the layout allocates (what scenec.aot's variants are keyed by)
_D_TYPE, _X_TYPE = np.empty(0, np.int32), np.empty(0, np.int16)
_SIGN_TYPE = np.empty(0, bool)


def _small(small: int | None, served: bool) -> int:
    """The most numbers laid out by Python's `%`: `small` when given, else SMALL, or
    SERVED_SMALL where the ahead-of-time build serves the kernels (the same bytes either way)."""
    if small is not None:
        return small
    return SERVED_SMALL if served else SMALL


def _python_rows(flat: np.ndarray, n_cols: int, fmt: str, tags: np.ndarray | None = None) -> bytes:
    """The rows by Python's `%` over the flattened (n_rows * n_cols,) numbers; `,TAG` after each
    row whose tag is >= 0 (as _int_rows_tagged)."""
    row = "  <" + ",".join([fmt] * n_cols) + ">"
    rows = [row] * (flat.size // n_cols)
    if tags is not None:
        rows = [row + f",{tag}" if tag >= 0 else row for tag in tags.tolist()]
    return (",\n".join(rows) % tuple(flat.tolist())).encode("ascii")


def float_rows(array: np.ndarray) -> str:
    """float_rows_bytes as text."""
    return str(float_rows_bytes(array), "ascii")


def int_rows(array: np.ndarray) -> str:
    """int_rows_bytes as text."""
    return str(int_rows_bytes(array), "ascii")


@njit(cache=True)
def _int_rows_tagged(values, n_cols, tags):
    """As _int_rows, each row followed by `,TAG` where its tag is >= 0 (mesh2's texture index)."""
    n = values.size
    buf = np.empty(n * 21 + (n // n_cols) * 28, dtype=np.uint8)
    pos = 0
    c = n_cols - 1
    for q in range(n):
        c = 0 if c == n_cols - 1 else c + 1
        if c == 0:
            if q > 0:
                buf[pos] = 44
                buf[pos + 1] = 10
                pos += 2
            buf[pos] = 32
            buf[pos + 1] = 32
            buf[pos + 2] = 60
            pos += 3
        else:
            buf[pos] = 44
            pos += 1
        v = values[q]
        if v < 0:
            buf[pos] = 45
            pos += 1
            v = -v
        pos = _put_uint(buf, pos, v)
        if c == n_cols - 1:
            buf[pos] = 62
            pos += 1
            tag = tags[q // n_cols]
            if tag >= 0:
                buf[pos] = 44
                pos = _put_uint(buf, pos + 1, tag)
    return buf[:pos]


def int_rows_tagged_bytes(array: np.ndarray, tags: np.ndarray,
                          small: int | None = None) -> memoryview:
    """int_rows_bytes with `,TAG` after each row whose (n,) int tag is >= 0: mesh2 face_indices
    with texture indices (`<a,b,c>,t`), rows without a tag left as they are."""
    array = np.asarray(array)
    if array.size == 0:
        return memoryview(b"")
    flat = np.ascontiguousarray(array, dtype=np.int64).ravel()
    tags = np.ascontiguousarray(tags, dtype=np.int64).ravel()
    if tags.shape != (len(array),):
        raise ValueError(f"tags {tags.shape} must be one per row ({len(array)},)")
    if flat.size <= _small(small, _int_rows_tagged.serves(flat, 1, tags)):
        return memoryview(_python_rows(flat, array.shape[1], "%d", tags))
    return memoryview(_int_rows_tagged(flat, array.shape[1], tags))


#: Rows per piece of a Rows' text: what is formatted (and held) at a time while a file is
#: written (~5 MB of text, ~20 MB with its layout buffer and digits). The pieces are the
#: build's serial kernels (aot.PARALLEL_START), whose calls cost nothing to start: 1M
#: triangles' rows in 0.27 s CPU against 0.29 in pieces of 1 << 18 and 0.32 in pieces of
#: 1 << 19 (the same process, interleaved), which held ~70 MB at a compile's peak.
PIECE_ROWS = 1 << 17


class Rows:
    """The text of rows_bytes(array) (float_rows_bytes, int_rows_bytes, or
    int_rows_tagged_bytes with `tags`), made when iterated: PIECE_ROWS rows at a time, each
    piece after the first preceded by the `,\\n` between rows, so the pieces written one after
    another are the whole text's bytes and no more than one piece is held (4M triangles: the
    writer's peak ~600 MB -> ~80 MB). prepare maps each block of rows before it is formatted
    (row by row, so the same numbers as mapping the whole array)."""

    def __init__(self, rows_bytes: Callable, array: np.ndarray, tags: np.ndarray | None = None,
                 prepare: Callable[[np.ndarray], np.ndarray] | None = None):
        self.rows_bytes, self.array, self.tags, self.prepare = rows_bytes, array, tags, prepare

    def __iter__(self):
        array, n = self.array, len(self.array)
        small = None if array.size <= SMALL else -1  # a large array's last piece compiled too
        for start in range(0, n, PIECE_ROWS):
            if start:
                yield b",\n"
            block = array[start : start + PIECE_ROWS]
            if self.prepare is not None:
                block = self.prepare(block)
            if self.tags is None:
                yield self.rows_bytes(block, small)
            else:
                yield self.rows_bytes(block, self.tags[start : start + PIECE_ROWS], small)

    def __bytes__(self) -> bytes:
        return b"".join(self)
