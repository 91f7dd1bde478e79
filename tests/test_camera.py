"""scenec.camera against POV-Ray 3.7's own renders, plus round trips and validation.

The POV-Ray tests render small emissive spheres at known points with the camera block that
``pov_camera`` writes, then check (1) every blob's centroid against the projected sphere
centre (<= 0.5 px) and (2) the rendered mask pixel for pixel against this module's own rays
through the pixel centres (ray-sphere tests in closed form). (2) is what pins the
pixel-centre convention: a half-pixel shift would flip a whole ring of boundary pixels.
"""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest
from scipy import ndimage

from scenec.camera import Camera
from scenec.emit.pov_camera import pov_camera

POVRAY = shutil.which("povray")
needs_povray = pytest.mark.skipif(POVRAY is None, reason="povray executable not on PATH")

# Target pixels as fractions of the image, kept clear of the borders and of each other.
FRACTIONS = [(fx, fy) for fy in (0.18, 0.5, 0.82) for fx in (0.14, 0.5, 0.86)]
BLOB_RADIUS_PX = 3.5

SETUPS = {
    "plain_4x3": Camera((-1.0, 2.0, -8.0), (0.5, 0.3, 0.0), 55.0, 160, 120),
    "tilted_sky_2x1": Camera(
        (3.0, 1.5, -6.0), (0.0, 0.5, 1.0), 40.0, 200, 100, sky=(0.3, 1.0, 0.1)
    ),
    "wide_90": Camera((0.0, 1.0, -3.0), (0.2, 0.8, 2.0), 90.0, 160, 120),
    "orthographic": Camera(
        (2.0, 4.0, -7.0), (0.0, 0.0, 0.0), 50.0, 160, 120, orthographic=True
    ),
}


