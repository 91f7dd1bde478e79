"""contact._smooth, the route's moving average, is scipy.ndimage.uniform_filter1d (mode nearest)
bit for bit: the compiled running sum replaced it only to keep scipy.ndimage out of compiles."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from scenec.place.contact import _smooth


@pytest.mark.parametrize("seed", range(4))
def test_smooth_is_uniform_filter1d_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n, k, window = int(rng.integers(1, 400)), int(rng.integers(1, 4)), int(rng.integers(2, 80))
        x = rng.normal(size=(n, k)) * 10.0 ** rng.integers(-6, 6) + rng.integers(-3, 3)
        np.testing.assert_array_equal(_smooth(x, window),
                                      uniform_filter1d(x, size=window, axis=0, mode="nearest"))


def test_smooth_of_a_constant_and_a_ramp():
    """Closed forms: a constant stays; a ramp stays away from the ends (nearest padding)."""
    np.testing.assert_array_equal(_smooth(np.full((9, 2), 3.5), 4), np.full((9, 2), 3.5))
    ramp = np.arange(20.0)[:, None]
    np.testing.assert_allclose(_smooth(ramp, 5)[2:-2], ramp[2:-2], rtol=0, atol=1e-13)
    assert _smooth(ramp, 5)[0, 0] == pytest.approx((0 + 0 + 0 + 1 + 2) / 5)
