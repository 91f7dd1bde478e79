"""An animation's frames and copies share a contact surface and volume where nothing they depend
on changes (stage._surface_key): a keyed span or a row of copies without springs makes one; each
frame's mesh is still the one placing that frame alone gives, bit for bit. Springs (warm starts)
and keyed widths make one per frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenec.animate.compile import place_frames
from scenec.animate.keys import at_frame
from scenec.lang.errors import Collector
from scenec.lang.resolve import load_scene
from scenec.place import stage
from scenec.raycast import Raycaster

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def surfaces_made(monkeypatch) -> list[str]:
    """The placement names whose contact surface was computed, in order."""
    made: list[str] = []
    real = stage._contact_surface

    def counting(run, *args, **kwargs):
        made.append(run.placement.name)
        return real(run, *args, **kwargs)

    monkeypatch.setattr(stage, "_contact_surface", counting)
    return made


def _scene(tmp_path, name: str, old: str = "", new: str = ""):
    text = (ROOT / "scenes" / f"{name}.place").read_text()
    assert old in text
    path = tmp_path / f"{name}.place"
    path.write_text(text.replace(old, new))
    return load_scene(path)


def test_copies_and_frames_of_a_keyed_span_share_one_surface(tmp_path, surfaces_made):
    """ant_row: 3 copies x 6 frames, one surface; frames 0 and 5 of two copies against each
    placed alone (its own surface, no sharing): the same vertices, normals and faces."""
    scene = _scene(tmp_path, "ant_row")
    _, frames, _ = place_frames(scene)
    assert len(surfaces_made) == 1
    assert sum(p is not None for row in frames for p in row) == 18
    base = Raycaster([solid.mesh for solid in scene.solids])
    for i in (0, 2):
        placement = scene.placements[i]
        for k in (0, 5):
            alone = stage.place_one(scene.sketch_camera(placement.path), base,
                                    at_frame(placement, k), Collector(), route_raycaster=base)
            shared = frames[i][k]
            assert np.array_equal(alone.mesh.vertices, shared.mesh.vertices)
            assert np.array_equal(alone.mesh.normals, shared.mesh.normals)
            assert np.array_equal(alone.mesh.faces, shared.mesh.faces)
            assert alone.report["contact"] == shared.report["contact"]
            assert alone.report["warnings"] == shared.report["warnings"]
    assert len(surfaces_made) == 1 + 4


@pytest.mark.parametrize("name, old, new", [
    ("snake_bridge", "", ""),  # springs: each frame relaxes from the last one's rest state
    ("car_drive", "lattice 16 4 2", "lattice 16 4 2\n  width 0.5 at 0, 0.7 at 3"),  # a keyed width
])
def test_springs_and_keyed_widths_make_a_surface_per_frame(tmp_path, surfaces_made, name, old, new):
    scene = _scene(tmp_path, name, old, new)
    place_frames(scene)
    assert len(surfaces_made) == scene.animation.frames == 4
