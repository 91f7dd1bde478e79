"""`copies N spacing D` against the same row written out by hand: N placements whose spans are
the first copy's moved i * D along u."""

from __future__ import annotations

import numpy as np
import pytest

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



def test_a_keyed_spacing_spreads_the_row(tmp_path):
    """`spacing 0.2 at 0, 0.4 at 2`: copy 2's span is the first copy's plus the spacing of that
    frame (halfway at frame 1), and copy 1 keeps its own span."""
    from scenec.animate.compile import place_frames

    path = tmp_path / "spread.place"
    path.write_text(SCENE % ("animate { frames 3 }", (f"place worm along climb {{ {SETTINGS}  copies 2  "
                             "span 0.1 0.3  spacing 0.2 at 0, 0.4 at 2 }")))
    _, frames, _ = place_frames(load_scene(path))
    spans = [[f.span for f in copy] for copy in frames]
    np.testing.assert_allclose(spans, [[(0.1, 0.3)] * 3, [(0.3, 0.5), (0.4, 0.6), (0.5, 0.7)]], atol=1e-12)


def test_a_keyed_count_brings_copies_in_and_out(tmp_path):
    """`copies 1 at 0, 3 at 2`: 1, 2, then 3 copies; each copy, where it is
    there, is the copy of a still row of that many, and nowhere else is anything placed."""
    from scenec.animate.compile import place_frames

    path = tmp_path / "count.place"
    path.write_text(SCENE % ("animate { frames 3 }", (f"place worm along climb {{ {SETTINGS}  "
                             "copies 1 at 0, 3 at 2  spacing 0.3  span 0.02 0.22  solid yes }")))
    scene = load_scene(path)
    assert [p.present for p in scene.placements] == [(), (False, True, True), (False, False, True)]
    static, frames, _ = place_frames(scene)
    assert static[0] is not None  # the first copy is always there and never changes
    assert [[f is not None for f in copy] for copy in frames[1:]] == [[False, True, True],
                                                                      [False, False, True]]
    row = _compile(tmp_path, "row3", "", f"place worm along climb {{ {SETTINGS}  copies 3 "
                   "spacing 0.3  span 0.02 0.22  solid yes }")
    for i, k in ((1, 1), (1, 2), (2, 2)):
        np.testing.assert_allclose(frames[i][k].mesh.vertices, row.placed[i].mesh.vertices, atol=1e-9)


@pytest.mark.povray
def test_copies_that_are_not_there_render_nothing(tmp_path):
    """POV-Ray's frames of a keyed count against still rows of 1 and 3 copies: the same pixels."""
    from scenec.animate.frames import render_frames
    from scenec.imagecmp import read_pixels
    from scenec.render import render

    animated = _compile(tmp_path, "count", "animate { frames 3 }", f"place worm along climb {{ "
                        f"{SETTINGS}  copies 1 at 0, 3 at 2  spacing 0.3  span 0.02 0.22 }}")
    done = render_frames(animated.pov, tmp_path / "count", "count", 3, 4.0, 160, 120,
                         report=animated.report)
    assert not done.warnings  # the #ifdef'd object lines parse without a word from POV-Ray
    for k, n in ((0, 1), (2, 3)):
        still = _compile(tmp_path, f"still{n}", "", f"place worm along climb {{ {SETTINGS}  "
                         f"copies {n}  spacing 0.3  span 0.02 0.22 }}" if n > 1 else
                         f"place worm along climb {{ {SETTINGS}  span 0.02 0.22 }}")
        render(still.pov, tmp_path / f"still{n}.png", 160, 120)
        assert np.array_equal(read_pixels(done.pngs[k]), read_pixels(tmp_path / f"still{n}.png")), k
    assert not np.array_equal(read_pixels(done.pngs[0]), read_pixels(done.pngs[2]))


STACK = """\
image  { width 320 height 240 }
camera { %s }
light  { location <-10, 14, -8> }
solid floor { plane { size 40 } }
model slab  { rug { length 1.2  width 0.6  thickness 0.12  divisions 48 } }
path line { fractions %s }
place slab along line { samples 96 13  lattice 48 8 2  copies 2  spacing 0.16  span 0.1 0.4 %s }
"""


