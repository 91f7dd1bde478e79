"""Regenerate the README's pictures from the scenes (needs povray; a few minutes on 2 cores):

    .venv/bin/python docs/pictures.py                # all of them
    .venv/bin/python docs/pictures.py gallery demo   # only those

demo      docs/demo.png          what `./run demo` renders: DEMO at its own `image` size
gallery   docs/gallery/NAME.png  every scenes/*.place at 640 x 480
springs   docs/springs.png       scenes/bridge.place without springs (left) and as written (right)
preview   docs/preview.png       `scenec preview` of scenes/snake_stairs.place next to its render
animation docs/ant_row.gif       scenes/ant_row.place as 24 frames at 320 x 240 (the same walk, finer)

Every picture is re-encoded from its pixels (docs/ keeps no render date), so a picture whose
pixels did not change keeps its bytes.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from scenec.imagecmp import read_pixels
from scenec.preview import write_png

ROOT = Path(__file__).resolve().parent.parent
SCENEC = [sys.executable, "-m", "scenec"]
DEMO = "scenes/snake_stairs.place"  # the scene `./run demo` renders (keep `run` and the README in step)
GALLERY_SIZE = (640, 480)


def _render(scene: Path, png: Path, *extra: str) -> np.ndarray:
    subprocess.run(SCENEC + ["render", str(scene), "-o", str(png), "--outdir",
                             str(png.with_suffix("")), "-q", *extra], check=True)
    return read_pixels(png)


def demo(tmp: Path) -> None:
    write_png(ROOT / "docs" / "demo.png", _render(ROOT / DEMO, tmp / "demo.png"))


def gallery(tmp: Path) -> None:
    """Every example scene at 640 x 480, antialiased as `scenec render` does (40-80 kB each)."""
    folder = ROOT / "docs" / "gallery"
    folder.mkdir(exist_ok=True)
    scenes = sorted((ROOT / "scenes").glob("*.place"))
    for old in folder.glob("*.png"):  # a scene that is gone takes its picture with it
        if not (ROOT / "scenes" / f"{old.stem}.place").exists():
            old.unlink()
    width, height = GALLERY_SIZE
    for scene in scenes:
        print(f"docs/gallery/{scene.stem}.png", file=sys.stderr)
        pixels = _render(scene, tmp / f"{scene.stem}.png", "--width", str(width),
                         "--height", str(height))
        write_png(folder / f"{scene.stem}.png", pixels)


def springs(tmp: Path) -> None:
    bridge = ROOT / "scenes" / "bridge.place"
    loose = tmp / "bridge.place"
    loose.write_text(re.sub(r"springs \{[^}]*\}", "", bridge.read_text()))
    write_png(ROOT / "docs" / "springs.png", np.concatenate(
        [_render(loose, tmp / "a.png"), _render(bridge, tmp / "b.png")], axis=1))


def preview(tmp: Path) -> None:
    snake = ROOT / "scenes" / "snake_stairs.place"
    subprocess.run(SCENEC + ["preview", str(snake), "-o", str(tmp / "p.png"), "-q"], check=True)
    write_png(ROOT / "docs" / "preview.png", np.concatenate(
        [read_pixels(tmp / "p.png"), _render(snake, tmp / "r.png")], axis=1))


def animation(tmp: Path) -> None:
    """The ant row as 24 frames: its span keyed to move 0.0075 of the path a frame (half the
    scene's step, so a leg cycle takes about 5 frames), rendered with `--frames` to a GIF."""
    ants = ROOT / "scenes" / "ant_row.place"
    text = ants.read_text()
    text = re.sub(r"animate \{[^}]*\}", "animate { frames 24  fps 12 }", text)
    text, n = re.subn(r"span 0\.05 0\.17 at 0, [\d.]+ [\d.]+ at \d+",
                      "span 0.05 0.17 at 0, 0.2225 0.3425 at 23", text)
    assert n == 1, "scenes/ant_row.place's span key changed: update docs/pictures.py"
    scene = tmp / "ant_row.place"
    scene.write_text(text)
    subprocess.run(SCENEC + ["render", str(scene), "--frames", "-o", str(ROOT / "docs" / "ant_row.gif"),
                             "--outdir", str(tmp / "ant_row"), "-q", "--width", "320"], check=True)
    (ROOT / "docs" / "ant_row.mp4").unlink(missing_ok=True)  # the README shows the GIF


PICTURES = {"demo": demo, "gallery": gallery, "springs": springs, "preview": preview,
            "animation": animation}


def main(names: list[str]) -> int:
    unknown = sorted(set(names) - set(PICTURES))
    if unknown:
        print(f"pictures.py: unknown {', '.join(unknown)}; choose from {', '.join(PICTURES)}",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        for name in names or PICTURES:
            PICTURES[name](Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
