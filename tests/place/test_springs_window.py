"""springs_rows.sliding_max against scipy's maximum_filter1d (mode "nearest"): the same values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import maximum_filter1d

from scenec.place.springs_rows import sliding_max as _sliding_max


@pytest.mark.parametrize("n", [1, 2, 7, 64, 301])
@pytest.mark.parametrize("reach", [1, 2, 5, 40, 500])
def test_sliding_max_is_maximum_filter1d(n, reach):
    rng = np.random.default_rng(n * 1000 + reach)
    x = np.clip(rng.normal(0.3, 0.5, n), 0.0, 1.0)  # as the springs' lifted weights: [0, 1]
    np.testing.assert_array_equal(_sliding_max(x, reach),
                                  maximum_filter1d(x, size=2 * reach + 1, mode="nearest"))


def test_sliding_max_by_hand():
    x = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.5])
    np.testing.assert_array_equal(_sliding_max(x, 1), [1.0, 1.0, 1.0, 0.0, 0.5, 0.5])