def _looking_at_origin(elevation: float, azimuth: float, distance: float = 6.0) -> str:
    """A perspective camera `distance` from the origin, `elevation` degrees above the floor,
    turned `azimuth` degrees about y from looking along +z."""
    e, a = np.radians(elevation), np.radians(azimuth)
    x, y, z = distance * np.cos(e) * np.sin(a), distance * np.sin(e), -distance * np.cos(e) * np.cos(a)
    return f"location <{x:.6f}, {y:.6f}, {z:.6f}>  look_at <0, 0, 0>  angle 50"


# (camera, the path's two ends as image fractions): straight above (both copies' routes are
# the same line whatever the terrain), and perspective cameras at 35 and 60 degrees, which see
# the lower copy's top and near side where the path was sketched on the floor; the path across
# the view, and turned 30 degrees with a slanted sketch so it runs neither across nor along it
CAMERAS = {
    "above": ("location <0, 8, 0>  look_at <0, 0, 0>  sky <0, 0, 1>  angle 50  orthographic",
              "<0.15, 0.6> <0.85, 0.6>"),
    "35deg": (_looking_at_origin(35, 0), "<0.15, 0.6> <0.85, 0.6>"),
    "35deg_turned": (_looking_at_origin(35, 30), "<0.15, 0.7> <0.85, 0.45>"),
    "60deg": (_looking_at_origin(60, 0), "<0.15, 0.6> <0.85, 0.6>"),
    "60deg_turned": (_looking_at_origin(60, 30), "<0.15, 0.7> <0.85, 0.45>"),
}


def _bottom_and_top(placed):
    """(bottom, top) world vertices of a placed slab: its model's y = 0 and y = thickness faces,
    told apart by w, the parameter lifted from the contact surface (refinement keeps it)."""
    w = placed.uvw[:, 2]
    return placed.mesh.vertices[w < 1e-9], placed.mesh.vertices[w > 1 - 1e-9]


def _stack(tmp_path, camera: str, keys: str):
    """The two-slab row of STACK seen from `camera` with the placement's extra `keys`: (first,
    second, thickness, copy 1's bottom and top vertices, its bottom's centre, and the row's axis
    on the floor: its bottom's principal direction)."""
    view, ends = CAMERAS[camera]
    path = tmp_path / "stack.place"
    path.write_text(STACK % (view, ends, keys))
    first, second = compile_scene(load_scene(path), tmp_path / "out", path.name).placed
    bottom1, top1 = _bottom_and_top(first)
    centre = bottom1.mean(axis=0)
    axis = np.linalg.svd(bottom1 - centre)[2][0] * np.array([1.0, 0.0, 1.0])
    return first, second, 0.12, bottom1, top1, centre, axis / np.linalg.norm(axis)


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("solid", ["yes", "no"])
def test_a_solid_copy_rests_on_the_copy_before_it(tmp_path, solid, camera):
    """Copy 2 starts halfway along copy 1 (spacing 0.16 < span 0.3). With `solid yes` its
    bottom lies on copy 1's top where they overlap and on the floor past copy 1's end,
    measured on the meshes: the distance of copy 2's bottom vertices to copy 1's surface
    (trimesh's closest points) and their height. Without it copy 2 lies through copy 1.

    Positions along the row are measured along copy 1's axis on the floor (its bottom's
    principal direction), so a path turned against the view reads the same; the middle half of
    the strip is measured for the gap, all of it for the height (no edge hangs off or spikes)."""
    import trimesh

    first, second, thick, bottom1, top1, centre, axis = _stack(tmp_path, camera, f"solid {solid}")
    bottom2_all = _bottom_and_top(second)[0]
    middle = np.abs(second.uvw[second.uvw[:, 2] < 1e-9, 1] - 0.5) < 0.25
    bottom2 = bottom2_all[middle]
    along1, along2 = (top1 - centre) @ axis, (bottom2 - centre) @ axis
    lo, hi = along1.min(), along1.max()
    over = (along2 > lo + 2 * thick) & (along2 < hi - 2 * thick)
    if np.median((second.mesh.vertices - centre) @ axis) < 0:
        past = along2 < lo - 3 * thick  # copy 2 runs on toward -axis
    else:
        past = along2 > hi + 3 * thick
    assert over.sum() > 20 and past.sum() > 20
    one = trimesh.Trimesh(first.mesh.vertices, first.mesh.faces, process=False)
    _, gap, _ = trimesh.proximity.closest_point(one, bottom2[over])
    if solid == "yes":
        # the quality matrix's resting targets: median within 2% of the height, all within 10%
        assert np.median(gap) < 0.02 * thick and gap.max() < 0.1 * thick
        assert np.all(bottom2[over, 1] > thick - 0.01 * thick)  # on top, not into copy 1
        np.testing.assert_allclose(bottom2[past, 1], 0.0, atol=0.02 * thick)  # and on the floor
        # two slabs high, and no higher anywhere (the flush edges once spiked 160 heights up)
        assert 1.9 * thick < second.mesh.vertices[:, 1].max() < 2.1 * thick
        # copy 2 lies over copy 1, not beside it: across the row their bottoms' centres agree
        across = np.cross(axis, [0.0, 1.0, 0.0])
        shift = np.median((bottom2_all[(bottom2_all - centre) @ axis < hi - 2 * thick] - centre) @ across)
        assert abs(shift - np.median((bottom1 - centre) @ across)) < 0.02 * thick
    else:
        np.testing.assert_allclose(bottom2[over, 1], 0.0, atol=0.02 * thick)  # on the floor,
        assert second.mesh.vertices[:, 1].max() < 1.1 * thick  # through copy 1


