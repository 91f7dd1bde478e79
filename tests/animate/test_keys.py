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
