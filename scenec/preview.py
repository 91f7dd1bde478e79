"""`scenec preview`: the camera's view drawn with Embree (no POV-Ray), pixel-aligned with the
render, with each placement's construction drawn over it: the sketched path C(u) (yellow), the
offset curves C±(u) (cyan), the ray hits (green dots; misses red) and the contact layer of the
lattice, P_ij0, as a net (white) and the knot cells where the volume folds (det J certified of
the wrong sign somewhere in the cell, spline.jacobian) filled dark red on their bottom face, F(u, v, 0).
The quick way to see where a path falls before a long render.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .camera import Camera
from .ir import Scene
from .raycast import Raycaster

YELLOW, CYAN, GREEN, RED, WHITE = (1, 0.9, 0.1), (0.2, 0.9, 1), (0.1, 0.9, 0.2), (1, 0.15, 0.1), (1, 1, 1)
FOLD = (0.85, 0.0, 0.0)


def view_camera(scene: Scene) -> Camera:
    """The rendering camera at the render size (placement works in the `image` size)."""
    return replace(scene.camera, width=scene.width, height=scene.height)


def shade(scene: Scene, meshes: list, colours: list) -> np.ndarray:
    """(H, W, 3) float image: Lambert shading from the scene's lights, no shadows."""
    cam = view_camera(scene)
    origins, directions = cam.rays(cam.pixel_grid())
    hits = Raycaster(meshes).first_hits(origins, directions)
    image = np.tile(np.asarray(scene.background, float), (len(origins), 1))
    hit = hits.hit
    if hit.any():
        base = np.asarray(colours, float)[hits.mesh[hit]]
        light = np.full(hit.sum(), 0.2)
        for lamp in scene.lights:  # a loop over the few lights
            to_light = np.asarray(lamp.location) - hits.points[hit]
            to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
            lambert = np.clip(np.einsum("ij,ij->i", hits.normals[hit], to_light), 0, None)
            light = light + 0.8 * lambert * np.mean(lamp.color)
        image[hit] = np.clip(base * light[:, None], 0, 1)
    # POV-Ray's PNGs are sRGB-encoded (assumed_gamma 1.0); encode likewise so colours match
    return (image ** (1 / 2.2)).reshape(cam.height, cam.width, 3)


def draw_polyline(image: np.ndarray, pixels: np.ndarray, colour) -> None:
    """Draw connected (n, 2) continuous pixel points, half-pixel steps, clipped to the image."""
    pixels = pixels[np.isfinite(pixels).all(axis=1)]  # points behind the camera
    if len(pixels) < 2:
        return
    seg = np.diff(pixels, axis=0)
    steps = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) * 2).astype(int))
    first = np.repeat(np.cumsum(steps) - steps, steps)  # index of each segment's first step
    t = (np.arange(steps.sum()) - first) / np.repeat(steps, steps)
    start = np.repeat(pixels[:-1], steps, axis=0)
    points = np.concatenate([start + t[:, None] * np.repeat(seg, steps, axis=0), pixels[-1:]])
    draw_dots(image, points, colour, radius=0)


def draw_dots(image: np.ndarray, pixels: np.ndarray, colour, radius: int = 1) -> None:
    h, w, _ = image.shape
    pixels = pixels[np.isfinite(pixels).all(axis=1)]
    base = np.floor(pixels).astype(int)
    offsets = np.array([(dx, dy) for dx in range(-radius, radius + 1)
                        for dy in range(-radius, radius + 1)])
    cells = (base[:, None, :] + offsets[None]).reshape(-1, 2)
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < w) & (cells[:, 1] >= 0) & (cells[:, 1] < h)
    image[cells[ok, 1], cells[ok, 0]] = colour


def draw_folds(image: np.ndarray, camera, volume, span: tuple[float, float], n: int = 16) -> int:
    """Fill the bottom face F(u, v, 0) of every folded knot cell over the span with FOLD, from
    n x n samples per cell (vectorised over cells). Returns the number of folded cells drawn."""
    from .spline.jacobian import FOLDED, certify_det_jacobian

    bounds = certify_det_jacobian(volume)
    box = bounds.box[(bounds.status == FOLDED) & (bounds.box[:, 1, 0] > span[0])
                     & (bounds.box[:, 0, 0] < span[1])]
    if not len(box):
        return 0
    t = np.linspace(0.0, 1.0, n)
    a, b = np.meshgrid(t, t, indexing="ij")
    u = box[:, 0, 0, None] + a.ravel() * (box[:, 1, 0] - box[:, 0, 0])[:, None]  # (cells, n * n)
    v = box[:, 0, 1, None] + b.ravel() * (box[:, 1, 1] - box[:, 0, 1])[:, None]
    uvw = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    pixels = camera.project(volume.evaluate(uvw))[0]
    draw_dots(image, pixels, FOLD, radius=1)
    return len(box)


def preview_image(scene: Scene, placed: list) -> np.ndarray:
    """(H, W, 3) float image of the scene with every placement's construction overlaid."""
    meshes = [s.mesh for s in scene.solids] + [p.mesh for p in placed]
    colours = [s.appearance.pigment for s in scene.solids] + [p.placement.appearance.pigment
                                                              for p in placed]
    image = shade(scene, meshes, colours)
    cam = view_camera(scene)
    # image-plane overlays are in the `image` size of the camera each path was sketched in
    scale = np.array([scene.width, scene.height], float) / np.asarray(scene.image_size, float)
    for path in scene.paths:
        if scene.sketch_camera(path) is scene.camera:
            draw_dots(image, path.pixels * scale, YELLOW, radius=2)
    for p in placed:
        g = p.contact
        here = scene.sketch_camera(p.placement.path) is scene.camera
        hits = g.pixels * scale if here else cam.project(g.points.reshape(-1, 3))[0].reshape(g.pixels.shape)
        draw_dots(image, hits[~g.missed], GREEN, radius=0)
        draw_dots(image, hits[g.missed], RED, radius=1)
        net = p.volume.lattice[:, :, 0]
        projected = cam.project(net.reshape(-1, 3))[0].reshape(net.shape[0], net.shape[1], 2)
        for row in projected:  # loops over the lattice's lines, not its points
            draw_polyline(image, row, WHITE)
        for col in projected.transpose(1, 0, 2):
            draw_polyline(image, col, WHITE)
        draw_folds(image, cam, p.volume, p.span)
        if not here:  # sketched through another camera: its image-plane curves do not apply
            continue
        u = np.linspace(0, 1, 400)
        centre, normal, _ = p.sketch.evaluate(u)
        half = np.interp(u, g.u, g.half_width_px)[:, None]
        draw_polyline(image, (centre - half * normal) * scale, CYAN)
        draw_polyline(image, (centre + half * normal) * scale, CYAN)
        draw_polyline(image, centre * scale, YELLOW)
    return image


def write_png(path, image: np.ndarray) -> None:
    """Write (H, W, 3) float [0, 1] pixels as an 8-bit PNG, atomically."""
    import os
    import tempfile

    import OpenImageIO as oiio

    h, w, c = image.shape
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, c, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(image, dtype=np.float32))
    from .emit.files import usual_mode

    fd, tmp = tempfile.mkstemp(prefix=".preview.", suffix=".png", dir=os.path.dirname(os.path.abspath(path)))
    os.close(fd)
    usual_mode(tmp)
    try:
        if not buf.write(tmp):
            raise OSError(f"cannot write {path}: {buf.geterror()}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
