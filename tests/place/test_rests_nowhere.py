"""A model held up in the air is a warning, not a silent picture: a placement whose bottom is
nowhere near the terrain (here the contact surface raised 1.5 by hand, as springs holding a strip
up over a silhouette would) says so, with the median gap it measured; one on the floor does not."""

from __future__ import annotations

import numpy as np

from scenec.place import stage
from tests.place.test_placement import TOP_DOWN, _compile


def test_a_model_in_the_air_is_reported(tmp_path, monkeypatch):
    real = stage._contact_surface

    def lifted(*args, **kwargs):  # the contact surface 3 heights above the floor
        surface = real(*args, **kwargs)
        surface.ctrl = surface.ctrl + np.array([0.0, 1.5, 0.0])
        return surface

    monkeypatch.setattr(stage, "_contact_surface", lifted)
    result = _compile(TOP_DOWN + "place brick along line { width 0.75  height 0.5 }\n", tmp_path)
    warning = next(w for w in result.warnings if "rests nowhere" in w.message)
    assert "1.5 above the terrain" in warning.message and warning.loc is not None


def test_a_model_on_the_terrain_is_not(tmp_path):
    result = _compile(TOP_DOWN + "place brick along line { width 0.75  height 0.5 }\n", tmp_path)
    assert not any("rests nowhere" in w.message for w in result.warnings)
