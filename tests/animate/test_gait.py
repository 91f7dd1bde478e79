"""Two-level locomotion through the whole pipeline (animate/gait.py): a walking ant's feet in
stance stay where they stand on the terrain while its body moves on; a mesh sequence shows the
file of the closed-form index for each frame's distance; bad sequences are located errors."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.animate.compile import place_frames
from scenec.geometry import gaits, shapes
from scenec.lang.errors import SceneError
from scenec.lang.resolve import load_scene
from tests.helpers import run_cli

HEAD = """\
image  { width 160 height 120 }
camera { location <0, 4.5, -6>  look_at <0, 0.2, 0>  angle 50 }
light  { location <-10, 14, -8> }
animate { frames %d }
solid hills { heightfield { size <10, 8>  resolution 48  amplitude 0.5  seed 3 } }
path trail { fractions <0.1, 0.7> <0.4, 0.62> <0.65, 0.6> <0.9, 0.52> }
"""
FRAMES = 7
STRIDE, LENGTH = 0.24, 0.8


def _ant_scene(tmp_path, pattern="tripod"):
    path = tmp_path / "walk.place"
    path.write_text(HEAD % FRAMES + f"""
model ant {{ ant {{ length {LENGTH} }}  gait {{ stride {STRIDE}  lift 0.04  pattern {pattern} }} }}
place ant along trail {{ samples 64 9  lattice 32 4 2  span 0.2 0.3 at 0, 0.26 0.36 at {FRAMES - 1} }}
""")
    return load_scene(path)


def _feet(params):
    """Indices of the six shin caps' centre vertices (the feet) in the rest model's mesh."""
    rest = shapes.ant_mesh(params)
    feet = shapes.ant_legs(params)[2]
    return np.argmin(np.linalg.norm(rest.vertices[None] - feet[:, None], axis=2), axis=1)


@pytest.mark.parametrize("pattern", ["tripod", "wave"])
def test_stance_feet_stay_put_on_the_terrain_while_the_body_moves(tmp_path, pattern):
    scene = _ant_scene(tmp_path, pattern)
    _, frames, _ = place_frames(scene)
    placed = frames[0]
    assert len({id(p) for p in placed}) == FRAMES  # every frame its own pose
    feet = _feet({"length": LENGTH})
    n = len(scene.placements[0].model.mesh.vertices)
    for p in placed:  # refinement appends vertices: the model's own keep their places
        assert len(p.mesh.vertices) >= n
        np.testing.assert_array_equal(p.volume.lattice, placed[0].volume.lattice)
    world = np.array([p.mesh.vertices[feet] for p in placed])  # (frames, 6, 3)
    # the closed form: leg phase = frac(d / stride - offset), d = u0 * L / (u1 - u0)
    box = scene.placements[0].model.box
    length = box[1][0] - box[0][0]
    offsets, duty = gaits.PATTERNS[pattern]
    u0 = np.array([p.span[0] for p in placed])
    d = u0 * length / 0.1
    phase = np.mod(d[:, None] / STRIDE - np.array(offsets), 1.0)
    stance = phase < duty
    still = stance[1:] & stance[:-1] & (phase[1:] > phase[:-1])
    assert still.sum() >= 6  # the test sees feet stand through a step
    step = np.linalg.norm(np.diff(world, axis=0), axis=2)  # (frames - 1, 6)
    # F is the same in every frame (the lattice above), and a standing foot's (u, v, w) differs
    # only by rounding (~1e-16 of u), so its world point agrees to ~1e-12: 1e-9 is generous.
    assert step[still].max() < 1e-9
    body = np.array([p.mesh.vertices[:n].mean(axis=0) for p in placed])
    moved = np.linalg.norm(np.diff(body, axis=0), axis=1)
    assert moved.min() > 0.02  # the body walked on: ~0.06 a frame
    swinging = ~stance[1:] & ~stance[:-1]
    if swinging.any():
        assert step[swinging].min() > 0.02  # a swinging foot travels faster than the body


def test_still_frames_share_a_mesh_and_moving_ones_do_not(tmp_path):
    path = tmp_path / "hold.place"
    path.write_text(HEAD % 4 + f"""
model ant {{ ant {{ length {LENGTH} }}  gait {{ stride {STRIDE} }} }}
place ant along trail {{ samples 64 9  lattice 32 4 2  span 0.2 0.3 at 0, 0.24 0.34 at 2 }}
""")
    _, frames, _ = place_frames(load_scene(path))
    ids = [id(p) for p in frames[0]]
    assert ids[2] == ids[3] and len(set(ids)) == 3  # the span holds after frame 2: so does the pose


def _cube_obj(path, height):
    """A unit-footprint box `height` tall as an OBJ: one file of a mesh sequence."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, height, 0.4))
    box.apply_translation((0.5, height / 2, 0.0))
    box.export(path)


