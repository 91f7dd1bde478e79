"""`copies N spacing D` against the same row written out by hand: N placements whose spans are
the first copy's moved i * D along u."""

from __future__ import annotations

import numpy as np

from scenec.compile import compile_scene
from scenec.lang.resolve import load_scene

SCENE = """\
image  { width 160 height 120 }
camera { location <-4.2, 3.4, -5.2>  look_at <0.9, 0.55, 0.2>  angle 55 }
light  { location <-10, 14, -8> }
%s
solid floor  { plane { size 80 } }
solid stairs { stairs { steps 5  width 2.4  depth 0.55  rise 0.3 }  translate <-0.2, 0, 0> }
model worm   { snake { length 0.8  radius 0.08 } }
path climb { fractions <0.12, 0.88> <0.3, 0.8> <0.42, 0.66> <0.5, 0.56> <0.58, 0.43> <0.63, 0.36> }
%s
"""
SETTINGS = "samples 48 9  lattice 24 4 2"


def _compile(tmp_path, name, animate, places):
    path = tmp_path / f"{name}.place"
    path.write_text(SCENE % (animate, places))
    return compile_scene(load_scene(path), tmp_path / name, path.name)


def test_copies_are_the_row_written_by_hand(tmp_path):
    row = _compile(tmp_path, "row", "", f"place worm along climb {{ {SETTINGS}  copies 3 spacing 0.3  "
                   "span 0.02 0.22 }")
    by_hand = _compile(tmp_path, "hand", "", "\n".join(
        f"place worm along climb {{ {SETTINGS}  span {0.02 + 0.3 * i!r} {0.22 + 0.3 * i!r} }}"
        for i in range(3)))
    assert [p.placement.name for p in row.placed] == [f"worm_along_climb_c{i}" for i in (1, 2, 3)]
    for ours, want in zip(row.placed, by_hand.placed, strict=True):
        np.testing.assert_array_equal(ours.mesh.faces, want.mesh.faces)
        np.testing.assert_allclose(ours.mesh.vertices, want.mesh.vertices, atol=1e-9)
    starts = [p.mesh.vertices[:, 0].min() for p in row.placed]
    assert starts[0] < starts[1] < starts[2]  # one behind the other, up the stairs (+x)


def test_copies_slide_together_when_the_span_is_keyed(tmp_path):
    from scenec.animate.compile import place_frames

    path = tmp_path / "slide.place"
    path.write_text(SCENE % ("animate { frames 3 }", (f"place worm along climb {{ {SETTINGS}  copies 2  "
                             "span 0.1 0.3 at 0, 0.3 0.5 at 2 }")))
    scene = load_scene(path)
    _, frames, _ = place_frames(scene)
    # copy 2 follows end to end (default spacing: the span's length, 0.2); frame 1 is halfway
    spans = [[f.span for f in copy] for copy in frames]
    np.testing.assert_allclose(spans, [[(0.1, 0.3), (0.2, 0.4), (0.3, 0.5)],
                                       [(0.3, 0.5), (0.4, 0.6), (0.5, 0.7)]], atol=1e-12)