def _spheres(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) centres at known depths behind the target pixels and (k,) radii."""
    targets = np.array(FRACTIONS) * [camera.width, camera.height]
    origins, directions = camera.rays(targets)
    _, _, direction = camera.basis()
    view = direction / np.linalg.norm(direction)
    depth = camera.view_distance * np.linspace(0.7, 1.3, len(targets))
    t = depth / (directions @ view)
    centres = origins + t[:, None] * directions
    if camera.orthographic:
        world_per_px = camera.ortho_size[0] / camera.width
        radii = np.full(len(targets), BLOB_RADIUS_PX * world_per_px)
    else:
        focal_px = 0.5 * camera.width / math.tan(math.radians(camera.angle) / 2.0)
        radii = BLOB_RADIUS_PX * depth / focal_px
    return centres, radii


def _render(tmp_path, name: str, camera: Camera, centres, radii) -> np.ndarray:
    """(H, W) float image of the spheres, rendered by POV-Ray without anti-aliasing."""
    import OpenImageIO as oiio

    objects = "".join(
        f"sphere {{ <{c[0]:.9g}, {c[1]:.9g}, {c[2]:.9g}>, {r:.9g} "
        "pigment { color rgb 1 } finish { ambient 1 diffuse 0 } }\n"
        for c, r in zip(centres, radii, strict=True)
    )
    scene = (
        "#version 3.7;\nglobal_settings { assumed_gamma 1.0 }\n"
        "background { color rgb 0 }\n" + pov_camera(camera) + objects
    )
    (tmp_path / f"{name}.pov").write_text(scene)
    command = [
        POVRAY, f"+I{name}.pov", f"+O{name}.png", f"+W{camera.width}", f"+H{camera.height}",
        "-D", "+WT1", "-A", "+FN",
    ]  # fmt: skip
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    image = oiio.ImageBuf(str(tmp_path / f"{name}.png"))
    pixels = image.get_pixels(oiio.FLOAT)
    assert pixels.shape == (camera.height, camera.width, 3)
    return pixels[..., 0]


def _ray_mask(camera: Camera, centres, radii) -> np.ndarray:
    """(H, W) bool: our ray through each pixel centre hits one of the spheres."""
    origins, directions = camera.rays(camera.pixel_grid())
    hit = np.zeros(len(origins), dtype=bool)
    for centre, radius in zip(centres, radii, strict=True):  # over a few spheres
        relative = centre - origins
        along = np.einsum("ij,ij->i", relative, directions)
        miss_sqr = np.einsum("ij,ij->i", relative, relative) - along**2
        hit |= (miss_sqr <= radius**2) & (along > 0)
    return hit.reshape(camera.height, camera.width)


def _centroids(image: np.ndarray) -> np.ndarray:
    """(k, 2) intensity-weighted blob centroids in continuous pixel coordinates."""
    labels, count = ndimage.label(image > 0.5)
    rows_cols = np.array(ndimage.center_of_mass(image, labels, range(1, count + 1)))
    return rows_cols[:, ::-1] + 0.5


@needs_povray
@pytest.mark.povray
@pytest.mark.parametrize("name", sorted(SETUPS))
def test_projection_matches_povray_render(tmp_path, name):
    camera = SETUPS[name]
    centres, radii = _spheres(camera)
    image = _render(tmp_path, name, camera, centres, radii)

    projected, depth = camera.project(centres)
    assert np.all(depth > 0)
    found = _centroids(image)
    assert len(found) == len(centres), f"expected {len(centres)} blobs, found {len(found)}"
    distance = np.linalg.norm(projected[:, None, :] - found[None, :, :], axis=2)
    nearest = distance.argmin(axis=1)
    assert len(set(nearest.tolist())) == len(centres), "blobs do not match spheres 1:1"
    errors = distance[np.arange(len(centres)), nearest]
    print(f"{name}: centroid vs projected max {errors.max():.3f} px, mean {errors.mean():.3f}")
    assert errors.max() <= 0.5

    mask = _ray_mask(camera, centres, radii)
    lit = image > 0.5
    mismatched = int(np.count_nonzero(mask != lit))
    print(f"{name}: {mismatched} of {int(lit.sum())} lit pixels differ from our rays")
    assert mismatched <= 1  # 0 seen; allow one tangent-ray rounding flip


@needs_povray
@pytest.mark.povray
def test_half_pixel_shift_would_be_detected(tmp_path):
    """The mask comparison tells pixel centres from pixel corners (i, j)."""
    camera = SETUPS["plain_4x3"]
    centres, radii = _spheres(camera)
    lit = _render(tmp_path, "shift", camera, centres, radii) > 0.5
    origins, directions = camera.rays(camera.pixel_grid() - 0.5)  # corners instead
    shifted = np.zeros(len(origins), dtype=bool)
    for centre, radius in zip(centres, radii, strict=True):
        relative = centre - origins
        along = np.einsum("ij,ij->i", relative, directions)
        shifted |= np.einsum("ij,ij->i", relative, relative) - along**2 <= radius**2
    assert np.count_nonzero(shifted.reshape(lit.shape) != lit) > 5 * len(centres)


@pytest.mark.parametrize("name", sorted(SETUPS))
def test_rays_and_project_round_trip(name):
    camera = SETUPS[name]
    rng = np.random.default_rng(7)
    pixels = rng.uniform([0, 0], [camera.width, camera.height], size=(500, 2))
    origins, directions = camera.rays(pixels)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=1e-12)
    t = rng.uniform(0.5, 20.0, size=(500, 1))
    back, depth = camera.project(origins + t * directions)
    np.testing.assert_allclose(back, pixels, atol=1e-9)
    assert np.all(depth > 0)


@pytest.mark.parametrize("name", sorted(SETUPS))
def test_ray_through_projected_pixel_passes_through_point(name):
    camera = SETUPS[name]
    rng = np.random.default_rng(11)
    points = np.asarray(camera.look_at) + rng.normal(scale=1.5, size=(300, 3))
    pixels, depth = camera.project(points)
    keep = depth > 0
    origins, directions = camera.rays(pixels[keep])
    relative = points[keep] - origins
    along = np.einsum("ij,ij->i", relative, directions)
    off_ray = relative - along[:, None] * directions
    np.testing.assert_allclose(np.linalg.norm(off_ray, axis=1), 0.0, atol=1e-9)
    assert np.all(along > 0)


def test_basis_lengths_and_orientation():
    camera = Camera((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), 60.0, 640, 480)
    right, up, direction = camera.basis()
    np.testing.assert_allclose(right, [640 / 480, 0, 0], atol=1e-15)
    np.testing.assert_allclose(up, [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(direction, [0, 0, 0.5 * (4 / 3) / math.tan(math.pi / 6)])
    # Left-handed: x right, y up, z into the screen; the top-left pixel looks up-left.
    _, corner = camera.rays(np.array([[0.0, 0.0]]))
    assert corner[0, 0] < 0 and corner[0, 1] > 0 and corner[0, 2] > 0


def test_horizontal_field_of_view_is_angle():
    camera = Camera((1.0, 2.0, 3.0), (4.0, 0.0, 8.0), 72.0, 300, 100, sky=(0.2, 1.0, 0.0))
    _, edges = camera.rays(np.array([[0.0, 50.0], [300.0, 50.0]]))
    assert math.degrees(math.acos(edges[0] @ edges[1])) == pytest.approx(72.0, abs=1e-9)


def test_orthographic_view_area_and_parallel_rays():
    camera = Camera((0.0, 0.0, -4.0), (0.0, 0.0, 0.0), 90.0, 200, 100, orthographic=True)
    assert camera.ortho_size == pytest.approx((8.0, 4.0))
    origins, directions = camera.rays(np.array([[0.0, 0.0], [200.0, 100.0]]))
    np.testing.assert_allclose(directions, [[0, 0, 1], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(origins, [[-4, 2, -4], [4, -2, -4]], atol=1e-12)


def test_pixel_grid_is_row_major_centres():
    grid = Camera((0, 0, -1), (0, 0, 0), 50, 3, 2).pixel_grid()
    np.testing.assert_array_equal(
        grid, [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 1.5], [1.5, 1.5], [2.5, 1.5]]
    )


def test_points_behind_camera_get_nan_pixels():
    camera = Camera((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 60.0, 64, 48)
    pixels, depth = camera.project(np.array([[0.0, 0.0, -2.0], [0.3, 0.1, 2.0]]))
    assert np.all(np.isnan(pixels[0])) and depth[0] == pytest.approx(-2.0)
    assert np.all(np.isfinite(pixels[1])) and depth[1] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"angle": 0.0},
        {"angle": 180.0},
        {"angle": float("nan")},
        {"look_at": (0.0, 0.0, -5.0)},
        {"sky": (0.0, 0.0, 1.0)},
        {"sky": (0.0, 0.0, 0.0)},
        {"width": 0},
        {"height": -3},
        {"width": 10.5},
    ],
)
def test_invalid_cameras_raise(kwargs):
    base = {"location": (0.0, 0.0, -5.0), "look_at": (0.0, 0.0, 0.0), "angle": 60.0,
            "width": 64, "height": 48}  # fmt: skip
    with pytest.raises(ValueError):
        Camera(**{**base, **kwargs})


def test_pov_camera_block_text():
    text = pov_camera(Camera((1, 2, -3), (0, 0.5, 0), 55, 640, 480, sky=(0.3, 1, 0.1)))
    assert text == (
        "camera {\n  perspective\n  location <1, 2, -3>\n  right x*1.33333333\n  up y\n"
        "  sky <0.3, 1, 0.1>\n  angle 55\n  look_at <0, 0.5, 0>\n}\n"
    )
    ortho = pov_camera(Camera((0, 0, -4), (0, 0, 0), 90, 200, 100, orthographic=True))
    assert "orthographic" in ortho and "right x*8\n" in ortho and "up y*4\n" in ortho
    assert "angle" not in ortho


SKETCHED_ON_A_MAP = """
image  { width 200 height 100 }
camera front { location <-3, 4, -7>  look_at <0, 0, 0>  angle 50 }
camera map   { location <0, 10, 0>  look_at <0, 0, 0>  sky <0, 0, 1>  angle 60  orthographic }
light  { location <-5, 8, -5> }
solid floor { plane { size 30 } }
model worm  { snake { length 3  radius 0.1 } }
path p { camera map  fractions <0.3, 0.3> <0.5, 0.5> <0.7, 0.6> }
place worm along p { samples 64 9 }
"""


def _map_to_world(fractions: np.ndarray) -> np.ndarray:
    """Closed form for the map camera: orthographic, straight down, image up = +z, 2:1. Its
    image is 2 * 10 * tan(30 deg) wide at the look_at plane, half that high."""
    width = 2.0 * 10.0 * math.tan(math.radians(30.0))
    x = (fractions[:, 0] - 0.5) * width
    z = (0.5 - fractions[:, 1]) * width / 2.0
    return np.stack([x, z], axis=1)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("nkd,kd->nk", points[:, None] - a, ab) / (ab * ab).sum(1), 0, 1)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - closest, axis=2).min(axis=1)


@pytest.mark.parametrize("render_camera", ["front", "map"])
def test_a_path_is_placed_through_the_camera_it_was_sketched_in(tmp_path, render_camera):
    """The snake lies under the map's path in world x, z (closed form, not Camera), whichever
    camera renders; read through the front camera the same fractions land elsewhere."""
    from scenec.lang.resolve import Overrides, load_scene
    from scenec.place.stage import run_placements

    path = tmp_path / "s.place"
    path.write_text(SKETCHED_ON_A_MAP)
    scene = load_scene(path, Overrides(camera=render_camera))
    (placed,), _ = run_placements(scene)
    xz = placed.mesh.vertices[:, [0, 2]]
    polyline = _map_to_world(np.array([[0.3, 0.3], [0.5, 0.5], [0.7, 0.6]]))
    # within the snake's radius (0.1) of the sketched route (the fitted curve bows a little
    # off the polyline through its three points) and lying on the floor
    assert _distance_to_polyline(xz, polyline).max() < 0.2
    assert placed.mesh.vertices[:, 1].min() > -0.01
    front = scene.cameras[0].camera
    origins, dirs = front.rays(np.array([[0.3, 0.3], [0.5, 0.5], [0.7, 0.6]]) * [200, 100])
    on_floor = origins + dirs * (-origins[:, 1] / dirs[:, 1])[:, None]
    assert _distance_to_polyline(on_floor[:, [0, 2]], polyline).max() > 1.0