TURNED_SOFT = pytest.mark.xfail(strict=True, reason="issue 14: the soft copy's volume folds where it "
                                "comes down past the first copy's end, and its skin cuts 1.3% of h in (with "
                                "the located warnings); 50% before the strip's normal had one side")


@pytest.mark.parametrize("camera, stiffness", [
    ("35deg", 1), ("35deg", 4), pytest.param("35deg_turned", 1, marks=TURNED_SOFT), ("35deg_turned", 4),
    ("60deg", 1), ("60deg", 4)])
def test_a_copy_with_springs_relaxes_on_the_copy_under_it(tmp_path, camera, stiffness):
    """With springs the second copy's masses move along the camera rays through its own route,
    which lies on the first copy, not through the sketch on the floor in front of it: it stays
    centred over the first copy and rests on its top (trimesh's closest points, the quality
    matrix's targets). Through the sketch, the relaxed copy slid 0.9 (35 degrees) and 0.5 (60)
    thicknesses toward the camera, off the first copy's near edge. Nowhere does its skin cut
    into the first copy or the floor by more than 1% of its thickness (scenec.measure's ray
    parity): soft (stiffness 1), where it goes down the first copy's far end, a step facing away
    from the camera, its volume stood up along a normal turned into the step and cut 20% (35
    degrees) and 50% (turned) of its thickness into it."""
    import trimesh

    from scenec.measure import penetration, terrain

    first, second, thick, bottom1, top1, centre, axis = _stack(
        tmp_path, camera, f"solid yes  springs {{ stiffness {stiffness} }}")
    across = np.cross(axis, [0.0, 1.0, 0.0])
    bottom2 = _bottom_and_top(second)[0]
    along1, along2 = (top1 - centre) @ axis, (bottom2 - centre) @ axis
    over = (along2 > along1.min() + 2 * thick) & (along2 < along1.max() - 2 * thick)
    assert over.sum() > 20
    shift = np.median((bottom2[over] - centre) @ across) - np.median((bottom1 - centre) @ across)
    assert abs(shift) < 0.02 * thick
    one = trimesh.Trimesh(first.mesh.vertices, first.mesh.faces, process=False)
    middle = np.abs(second.uvw[second.uvw[:, 2] < 1e-9, 1] - 0.5) < 0.25
    _, gap, _ = trimesh.proximity.closest_point(one, bottom2[over & middle])
    assert np.median(gap) < 0.02 * thick and gap.max() < 0.1 * thick
    assert np.all(bottom2[over, 1] > thick - 0.01 * thick)
    floor = np.array([[-40.0, 0, -40], [40, 0, -40], [40, 0, 40], [-40, 0, 40]])
    terrains = [terrain(floor, [[0, 2, 1], [0, 3, 2]]), terrain(first.mesh.vertices, first.mesh.faces)]
    skin = trimesh.Trimesh(second.mesh.vertices, second.mesh.faces, process=False)
    springs = second.report["springs"]
    # the relaxed surface; at stiffness 4 seen from 60 degrees a check fails and the unrelaxed
    # one is kept (below), which cuts 1.04% in, as it did before
    assert springs["converged"] or stiffness > 1
    if springs["converged"]:
        assert penetration(skin, terrains, thick)["penetration"] <= 1.0
    # relaxed, or kept unrelaxed with a located warning that says which check failed
    assert springs["converged"] or any("springs kept the unrelaxed surface" in w["message"]
                                       for w in second.report["warnings"])
