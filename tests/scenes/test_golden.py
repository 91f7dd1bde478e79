"""Every scenes/*.place compiles, POV-Ray parses it cleanly, renders deterministically and
matches its golden renders/NAME.png (thresholds in scenec.imagecmp). Goldens change only with
`pytest --update-goldens`; a mismatch leaves actual/expected/diff images in renders/failures/."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from scenec.compile import compile_scene
from scenec.imagecmp import compare, read_pixels, write_failure_images
from scenec.lang.resolve import Overrides, load_scene
from scenec.render import render
from tests.conftest import ROOT

SCENES = sorted((ROOT / "scenes").glob("*.place"))
GOLDEN_SIZE = (160, 120)
FAILURES = ROOT / "renders" / "failures"


def _compile(scene_path: Path, outdir: Path):
    scene = load_scene(scene_path, Overrides(*GOLDEN_SIZE))
    return scene, compile_scene(scene, outdir, f"scenes/{scene_path.name}")


@pytest.mark.parametrize("scene_path", SCENES, ids=[p.stem for p in SCENES])
def test_compiles_byte_identically(scene_path, tmp_path):
    _, first = _compile(scene_path, tmp_path / "a")
    _, second = _compile(scene_path, tmp_path / "b")
    names = sorted(p.name for p in first.files if p.suffix in (".pov", ".inc"))
    assert names == sorted(p.name for p in second.files if p.suffix in (".pov", ".inc"))
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


@pytest.mark.povray
@pytest.mark.parametrize("scene_path", SCENES, ids=[p.stem for p in SCENES])
def test_povray_parses_without_warnings(scene_path, tmp_path):
    _, result = _compile(scene_path, tmp_path)
    proc = subprocess.run(["povray", f"+I{result.pov.name}", "-F", "+W8", "+H6", "-D", "+WT1",
                           "-A"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Parse Warning" not in proc.stderr and "Possible Parse Error" not in proc.stderr


@pytest.mark.povray
@pytest.mark.parametrize("scene_path", SCENES, ids=[p.stem for p in SCENES])
def test_render_matches_golden(scene_path, tmp_path, update_goldens):
    scene, result = _compile(scene_path, tmp_path)
    first = render(result.pov, tmp_path / "first.png", *GOLDEN_SIZE).png
    second = render(result.pov, tmp_path / "second.png", *GOLDEN_SIZE).png
    assert np.array_equal(read_pixels(first), read_pixels(second)), "render is not deterministic"
    golden = ROOT / "renders" / f"{scene.name}.png"
    if update_goldens:
        golden.parent.mkdir(exist_ok=True)
        shutil.copyfile(first, golden)
        return
    assert golden.exists(), f"no golden {golden}: run pytest --update-goldens and review it"
    outcome = compare(first, golden)
    if not outcome.ok:
        paths = write_failure_images(first, golden, FAILURES, scene.name)
        pytest.fail(f"{scene.name}: {outcome.reason}\n" + "\n".join(f"  {p}" for p in paths))


def test_comparison_detects_a_changed_render(tmp_path):
    """The thresholds catch a small object moving, and accept an identical image."""
    import OpenImageIO as oiio

    base = np.full((120, 160, 3), 0.5, np.float32)
    moved = base.copy()
    base[40:60, 40:60] = 1.0
    moved[40:60, 44:64] = 1.0  # 160 pixels change: 0.8% of the image, but by 0.5
    faint_few, faint_many = base.copy(), base.copy()
    faint_few[:1, :] += 2 / 255  # 0.8% of pixels by 0.008: within the thresholds
    faint_many[:4, :] += 2 / 255  # 3.3% of pixels by 0.008: too many
    paths = []
    for name, pixels in (("a", base), ("b", moved), ("c", faint_few), ("d", faint_many)):
        buf = oiio.ImageBuf(oiio.ImageSpec(160, 120, 3, oiio.UINT8))
        buf.set_pixels(oiio.ROI(), pixels)
        buf.write(str(tmp_path / f"{name}.png"))
        paths.append(tmp_path / f"{name}.png")
    assert compare(paths[0], paths[0]).ok
    outcome = compare(paths[0], paths[1])
    assert not outcome.ok and "differs by 0.498" in outcome.reason
    assert compare(paths[0], paths[2]).ok
    outcome = compare(paths[0], paths[3])
    assert not outcome.ok and "3.33% of pixels" in outcome.reason
    written = write_failure_images(paths[0], paths[1], tmp_path / "fail", "x")
    assert [p.exists() for p in written] == [True, True, True]
    assert read_pixels(written[2]).max() == 1.0
