"""Frames are content-addressed across runs: a second `render --frames` of an unchanged scene
renders nothing, and after an edit only the frames whose inputs changed are rendered again."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from scenec.imagecmp import read_pixels
from tests.animate.test_animation import _write
from tests.helpers import run_cli


@pytest.mark.povray
def test_unchanged_frames_are_not_rendered_again(tmp_path, capsys, rendered):

    def render(snake, *quiet):
        path = _write(tmp_path, "cached", "animate { frames 4 }", snake)
        rendered.clear()
        code, out, err = run_cli(capsys, "render", path, "--frames", "--width", 48, "--height",
                                 36, "--outdir", tmp_path / "b", *quiet)
        assert code == 0, err
        if quiet:  # -q prints nothing but errors
            assert out == "" and err == "", (out, err)
        return sorted(rendered), out, [read_pixels(tmp_path / "b" / f"cached.f{k:03d}.png")
                                       for k in range(4)]

    first, _, pixels = render("span 0.02 0.5 at 0, 0.3 0.8 at 1", "-q")
    assert first == [0, 1, 2, 3]
    again, out, same = render("span 0.02 0.5 at 0, 0.3 0.8 at 1")
    assert again == [] and "4 unchanged since the last run" in out
    assert all(np.array_equal(a, b) for a, b in zip(pixels, same, strict=True))
    # a new second key changes frames 1-3 (they hold it); frame 0 is as before
    edited, out, _ = render("span 0.02 0.5 at 0, 0.4 0.9 at 1")
    assert edited == [1, 2, 3] and "1 unchanged" in out
    # a third key regroups the frames: frame 1 no longer shares its file with 2 and 3, so the
    # dispatcher and that file's header change, but not frame 1's mesh: only 2 and 3 render
    regrouped, out, pixels = render("span 0.02 0.5 at 0, 0.4 0.9 at 1, 0.5 0.95 at 3")
    assert regrouped == [2, 3] and "2 unchanged" in out
    # and the frames kept are the ones a run without the cache renders
    shutil.rmtree(tmp_path / ".b.frames")
    fresh, _, from_scratch = render("span 0.02 0.5 at 0, 0.4 0.9 at 1, 0.5 0.95 at 3")
    assert fresh == [0, 1, 2, 3]
    assert all(np.array_equal(a, b) for a, b in zip(pixels, from_scratch, strict=True))
    cache = tmp_path / ".b.frames"
    assert len(list(cache.glob("*.png"))) == 4  # only the current run's frames are kept
