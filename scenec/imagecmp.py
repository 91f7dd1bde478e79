"""Golden-image comparison through OpenImageIO, with the thresholds in one place.

A render passes when at most `fail_fraction` of its pixels have a channel that differs by more
than `fail`, and no channel differs by more than `hard_fail` (OpenImageIO's own test-suite
defaults). A failing comparison can leave actual, expected and difference images for a person.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Thresholds:
    fail: float = 0.004
    fail_fraction: float = 0.02
    hard_fail: float = 0.012


@dataclass(frozen=True)
class Comparison:
    ok: bool
    reason: str
    failed_fraction: float
    max_error: float
    mean_error: float


def _read(path: Path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise ValueError(f"cannot read {path}: {buf.geterror()}")
    return buf


def compare(actual: Path, expected: Path, thresholds: Thresholds = Thresholds()) -> Comparison:
    """Compare two images of the same size with ImageBufAlgo.compare."""
    import OpenImageIO as oiio

    a, b = _read(actual), _read(expected)
    sa, sb = a.spec(), b.spec()
    if (sa.width, sa.height, sa.nchannels) != (sb.width, sb.height, sb.nchannels):
        return Comparison(False, f"size {sa.width}x{sa.height}x{sa.nchannels} differs from the "
                          f"expected {sb.width}x{sb.height}x{sb.nchannels}", 1.0, 1.0, 1.0)
    result = oiio.ImageBufAlgo.compare(a, b, thresholds.fail, thresholds.fail)
    # result.error is set whenever a pixel fails the threshold, so it says nothing about I/O;
    # unreadable files were caught by _read.
    fraction = result.nfail / float(sa.width * sa.height)
    reasons = []
    if fraction > thresholds.fail_fraction:
        reasons.append(f"{100 * fraction:.2f}% of pixels differ by more than {thresholds.fail:g} "
                       f"(allowed {100 * thresholds.fail_fraction:g}%)")
    if result.maxerror > thresholds.hard_fail:
        reasons.append(f"a pixel differs by {result.maxerror:.4f} at ({result.maxx}, {result.maxy}) "
                       f"(allowed {thresholds.hard_fail:g})")
    return Comparison(not reasons, "; ".join(reasons) or "match", fraction,
                      float(result.maxerror), float(result.meanerror))


def write_failure_images(actual: Path, expected: Path, folder: Path, name: str) -> list[Path]:
    """Copy actual and expected into `folder` and write an amplified |difference| image."""
    import OpenImageIO as oiio

    folder.mkdir(parents=True, exist_ok=True)
    out_actual = folder / f"{name}.actual.png"
    out_expected = folder / f"{name}.expected.png"
    out_diff = folder / f"{name}.diff.png"
    shutil.copyfile(actual, out_actual)
    shutil.copyfile(expected, out_expected)
    a, b = _read(actual), _read(expected)
    if (a.spec().width, a.spec().height) == (b.spec().width, b.spec().height):
        diff = oiio.ImageBufAlgo.absdiff(a, b)
        pixels = np.clip(diff.get_pixels(oiio.FLOAT) * 10.0, 0.0, 1.0)
        spec = oiio.ImageSpec(a.spec().width, a.spec().height, pixels.shape[2], oiio.UINT8)
        out = oiio.ImageBuf(spec)
        out.set_pixels(oiio.ROI(), pixels)
        out.write(str(out_diff))
    return [out_actual, out_expected, out_diff]


def read_pixels(path: Path) -> np.ndarray:
    """(h, w, c) float32 pixels in [0, 1]."""
    import OpenImageIO as oiio

    return _read(path).get_pixels(oiio.FLOAT)
