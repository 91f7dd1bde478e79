"""Keyed values: parsed with their locations, interpolated through the keys without overshoot,
held outside them; checked against closed forms, not against the module's own output."""

from __future__ import annotations

import numpy as np

from scenec.animate.keys import Track, interpolate
from scenec.lang.parse import parse_text


def test_keyed_items_parse_with_locations():
    (st,) = parse_text("place s along p {\n  span 0 0.4 at 0, 0.6 1 at 23  height 0.3\n}")
    span, height = st.items
    assert [kf.frame.value for kf in span.keys] == [0, 23]
    assert [tuple(v.value for v in kf.values) for kf in span.keys] == [(0, 0.4), (0.6, 1)]
    assert tuple(v.value for v in span.values) == (0, 0.4)  # a still compile's values: frame 0's
    assert (span.keys[1].frame.loc.line, span.keys[1].frame.loc.col) == (2, 29)
    assert (span.keys[1].loc.line, span.keys[1].loc.col) == (2, 20)
    assert height.keys == () and height.values[0].value == 0.3


def test_two_keys_are_a_straight_line_held_outside():
    got = interpolate([2, 10], [[0.0, 0.4], [0.6, 1.0]], np.arange(13))
    t = np.clip((np.arange(13) - 2) / 8.0, 0.0, 1.0)
    want = np.stack([0.6 * t, 0.4 + 0.6 * t], axis=1)
    np.testing.assert_allclose(got, want, atol=1e-15)


def test_three_keys_pass_through_them_monotone_without_overshoot():
    frames, values = [0, 4, 20], [[0.2], [0.9], [1.0]]
    t = np.linspace(0, 20, 401)
    got = interpolate(frames, values, t)[:, 0]
    np.testing.assert_allclose(interpolate(frames, values, frames)[:, 0], [0.2, 0.9, 1.0])
    assert np.all(np.diff(got) >= -1e-15)  # monotone data: no wiggle
    assert got.min() >= 0.2 - 1e-15 and got.max() <= 1.0 + 1e-15
    # C1 at the middle key: one-sided slopes agree (a linear interpolation's would not)
    h = 1e-6
    left = (interpolate(frames, values, [4])[0, 0] - interpolate(frames, values, [4 - h])[0, 0]) / h
    right = (interpolate(frames, values, [4 + h])[0, 0] - interpolate(frames, values, [4])[0, 0]) / h
    assert abs(left - right) < 1e-4 and left > 0


def test_one_key_is_a_constant_and_width_keeps_its_unit():
    track = Track("width", (3,), ((12.0,),), "px", None)
    assert [track.setting(k) for k in (0, 3, 9)] == [("px", 12.0)] * 3
    span = Track("span", (0, 4), ((0.0, 0.5), (0.5, 1.0)), None, None)
    assert span.setting(2) == (0.25, 0.75)


def test_warnings_repeated_over_frames_are_printed_once_with_their_frames():
    from scenec.animate.compile import per_frame_warnings
    from scenec.lang.errors import Diagnostic, Loc

    at, other = Loc("s.place", 3, 1), Loc("s.place", 9, 1)
    framed = [(0, Diagnostic(at, "distorted by 60% (u 0.39..0.49)", severity="warning")),
              (1, Diagnostic(at, "distorted by 51% (u 0.39..0.66)", severity="warning")),
              (3, Diagnostic(at, "distorted by 50% (u 0.4..0.8)", severity="warning")),
              (2, Diagnostic(at, "the model floats", severity="warning")),
              (2, Diagnostic(other, "distorted by 10% (u 0.1..0.2)", severity="warning"))]
    got = [w.message for w in per_frame_warnings(framed)]
    assert got == ["frames 0-1, 3 (figures of frame 0): distorted by 60% (u 0.39..0.49)",
                   "frame 2: the model floats", "frame 2: distorted by 10% (u 0.1..0.2)"]


KEYED_SCENE = """\
image   {{ width 160 height 120 }}
camera  {{ {camera} }}
light   {{ {light} }}
animate {{ frames 5 }}
solid floor {{ plane {{ size 40 }} }}
model worm  {{ snake {{ length 0.8  radius 0.08 }} }}
path p {{ fractions <0.2, 0.7> <0.8, 0.6> }}
place worm along p {{ {place} }}
"""


def _scene(tmp_path, camera="location <0, 3, -6>", light="location <-10, 14, -8>",
           place="span 0.1 0.3"):
    from scenec.lang.resolve import load_scene

    path = tmp_path / "keyed.place"
    path.write_text(KEYED_SCENE.format(camera=camera, light=light, place=place))
    return load_scene(path)