def test_a_mesh_sequence_shows_the_file_for_the_distance(tmp_path):
    heights = [0.3, 0.35, 0.4, 0.45, 0.5]
    for i, h in enumerate(heights):
        _cube_obj(tmp_path / f"walk_{i:02d}.obj", h)
    cycle = 0.7
    path = tmp_path / "seq.place"
    path.write_text(HEAD % 6 + f"""
model walker {{ mesh "walk_%02d.obj"  gait {{ cycle {cycle} }} }}
place walker along trail {{ samples 48 9  lattice 24 4 2  span 0.1 0.25 at 0, 0.4 0.55 at 5
                             refine {{ method off }} }}
""")
    scene = load_scene(path)
    model = scene.placements[0].model
    assert model.box[1][1] == pytest.approx(0.5)  # the box holds every file: the tallest
    _, frames, _ = place_frames(scene)
    for k, placed in enumerate(frames[0]):
        d = placed.span[0] * 1.0 / (placed.span[1] - placed.span[0])  # the box is 1 long
        want = int(np.floor(len(heights) * np.mod(d / cycle, 1.0)))
        got = placed.placement.model.mesh.bounds[1][1]
        assert got == pytest.approx(heights[want]), f"frame {k}: d {d:.3f}"
    shown = {round(p.placement.model.mesh.bounds[1][1], 6) for p in frames[0]}
    assert len(shown) >= 3  # the frames cycle through the files


def test_a_missing_file_of_a_sequence_is_a_located_error(tmp_path, capsys):
    for i in (0, 1, 3):
        _cube_obj(tmp_path / f"step{i}.obj", 0.3)
    path = tmp_path / "gap.place"
    path.write_text(HEAD % 2 + 'model w { mesh "step%d.obj"  gait { cycle 1 } }\n'
                    "place w along trail { }\n")
    with pytest.raises(SceneError) as err:
        load_scene(path)
    text = str(err.value)
    assert "gap.place:7:16" in text and "`step2.obj` of the sequence is missing" in text
    code, _, stderr = run_cli(capsys, "check", path)
    assert code == 1 and "Traceback" not in stderr and "^~~" in stderr


@pytest.mark.parametrize("model", [
    "ant { length 0.8 }  gait { stride 0.5  lift 0.1 }",
    "snake { length 2  radius 0.06 }  gait { wavelength 0.8  amplitude 0.06 }",
    "snake { length 2  radius 0.06 }  scale 0.5  gait { wavelength 0.8  amplitude 0.06  phase 0.3 }",
])
def test_every_pose_fits_the_box_mapped_onto_the_ffd(tmp_path, model):
    """The box (animate/gait.py's envelope) holds the model at any distance, not only at the
    sampled ones: nothing is clipped at the FFD's parametric box, and the body is not rescaled."""
    path = tmp_path / "box.place"
    path.write_text(HEAD % 2 + f"model m {{ {model} }}\nplace m along trail {{ span 0.1 0.3 }}\n")
    placed_model = load_scene(path).placements[0].model
    lo, hi = (np.asarray(b) for b in placed_model.box)
    gait = placed_model.gait
    size = hi - lo
    for d in np.random.default_rng(5).uniform(0.0, 10.0, 40):
        mlo, mhi = gait.pose(d, 30.0).bounds
        assert np.all(mlo >= lo - 1e-3 * size) and np.all(mhi <= hi + 1e-3 * size), d
    if "snake" in model:  # sideways the box is the exact bound: amplitude + the body's half-width
        scale = 0.5 if "scale" in model else 1.0
        assert hi[2] == pytest.approx(scale * (0.06 + 1.4 * 0.06), rel=1e-6)


def test_a_mesh_sequence_needs_a_gait(tmp_path):
    _cube_obj(tmp_path / "w0.obj", 0.3)
    path = tmp_path / "nogait.place"
    path.write_text(HEAD % 2 + 'model w { mesh "w%d.obj" }\nplace w along trail { }\n')
    with pytest.raises(SceneError, match=r"nogait.place:7:16: error: `w%d.obj` is a mesh sequence: "
                       r"the model needs `gait \{ cycle D \}`"):
        load_scene(path)
