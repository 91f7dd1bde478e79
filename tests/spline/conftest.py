"""Fixtures for the B-spline kernel tests: a seeded generator and random clamped knots."""

from __future__ import annotations

import numpy as np
import pytest


def random_knots(rng, n_ctrl: int, degree: int, lo: float = 0.0, hi: float = 1.0,
                 repeat: bool = True) -> np.ndarray:
    """Clamped knots on [lo, hi] with random interior knots; with repeat one has multiplicity
    min(degree, 2), so the tests see non-uniform spans, a multiple knot and an empty span."""
    inner = np.sort(rng.uniform(lo, hi, n_ctrl - degree - 1))
    if repeat and inner.size >= 2 and degree >= 2:
        inner[1] = inner[0]
    return np.concatenate([np.full(degree + 1, lo), inner, np.full(degree + 1, hi)])


def assert_close(actual, expected, rel: float = 1e-12):
    """Max abs difference at most rel times the reference's magnitude (at least 1)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    err = float(np.max(np.abs(actual - expected), initial=0.0))
    assert err <= rel * scale, f"max difference {err:.3g} > {rel:.1g} x {scale:.3g}"


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