def test_whole_number_keys_round_to_the_nearest_whole_number_halves_up(tmp_path):
    from scenec.animate.keys import settings_at

    scene = _scene(tmp_path, place="span 0.1 0.3  samples 40 9 at 0, 42 13 at 4  lattice 12 4 2 at 0, "
                   "15 4 2 at 2  springs { neighborhood 2 at 0, 7 at 4  steps 100 at 0, 103 at 2 }")
    (placement,) = scene.placements
    got = [settings_at(placement, k)[1] for k in range(5)]
    # two keys: a straight line, then rounded (40.5 -> 41, 41.5 -> 42, 10.0 -> 10 ...)
    assert [s.samples for s in got] == [(40, 9), (41, 10), (41, 11), (42, 12), (42, 13)]
    assert [s.lattice for s in got] == [(12, 4, 2), (14, 4, 2), (15, 4, 2), (15, 4, 2), (15, 4, 2)]
    assert [s.springs["neighborhood"] for s in got] == [2, 3, 5, 6, 7]  # 3.25, 4.5, 5.75
    assert [s.springs["steps"] for s in got] == [100, 102, 103, 103, 103]  # 101.5 -> 102
    assert all(isinstance(s.samples[0], int) and isinstance(s.springs["steps"], int) for s in got)
    assert [s.springs["stiffness"] for s in got] == [4.0] * 5  # unkeyed: the default holds


def test_vector_keys_interpolate_each_component_as_a_number(tmp_path):
    """A camera's location keyed at 0, 2, 4: x follows the PCHIP through 0, 1, 3 worked by
    hand (Fritsch-Carlson slopes: harmonic mean 2/3 inside, 1/4 and 5/4 at the ends), y the
    straight line 3 -> 5 (two equal steps: PCHIP is linear on collinear data), z holds."""
    from scenec.animate.keys import camera_at, light_at

    scene = _scene(tmp_path, camera="location <0, 3, -6> at 0, <1, 4, -6> at 2, <3, 5, -6> at 4 "
                   "look_at <0, 0, 0>", light="location <-10, 14, -8>  color <1, 1, 1> at 1, "
                   "<0.2, 1, 0.6> at 3")
    named = scene.render_camera
    x = [0.0, 0.3958333333333333, 1.0, 1.8541666666666667, 3.0]
    for k in range(5):
        np.testing.assert_allclose(camera_at(named, k).location, (x[k], 3 + 0.5 * k, -6), atol=1e-12)
    # the scene's camera (the one paths are placed through) is frame 0's
    assert scene.camera.location == (0.0, 3.0, -6.0) and scene.sketch_camera(scene.paths[0]) is scene.camera
    (light,) = scene.lights
    t = np.clip((np.arange(5) - 1) / 2.0, 0, 1)  # held before frame 1 and after frame 3
    for k in range(5):
        np.testing.assert_allclose(light_at(light, k).color, (1 - 0.8 * t[k], 1, 1 - 0.4 * t[k]),
                                   atol=1e-12)
        assert light_at(light, k).location == (-10.0, 14.0, -8.0)


def test_a_keyed_count_places_each_frame_as_a_still_with_the_rounded_count(tmp_path):
    """samples 40 9 at 0, 45 9 at 2: frame 1 casts round(42.5) = 43 rays along the path, and
    its mesh is a still placement's with `samples 43 9`."""
    from scenec.animate.compile import place_frames
    from scenec.compile import compile_scene
    from scenec.lang.resolve import load_scene

    scene = _scene(tmp_path, place="span 0.1 0.3  samples 40 9 at 0, 45 9 at 2  lattice 12 4 2")
    static, frames, _ = place_frames(scene)
    assert static == [None] and [f.report["rays"] for f in frames[0]] == [40 * 9, 43 * 9] + [45 * 9] * 3
    still = tmp_path / "still.place"
    still.write_text(KEYED_SCENE.format(camera="location <0, 3, -6>", light="location <-10, 14, -8>",
                                        place="span 0.1 0.3  samples 43 9  lattice 12 4 2")
                     .replace("animate { frames 5 }", ""))
    want = compile_scene(load_scene(still), tmp_path / "s", still.name).placed[0]
    np.testing.assert_array_equal(frames[0][1].mesh.faces, want.mesh.faces)
    np.testing.assert_allclose(frames[0][1].mesh.vertices, want.mesh.vertices, atol=1e-9)
