"""`scenec preview` and `scenec export`: pixel alignment with POV-Ray's own render, overlays,
and exported meshes that load back."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.imagecmp import read_pixels
from tests.helpers import run_cli

SCENE = """
image  { width 160 height 120 }
camera { location <1, 3, -6>  look_at <0, 0.5, 0>  angle 50 }
light  { location <-5, 9, -5> }
background <0, 0, 0>
solid floor { plane { size 6 } pigment <0.9, 0.9, 0.9> }
solid pot { teapot { size 1.2 } pigment <0.9, 0.9, 0.9> }
model worm { snake { length 2  radius 0.1 } pigment <0.9, 0.9, 0.9> }
path p { fractions <0.15, 0.85> <0.5, 0.75> <0.85, 0.8> }
place worm along p { }
"""


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "s.place"
    path.write_text(SCENE)
    return path


@pytest.mark.povray
def test_preview_is_pixel_aligned_with_povray(scene, tmp_path, capsys):
    render_png, preview_png = tmp_path / "r.png", tmp_path / "p.png"
    no_overlay = tmp_path / "plain.place"
    no_overlay.write_text(SCENE.replace("place worm along p { }", ""))
    assert run_cli(capsys, "render", no_overlay, "-o", render_png, "--outdir", tmp_path / "b",
                   "--no-antialias")[0] == 0
    assert run_cli(capsys, "preview", no_overlay, "-o", preview_png)[0] == 0
    rendered = read_pixels(render_png).max(axis=2) > 0.02
    previewed = read_pixels(preview_png).max(axis=2) > 0.02
    assert rendered.shape == previewed.shape == (120, 160)
    disagree = rendered != previewed
    assert disagree.sum() <= 0.01 * rendered.size, disagree.sum()
    assert (rendered & previewed).sum() / (rendered | previewed).sum() > 0.98


def test_preview_overlays_path_hits_and_net(scene, tmp_path, capsys):
    png = tmp_path / "p.png"
    code, out, err = run_cli(capsys, "preview", scene, "-o", png)
    assert code == 0, err
    pixels = read_pixels(png)
    yellow = (pixels[..., 0] > 0.9) & (pixels[..., 1] > 0.8) & (pixels[..., 2] < 0.3)
    green = (pixels[..., 1] > 0.85) & (pixels[..., 0] < 0.2) & (pixels[..., 2] < 0.3)
    cyan = (pixels[..., 2] > 0.95) & (pixels[..., 1] > 0.85) & (pixels[..., 0] < 0.3)
    # the path's first point is at 15% / 85% of the image
    assert yellow[100:104, 22:26].any()
    assert green.sum() > 50 and cyan.sum() > 50
    assert not yellow[:40].any()  # nothing drawn far from the path


def test_export_obj_loads_back(scene, tmp_path, capsys):
    import trimesh

    code, out, err = run_cli(capsys, "export", scene, "--format", "obj", "-o", tmp_path / "x")
    assert code == 0, err
    mesh = trimesh.load(tmp_path / "x" / "worm_along_p.obj", force="mesh", process=False)
    code, _, _ = run_cli(capsys, "compile", scene, "-o", tmp_path / "c", "--export-ffd")
    data = np.load(tmp_path / "c" / "worm_along_p.ffd.npz")
    assert len(mesh.faces) == len(data["faces"])
    # welded, and mirrored into a right-handed frame: the placed mesh's distinct positions
    # with z negated
    placed = np.unique(data["vertices"][data["faces"]].reshape(-1, 3), axis=0) * [1, 1, -1]
    exported = np.unique(mesh.vertices, axis=0)
    assert exported.shape == placed.shape
    from scipy.spatial import cKDTree

    assert cKDTree(placed).query(exported)[0].max() < 1e-6  # OBJ keeps 8 decimals


def test_preview_at_another_size_scales_the_overlays(scene, tmp_path, capsys):
    """The scene is sketched at 160x120; a 320x240 preview draws the path at twice the pixels."""
    png = tmp_path / "p.png"
    code, _, err = run_cli(capsys, "preview", scene, "-o", png, "--width", "320")
    assert code == 0, err
    pixels = read_pixels(png)
    assert pixels.shape == (240, 320, 3)
    yellow = (pixels[..., 0] > 0.9) & (pixels[..., 1] > 0.8) & (pixels[..., 2] < 0.3)
    assert yellow[202:206, 46:50].any()  # the first point, 15% / 85% of the image
    assert not yellow[:80].any()
