"""The gaits' pose math (scenec/geometry/gaits.py) against closed forms and scipy's quadrature:
stance feet move back one for one with the body, the ant's legs keep their lengths, the snake's
body lies on the travelling wave without stretching."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.integrate import quad

from scenec.geometry import gaits, shapes

ANT = {"length": 1.0}
SNAKE = {"length": 2.0, "radius": 0.08, "rings": 96, "segments": 16, "head": 1.4, "tail": 0.25}


@pytest.mark.parametrize("pattern", list(gaits.PATTERNS))
def test_a_stance_foot_moves_back_exactly_as_far_as_the_body_moves_on(pattern):
    offsets, duty = gaits.PATTERNS[pattern]
    stride, lift = 0.3, 0.05
    d = np.linspace(0.0, 2 * stride, 601)
    phases = np.array([gaits.leg_phases(x, stride, 0.0, offsets) for x in d])  # (601, 6)
    dx = np.array([gaits.foot_offsets(p, stride, duty, lift)[:, 0] for p in phases])
    dy = np.array([gaits.foot_offsets(p, stride, duty, lift)[:, 1] for p in phases])
    stance = phases < duty
    both = stance[1:] & stance[:-1] & (phases[1:] > phases[:-1])
    # on the path a foot is at (body position d) + (its offset): constant while it stands
    on_path = dx + d[:, None]
    assert np.abs(np.diff(on_path, axis=0)[both]).max() < 1e-12
    assert np.all(dy[stance] == 0.0) and dy[~stance].max() == pytest.approx(lift, rel=1e-3)
    # the stroke is duty x stride, centred on the rest point; each leg stands `duty` of the time
    assert dx.max() == pytest.approx(0.5 * duty * stride) and dx.min() == pytest.approx(-0.5 * duty * stride)
    assert stance.mean(axis=0) == pytest.approx(np.full(6, duty), abs=0.01)


def test_tripod_lifts_three_legs_at_a_time_in_two_groups():
    offsets, duty = gaits.PATTERNS["tripod"]
    for d in np.linspace(0.0, 0.3, 7)[:-1] + 0.01:
        swing = gaits.leg_phases(d, 0.3, 0.0, offsets) >= duty
        assert swing.sum() == 3
        # legs: side A hind, middle, front, then side B: one side's hind and front with the
        # other side's middle
        assert tuple(swing) in ((True, False, True, False, True, False),
                                (False, True, False, True, False, True))


def test_moved_feet_keep_the_legs_lengths():
    hips, knees, feet = shapes.ant_legs(ANT)
    moved = feet + np.array([[0.1, 0.04, 0.0], [-0.08, 0.0, 0.0], [0.05, 0.02, 0.0]] * 2)
    new = shapes.knees_for(hips, knees, feet, moved)
    np.testing.assert_allclose(np.linalg.norm(new - hips, axis=1), np.linalg.norm(knees - hips, axis=1))
    np.testing.assert_allclose(np.linalg.norm(moved - new, axis=1), np.linalg.norm(feet - knees, axis=1))
    np.testing.assert_allclose(shapes.knees_for(hips, knees, feet, feet), knees, atol=1e-15)
    # the posed mesh has its shin caps' centres (the feet) where they were asked to be
    mesh = shapes.ant_mesh(ANT, moved)
    nearest = np.linalg.norm(mesh.vertices[None] - moved[:, None], axis=2).min(axis=1)
    assert nearest.max() < 1e-12


def _snake(wavelength=0.9, amplitude=0.07, phase=0.1, distance=0.37):
    rest = shapes.SHAPES["snake"].make(SNAKE)
    posed = gaits.undulate(rest, distance, SNAKE["length"], wavelength, amplitude, phase)
    return rest, posed


def test_the_body_lies_on_the_travelling_wave():
    wavelength, amplitude, phase = 0.9, 0.07, 0.1
    for distance in (0.0, 0.37, 1.3):
        rest, posed = _snake(wavelength, amplitude, phase, distance)
        axis = np.abs(rest.vertices[:, 2]) < 1e-12  # vertices on the body's midplane
        assert axis.sum() > 100
        c = gaits.mean_stretch(wavelength, amplitude)
        shift = 0.5 * (SNAKE["length"] - SNAKE["length"] / c)
        x = posed.vertices[axis, 0]
        # in the model's frame the wave travels back as the body moves on: z(x, d) = f(x + d - shift)
        want = amplitude * np.sin(2 * np.pi * ((x + distance - shift) / wavelength + phase))
        np.testing.assert_allclose(posed.vertices[axis, 2], want, atol=1e-12)
        np.testing.assert_array_equal(posed.vertices[:, 1], rest.vertices[:, 1])


def test_the_body_does_not_stretch_along_its_track():
    wavelength, amplitude, phase, distance = 0.9, 0.07, 0.1, 0.37
    rest, posed = _snake(wavelength, amplitude, phase, distance)
    axis = np.flatnonzero(np.abs(rest.vertices[:, 2]) < 1e-12)
    k = 2 * np.pi / wavelength

    def arc(x0, x1):  # along the path's curve z = f(X), X = x + d - shift (scipy's quad)
        def speed(x):
            return np.sqrt(1 + (amplitude * k * np.cos(k * x + 2 * np.pi * phase)) ** 2)
        return quad(speed, x0, x1, limit=200, epsabs=1e-12)[0]

    c = gaits.mean_stretch(wavelength, amplitude)
    to_path = distance - 0.5 * (SNAKE["length"] - SNAKE["length"] / c)
    tail = axis[np.argmin(rest.vertices[axis, 0])]
    for i in axis[::7]:
        run = arc(posed.vertices[tail, 0] + to_path, posed.vertices[i, 0] + to_path)
        assert run == pytest.approx(rest.vertices[i, 0] - rest.vertices[tail, 0], abs=1e-9)


def test_the_snake_slides_through_a_wave_that_stays_on_the_path():
    """Two distances: body point x at the first and at the second lie on one curve z = f(X)
    in path coordinates X = x + d; a point moves forward along it, not sideways."""
    wavelength, amplitude = 0.9, 0.07
    c = gaits.mean_stretch(wavelength, amplitude)
    shift = 0.5 * (SNAKE["length"] - SNAKE["length"] / c)
    rest, a = _snake(wavelength, amplitude, 0.0, 0.2)
    _, b = _snake(wavelength, amplitude, 0.0, 0.2 + wavelength)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-9)  # one wavelength on: the same pose
    _, e = _snake(wavelength, amplitude, 0.0, 0.25)
    axis = np.abs(rest.vertices[:, 2]) < 1e-12
    xa = a.vertices[axis, 0] + 0.2 - shift
    xe = e.vertices[axis, 0] + 0.25 - shift
    assert np.all(xe > xa)  # every point moved forward along the path
    want = amplitude * np.sin(2 * np.pi * xe / wavelength)
    np.testing.assert_allclose(e.vertices[axis, 2], want, atol=1e-12)


def _angle_to_faces(mesh) -> np.ndarray:
    """Degrees between each vertex normal and trimesh's area-weighted normal of its faces."""
    faces = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).vertex_normals
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", mesh.normals, faces), -1, 1)))


def test_bent_normals_match_the_bent_surface():
    rest, posed = _snake(0.9, 0.1, 0.0, 0.5)
    angle, rest_angle = _angle_to_faces(posed), _angle_to_faces(rest)
    body = (rest.vertices[:, 0] > 0.3) & (rest.vertices[:, 0] < 1.5)  # away from tail tip and snout
    assert np.percentile(angle[body], 95) < 3.0
    # the rest mesh's own normals agree with its faces no better than the bent ones do
    assert np.percentile(angle[body], 95) < np.percentile(rest_angle[body], 95) + 1.0
