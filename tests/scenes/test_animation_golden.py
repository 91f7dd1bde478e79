"""Animated scenes (`animate { ... }` in scenes/*.place): `scenec render --frames` renders every
frame, each compared with its golden renders/NAME.fNNN.png, and assembles a GIF and an MP4 of
those frames. Goldens change only with `pytest --update-goldens`."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from scenec.imagecmp import compare, read_pixels, write_failure_images
from scenec.lang.resolve import Overrides, load_scene
from tests.conftest import ROOT
from tests.helpers import run_cli
from tests.scenes.test_golden import FAILURES, GOLDEN_SIZE, SCENES

ANIMATED = [p for p in SCENES if load_scene(p, Overrides(*GOLDEN_SIZE)).animation is not None]


def test_there_is_an_animated_example():
    assert ANIMATED


@pytest.mark.povray
@pytest.mark.parametrize("scene_path", ANIMATED, ids=[p.stem for p in ANIMATED])
def test_frames_match_goldens_and_make_a_gif_and_mp4(scene_path, tmp_path, capsys, update_goldens):
    import imageio.v3 as iio

    name = scene_path.stem
    frames = load_scene(scene_path).animation.frames
    code, out, err = run_cli(capsys, "render", scene_path, "--frames", "--width", GOLDEN_SIZE[0],
                             "--height", GOLDEN_SIZE[1], "--outdir", tmp_path / "b",
                             "-o", tmp_path / f"{name}.gif", "--jobs", 2)
    assert code == 0, err
    assert f"rendered {frames} frames" in out
    assert "\r" not in err  # progress is drawn only on a terminal
    pngs = [tmp_path / "b" / f"{name}.f{k:03d}.png" for k in range(frames)]
    failures = []
    for k, png in enumerate(pngs):
        golden = ROOT / "renders" / f"{name}.f{k:03d}.png"
        if update_goldens:
            shutil.copyfile(png, golden)
            continue
        assert golden.exists(), f"no golden {golden}: run pytest --update-goldens and review it"
        outcome = compare(png, golden)
        if not outcome.ok:
            paths = write_failure_images(png, golden, FAILURES, f"{name}.f{k:03d}")
            failures.append(f"frame {k}: {outcome.reason}\n" + "\n".join(f"  {p}" for p in paths))
    assert not failures, "\n".join(failures)
    pixels = [read_pixels(p)[..., :3] for p in pngs]
    assert any(not np.array_equal(pixels[0], p) for p in pixels[1:]), "nothing moves"
    gif = iio.imread(tmp_path / f"{name}.gif", index=None)
    assert gif.shape[:3] == (frames, GOLDEN_SIZE[1], GOLDEN_SIZE[0])
    for k in range(frames):  # a GIF holds 256 colours: close to the PNG, not equal
        assert np.abs(gif[k][..., :3] / 255.0 - pixels[k]).mean() < 0.02
    mp4 = tmp_path / f"{name}.mp4"
    assert mp4.exists()
    import imageio.v2 as iio2

    with iio2.get_reader(mp4) as reader:
        assert reader.get_meta_data()["fps"] == pytest.approx(load_scene(scene_path).animation.fps)
        assert sum(1 for _ in reader) == frames


def test_frames_of_a_still_scene_is_a_usage_error(tmp_path, capsys):
    code, _, err = run_cli(capsys, "render", ROOT / "scenes" / "primitives.place", "--frames",
                           "--outdir", tmp_path / "b")
    assert code == 2 and "no `animate { frames N }` block" in err and "Traceback" not in err
