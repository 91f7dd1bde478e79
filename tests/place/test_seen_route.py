"""stage.SeenRoute, a copy's route as the camera sees it (what its springs read instead of the
sketch): its curve passes through the image of the contact surface's centre line, and its
parameter is the arc length in the image, checked on a stepped route under an orthographic
camera from straight above, where that arc length is the horizontal distance alone."""

from __future__ import annotations

import numpy as np

from scenec.camera import Camera
from scenec.place.stage import SeenRoute
from scenec.place.surface import fit_contact_surface


def _stepped_surface():
    """A strip along +x, 2 wide across z: y = 0 up to x = 1, a riser at x in [1, 1.05] up to
    y = 0.5, then level to x = 3 (a route up one step, as a copy's onto the copy before it)."""
    x = np.concatenate([np.linspace(0.0, 1.0, 40), np.linspace(1.0, 1.05, 20)[1:],
                        np.linspace(1.05, 3.0, 60)[1:]])
    y = np.interp(x, [0.0, 1.0, 1.05, 3.0], [0.0, 0.0, 0.5, 0.5])
    z = np.linspace(-1.0, 1.0, 9)
    points = np.stack(np.broadcast_arrays(x[:, None], y[:, None], z[None, :]), axis=-1)
    return fit_contact_surface(points, 40, 4, 3, 3)


def test_the_curve_passes_through_the_centre_line_and_runs_by_image_arc_length():
    ctrl, knots_u, knots_v, _ = _stepped_surface()
    camera = Camera(location=(1.5, 10.0, 0.0), look_at=(1.5, 0.0, 0.0), angle=40, width=320,
                    height=240, sky=(0.0, 0.0, 1.0), orthographic=True)
    seen = SeenRoute.of(camera, ctrl, knots_u, knots_v, 3, 3)
    u = np.linspace(0.0, 1.0, 201)
    centre = seen._centre(u)
    pixels, normals, _ = seen.evaluate(seen.at(u))
    np.testing.assert_allclose(pixels, camera.project(centre)[0], atol=1e-6)
    # from straight above the image arc length is the horizontal distance: x / 3 (the riser,
    # seen edge on, adds none), whatever u the surface's own arc length gives it
    np.testing.assert_allclose(seen.at(u), (centre[:, 0] - centre[0, 0]) / (centre[-1, 0] - centre[0, 0]),
                               atol=2e-3)
    riser = (centre[:, 0] > 1.0) & (centre[:, 0] < 1.05)
    assert np.ptp(seen.at(u[riser])) < 0.02 < np.ptp(u[riser])
    # the normals are the image tangent turned +90 degrees, as Sketch's
    tangent = np.gradient(pixels, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    np.testing.assert_allclose(normals, np.stack([-tangent[:, 1], tangent[:, 0]], axis=1), atol=1e-3)
