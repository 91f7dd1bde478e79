"""Refinement's triangle cap from the memory budget (lang/limits.refine_cap, issue 11).

The cap a scene's budget leaves a placement is computed here by hand from the documented
estimate (README: the memory budget), and the capped refinement is held to the uncapped one
stopped after the same number of rounds: the cap stops it before the round that would pass it,
never in the middle of one, and never later.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from scenec.lang import limits
from scenec.lang.resolve import Overrides, load_scene
from scenec.place.refine import RefineOptions, refine_mesh
from tests.helpers import run_cli
from tests.place.test_refine import bending_volume, placed

MIB = 1 << 20
PER = limits.BYTES_PER_REFINED_TRIANGLE  # refinement's bytes per triangle it adds


@pytest.mark.parametrize("method", ["maxerror", "midpoint"])
def test_the_cap_stops_before_the_round_that_would_pass_it(method):
    volume, tolerance = bending_volume(), 0.002
    model, uvw = placed("box")
    counts = []
    k = 0
    while True:  # the uncapped refinement, stopped after k rounds, for k = 0, 1, ...
        mesh, _, report = refine_mesh(volume, model, uvw,
                                      RefineOptions(tolerance, method, max_rounds=k))
        counts.append((len(mesh.faces), mesh))
        if report["converged"] or k > 12:
            break
        k += 1
    assert len(counts) >= 4 and counts[-1][0] > 8 * counts[0][0]
    for r in range(1, len(counts) - 1):
        below, at = counts[r][0], counts[r + 1][0]
        for cap in (below, at - 1):  # room for round r's result, not r + 1's
            mesh, _, report = refine_mesh(volume, model, uvw,
                                          RefineOptions(tolerance, method, max_triangles=cap))
            assert report["rounds"] == r and report["stopped_by"] == "triangles"
            assert not report["converged"] and report["max_triangles"] == cap
            assert len(mesh.faces) == below <= cap
            np.testing.assert_array_equal(mesh.faces, counts[r][1].faces)
            np.testing.assert_array_equal(mesh.vertices, counts[r][1].vertices)
        # a cap that round r + 1's result meets exactly lets that round run
        _, _, report = refine_mesh(volume, model, uvw,
                                   RefineOptions(tolerance, method, max_triangles=at))
        assert report["rounds"] > r and report["triangles_out"] >= at


def test_no_room_at_all_leaves_the_model_as_it_is():
    volume = bending_volume()
    model, uvw = placed("box")
    mesh, _, report = refine_mesh(volume, model, uvw,
                                  RefineOptions(0.002, max_triangles=len(model.faces)))
    assert report["rounds"] == 0 and report["stopped_by"] == "triangles"
    np.testing.assert_array_equal(mesh.faces, model.faces)


SCENE = """\
image  {{ width 160 height 120 }}
camera {{ location <0, 4, -8>  look_at <0, 0, 0>  angle 50 }}
light  {{ location <-5, 9, -5> }}
solid floor {{ plane {{ size 40  divisions 1 }} }}
solid hump {{ cylinder {{ base <0, -1.2, -3>  cap <0, -1.2, 3>  radius 1.5  segments 48 }} }}
model car {{ box {{ corner1 <0, 0, 0>  corner2 <2.5, 0.8, 1> }} }}
path line {{ fractions <0.25, 0.55> <0.75, 0.55> }}
place car along line {{ samples 48 9  lattice 10 4 2  refine {{ tolerance 0.0005 }} }}
{more}"""
SECOND = ("path far { fractions <0.25, 0.7> <0.75, 0.7> }\n"
          "place car along far { samples 48 9  lattice 10 4 2  refine { tolerance 0.0005 } }\n")


def _loaded(placements: int) -> int:
    """The scene's estimate by hand (lang/limits.py's bytes per item; refinement's triangles
    are limits.BYTES_PER_REFINED_TRIANGLE each): the fixed cost, the plane's
    2 triangles and the cylinder's 4 x 48 as solids, the box model as a shape (its estimate:
    100 triangles), and each placement's 48 x 9 rays and the box's 12 triangles as loaded."""
    return (300 * MIB + (2 + 4 * 48) * 320 + 100 * 640
            + placements * (48 * 9 * 200 + 12 * 640))


@pytest.mark.parametrize("placements", [1, 2])
def test_the_budget_left_over_is_the_cap_shared_by_the_refined_placements(tmp_path, placements):
    path = tmp_path / "s.place"
    path.write_text(SCENE.format(more=SECOND if placements == 2 else ""))
    room = 1000  # triangles each placement may add
    memory = _loaded(placements) + placements * room * PER + 17
    scene = load_scene(path, Overrides(memory=memory))
    for p in scene.placements:
        assert p.refine_budget.triangles == 12 + room
        assert p.refine_budget.loaded == _loaded(placements)
        assert p.refine_budget.sharing == placements
    # `refine { method off }` takes no share
    path.write_text(path.read_text().replace("refine { tolerance 0.0005 }", "refine { method off }", 1))
    scene = load_scene(path, Overrides(memory=memory))
    assert scene.placements[0].refine_budget is None
    if placements == 2:
        assert scene.placements[1].refine_budget.triangles == 12 + 2 * room


def test_a_small_budget_caps_refinement_with_a_located_warning(tmp_path, capsys):
    path = tmp_path / "s.place"
    path.write_text(SCENE.format(more=""))
    room = 1000
    memory = _loaded(1) + room * PER
    code, _, err = run_cli(capsys, "compile", path, "-o", tmp_path / "out", "--memory", str(memory))
    assert code == 0
    refined = json.loads((tmp_path / "out" / "report.json").read_text())["placements"][
        "car_along_line"]["refine"]
    assert refined["stopped_by"] == "triangles" and refined["max_triangles"] == 12 + room
    assert refined["triangles_out"] <= 12 + room and not refined["converged"]
    line = SCENE.format(more="").splitlines()[7]
    col = line.index("refine") + 1
    pattern = (rf"s\.place:8:{col}: warning: place `car_along_line`: refinement stopped at "
               rf"{refined['triangles_out']:,} triangles: another round would pass the 1,012 that "
               r"the memory budget \(301 MB\) leaves it; [\d,]+ edges are over the tolerance")
    assert re.search(pattern, err), err
    hint = re.search(r"hint: raise `tolerance`, or the budget: `--memory 1G` leaves it about "
                     r"([\d,]+) triangles", err)
    assert hint and int(hint.group(1).replace(",", "")) == 12 + ((1 << 30) - _loaded(1)) // PER
    # with the budget the hint names, the same placement refines on to its tolerance
    code, _, err = run_cli(capsys, "compile", path, "-o", tmp_path / "more", "--memory", "1G")
    more = json.loads((tmp_path / "more" / "report.json").read_text())["placements"][
        "car_along_line"]["refine"]
    assert code == 0 and more["converged"] and more["triangles_out"] > 12 + room
    assert "refinement stopped" not in err


def test_a_million_triangle_model_fits_the_default_budget(tmp_path, capsys):
    """Refinement's growth is no longer counted up front (it asked 10 GB for 1M triangles)."""
    path = tmp_path / "s.place"
    scene = SCENE.format(more="").replace(
        "box { corner1 <0, 0, 0>  corner2 <2.5, 0.8, 1> }",
        "snake { length 2.5  radius 0.2  rings 5000  segments 100 }")
    path.write_text(scene)
    loaded = load_scene(path).placements[0]  # the default budget: no SceneError
    triangles = len(loaded.model.mesh.faces)
    assert 990_000 <= triangles <= 1_000_000
    # the model counted as a shape (its estimate) and as the placement's, the rest refinement's
    shape = 2 * 5000 * 100
    total = 300 * MIB + (2 + 4 * 48) * 320 + shape * 640 + 48 * 9 * 200 + triangles * 640
    assert loaded.refine_budget.triangles == triangles + (limits.DEFAULT_MEMORY - total) // PER
    # a budget it cannot fit in is refused at its largest part, with the --memory that admits it
    code, _, err = run_cli(capsys, "check", path, "--memory", "1G")
    assert code == 1
    assert re.search(r"s\.place:6:13: error: the scene needs about 1\.48 GB; the memory budget "
                     r"is 1\.00 GB \(`snake` alone needs 610 MB\)", err), err
    assert "`--memory 2G`" in err and "^~~~~" in err
    assert total / (1 << 30) == pytest.approx(1.48, abs=0.005)
