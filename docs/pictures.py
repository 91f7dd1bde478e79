"""Regenerate the README's pictures from the scenes (needs povray):

    .venv/bin/python docs/pictures.py

docs/springs.png   scenes/bridge.place without springs (left) and as written (right)
docs/preview.png   `scenec preview` of scenes/snake_stairs.place next to its render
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


def _render(scene: Path, png: Path, *extra: str) -> np.ndarray:
    subprocess.run(SCENEC + ["render", str(scene), "-o", str(png), "--outdir",
                             str(png.with_suffix("")), "-q", *extra], check=True)
    return read_pixels(png)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        bridge = ROOT / "scenes" / "bridge.place"
        loose = tmp / "bridge.place"
        loose.write_text(re.sub(r"springs \{[^}]*\}", "", bridge.read_text()))
        write_png(ROOT / "docs" / "springs.png", np.concatenate(
            [_render(loose, tmp / "a.png"), _render(bridge, tmp / "b.png")], axis=1))
        snake = ROOT / "scenes" / "snake_stairs.place"
        subprocess.run(SCENEC + ["preview", str(snake), "-o", str(tmp / "p.png"), "-q"], check=True)
        write_png(ROOT / "docs" / "preview.png", np.concatenate(
            [read_pixels(tmp / "p.png"), _render(snake, tmp / "r.png")], axis=1))


if __name__ == "__main__":
    main()
