"""The contact surface's fit (place/surface.py): parameters across the strip."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

from scenec.place.surface import contact_grid_params, fit_contact_surface
from scenec.spline.fit import chord_length_params


def _strip(mu: int = 60, mv: int = 9, width: float = 0.4, straddling: tuple[int, ...] = (30, 31, 32)):
    """A flat strip along x, `width` across z, each row laid out evenly, except the rows
    `straddling` a table's end seen past it: their middle step jumps down to the floor and on
    (a row's points seen on the top, then on the floor beyond)."""
    x = np.linspace(-3.0, 3.0, mu)
    z = np.linspace(-width / 2, width / 2, mv)
    grid = np.stack([np.repeat(x[:, None], mv, 1), np.ones((mu, mv)), np.repeat(z[None], mu, 0)], -1)
    for i in straddling:
        grid[i, mv // 2:, 1] = 0.0  # the far half of the row on the floor
        grid[i, mv // 2:, 2] += 0.6
    return grid


def _width_profile(ctrl, knots_u, knots_v, pu, pv, u: float, n: int = 41) -> np.ndarray:
    """|dS/dv| across the strip at u, with scipy's BSpline (independent of scenec.spline)."""
    row = BSpline.design_matrix(np.array([u]), knots_u, pu).toarray()[0] @ ctrl.reshape(len(ctrl), -1)
    across = BSpline(knots_v, row.reshape(ctrl.shape[1], 3), pv).derivative()
    return np.linalg.norm(across(np.linspace(0.0, 1.0, n)), axis=1)


def test_a_few_straddling_rows_do_not_bend_the_parameters_across_every_row():
    grid = _strip()
    _, params_v = contact_grid_params(grid)
    assert np.allclose(params_v, np.linspace(0.0, 1.0, grid.shape[1]), atol=1e-12)
    ctrl, knots_u, knots_v, _ = fit_contact_surface(grid, 24, 4, 3, 3)
    for u in (0.1, 0.25, 0.8):  # rows on the top, away from the straddling ones
        speed = _width_profile(ctrl, knots_u, knots_v, 3, 3, u)
        assert np.allclose(speed, 0.4, rtol=1e-4), speed / 0.4
    # the mean of the rows' parameters (P&T Eq. 9.18), which this replaces, is uneven here
    mean = chord_length_params(grid).mean(axis=0)
    assert np.abs(mean - np.linspace(0.0, 1.0, grid.shape[1])).max() > 0.01


def test_the_median_parameters_rise_from_0_to_1_however_uneven_the_rows():
    rng = np.random.default_rng(3)
    grid = np.cumsum(rng.random((40, 7, 3)), axis=1)
    _, params_v = contact_grid_params(grid)
    assert params_v[0] == 0.0 and params_v[-1] == 1.0
    assert (np.diff(params_v) >= 0).all()
    assert np.allclose(params_v, np.median(chord_length_params(grid), axis=0))
