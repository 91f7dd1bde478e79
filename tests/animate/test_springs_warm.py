"""Springs in an animation (issue 14): each frame starts from the previous frame's rest state.
Against the cold start (each frame from the lowest of the taut string and the rigid plank, as a
still compiles) on the bridge scene with its height keyed, so that every frame relaxes a
different surface: the warm sequence relaxes every frame, in no more solver iterations, and a
frame whose surface did not change gives the same rest state as the cold start (the warm start
only chooses where to begin)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenec.animate.compile import place_frames
from scenec.lang.resolve import Overrides, load_scene

ROOT = Path(__file__).resolve().parents[2]


def _scene(tmp_path, keys: str):
    text = (ROOT / "scenes" / "snake_bridge.place").read_text()
    text = text.replace("span 0 0.5 at 0, 0.5 1 at 3", f"span 0 0.5 at 0, 0.5 1 at 3\n  {keys}")
    path = tmp_path / "bridge.place"
    path.write_text(text)
    return load_scene(path, Overrides(160, 120))


def test_warm_started_frames_relax_every_frame_in_fewer_iterations(tmp_path):
    scene = _scene(tmp_path, "height 0.16 at 0, 0.2 at 3")
    runs = {}
    for warm in (False, True):
        _, placed, _ = place_frames(scene, warm_start=warm)
        runs[warm] = [p.report["springs"] for p in placed[0]]
    assert all(s["converged"] for s in runs[True]), [s["failed"] for s in runs[True]]
    # the bridge's sketch is straight, so a cold frame of this stiff snake starts from the plank
    # already at rest; the previous frame's rest state is taken only where it is lower still
    assert sum(s["iterations"] for s in runs[True]) <= sum(s["iterations"] for s in runs[False])
    # frame 0 has no previous frame: the same start, the same rest state
    assert runs[True][0]["iterations"] == runs[False][0]["iterations"]


def test_a_warm_start_on_an_unchanged_surface_lands_where_the_cold_one_does(tmp_path):
    """Only the span is keyed: the strip is the same every frame, so frame 1 starts at frame 0's
    rest state and stays there; its mesh is frame 0's mesh moved along the same surface, within
    the solver's tolerance of the cold start's."""
    scene = _scene(tmp_path, "")
    meshes = {}
    for warm in (False, True):
        _, placed, _ = place_frames(scene, warm_start=warm)
        meshes[warm] = placed[0][1].mesh.vertices
    assert np.abs(meshes[True] - meshes[False]).max() < 1e-3 * 0.18


def test_a_keyed_stiffness_bridges_the_gap_as_it_stiffens(tmp_path):
    """`springs { stiffness 0.5 at 0, 60 at 3 }` with the span held: every frame is relaxed at
    its own stiffness (the PCHIP values between the keys), and the snake's belly over the gap
    between the jar and the dodecahedron rises as it stiffens, from draped into the gap to
    bridging it (the warm start must not carry frame 0's soft rest state into a stiffer frame)."""
    text = (ROOT / "scenes" / "snake_bridge.place").read_text()
    text = text.replace("span 0 0.5 at 0, 0.5 1 at 3", "span 0.2 0.8")
    text = text.replace("springs { stiffness 60 }", "springs { stiffness 0.5 at 0, 60 at 3 }")
    path = tmp_path / "stiffen.place"
    path.write_text(text)
    _, placed, _ = place_frames(load_scene(path, Overrides(160, 120)))
    frames = placed[0]
    stiffness = [p.placement.settings.springs["stiffness"] for p in frames]
    assert stiffness[0] == 0.5 and stiffness[-1] == 60 and stiffness == sorted(stiffness)
    bellies = []
    for p in frames:
        v = p.mesh.vertices
        over = (v[:, 0] > -0.35) & (v[:, 0] < 0.35)  # between the jar (x < -0.4) and the dodecahedron
        bellies.append(float(v[over, 1].min()))
    assert bellies[0] < 0.5 * bellies[-1], bellies  # soft: down in the gap; stiff: across it
    assert bellies == sorted(bellies), bellies
