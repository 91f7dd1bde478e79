"""The Scene IR: what a resolved scene is, as small dataclasses that remember their source.

Every geometric value is in scene coordinates, which are POV-Ray's (left-handed, y up).
Meshes are already transformed into the scene frame (`world_from_object` applied).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .camera import Camera
from .geometry.mesh import Mesh
from .lang.errors import Diagnostic, Loc

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Appearance:
    """How an object looks. `texture` (raw POV-Ray text) replaces pigment and finish; both
    apply to the faces without a material of their own, `finish` to every face. `smooth` is
    the crease angle of its normals in degrees (0: flat faces)."""

    pigment: Vec3 = (0.8, 0.8, 0.8)
    finish: tuple[tuple[str, float], ...] = ()
    texture: str | None = None
    smooth: float = 30.0


@dataclass(frozen=True)
class Light:
    """A point light; `location` and `color` are frame 0's when `keyed` (animate.keys.Track
    per keyed key: animate.keys.light_at gives the light at a frame)."""

    location: Vec3
    color: Vec3
    shadowless: bool
    loc: Loc
    keyed: tuple = ()


@dataclass(frozen=True)
class Solid:
    """A rigid object of the terrain: rendered, and hit by placement rays."""

    name: str
    shape: str
    mesh: Mesh
    appearance: Appearance
    loc: Loc


@dataclass(frozen=True)
class Model:
    """A deformable model in its own frame: length along +x, across z, up y (min y = 0).
    `gait` (animate.gait.Gait) poses it by the distance travelled; `box` (lo, hi) is then the
    box every pose fits in, mapped onto the FFD instead of the mesh's own bounds."""

    name: str
    shape: str
    mesh: Mesh
    appearance: Appearance
    loc: Loc
    gait: Any = None
    box: tuple | None = None

    @property
    def frame_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo (3,), hi (3,)): the box mapped onto the FFD's parametric box."""
        if self.box is None:
            return self.mesh.bounds
        return np.asarray(self.box[0], dtype=np.float64), np.asarray(self.box[1], dtype=np.float64)


@dataclass(frozen=True)
class Path2D:
    """A sketched path: (n, 2) float image points in pixels (x right, y down, top-left origin)
    of the scene's own `image` size, seen through the camera named `camera`."""

    name: str
    pixels: np.ndarray
    loc: Loc
    point_locs: tuple[Loc, ...] = ()
    camera: str = ""


@dataclass(frozen=True)
class RefineBudget:
    """What the memory budget leaves a placement's refinement (lang/limits.refine_cap):
    `triangles` the most it may make, bound by the `memory` budget (bytes; `by` "budget") or
    by the per-object limit (`by` "limit"); `loaded` the scene's estimate with its models as
    loaded (bytes), whose rest of the budget `sharing` refined placements share equally."""

    triangles: int
    memory: int
    loaded: int
    sharing: int = 1
    by: str = "budget"


@dataclass(frozen=True)
class Placement:
    """`place MODEL along PATH { ... }`: settings already checked and defaulted."""

    name: str
    model: Model
    path: Path2D
    settings: Any  # place.settings.PlaceSettings (the placement stage owns its keys)
    appearance: Appearance
    loc: Loc
    setting_locs: dict[str, Loc] = field(default_factory=dict)
    keyed: tuple = ()  # animate.keys.Track per keyed setting (empty: the same in every frame)
    row: str = ""  # a copy's row (the `place` block's name); its route is on the terrain under the row
    present: tuple[bool, ...] = ()  # per frame, is this copy there (a keyed `copies`); () always
    refine_budget: RefineBudget | None = None  # refinement's cap from the memory budget

    def present_at(self, frame: int) -> bool:
        return not self.present or self.present[frame]


@dataclass(frozen=True)
class Animation:
    """`animate { frames N fps F }`: frames 0 .. N-1, shown at F per second."""

    frames: int
    fps: float
    loc: Loc


@dataclass(frozen=True)
class SceneCamera:
    """A `camera` statement: `name` is "default" for an unnamed one; `camera` is built at the
    scene's `image` size (placement rays are cast in it whatever the render size). A keyed
    camera (`keyed`: animate.keys.Track per key) moves the view only: `camera` is its frame 0,
    the one the paths were sketched on and placed through."""

    name: str
    camera: Camera
    loc: Loc
    keyed: tuple = ()


@dataclass(frozen=True)
class RawPov:
    """`pov "..."` (`text`, one line per string, `line_locs` where each was written) or
    `pov_include "file"` (`include`: the name it gets in the output folder; `data`: its bytes)."""

    loc: Loc
    text: str = ""
    line_locs: tuple[Loc, ...] = ()
    include: str = ""
    data: bytes = b""
    written: str = ""  # the pov_include path as the scene wrote it
    open_braces: int = 0  # `{` minus `}` outside SDL strings and comments (0 when balanced)


@dataclass(frozen=True)
class Scene:
    """A resolved scene. `width` x `height` is the render size (the `image` size or the
    command line's, same aspect ratio); `image_size` is the `image` size, in which paths and
    `px` widths are given and placement works, so geometry does not depend on the render size.
    `camera` is the one that renders (`camera_name`); each path names the one it was sketched in."""

    source: Path
    name: str
    width: int
    height: int
    camera: Camera
    camera_loc: Loc | None
    lights: tuple[Light, ...]
    background: Vec3
    solids: tuple[Solid, ...]
    models: tuple[Model, ...]
    paths: tuple[Path2D, ...]
    placements: tuple[Placement, ...]
    warnings: tuple[Diagnostic, ...] = ()
    animation: Animation | None = None
    image_size: tuple[int, int] = (0, 0)
    cameras: tuple[SceneCamera, ...] = ()
    camera_name: str = "default"
    raw: tuple[RawPov, ...] = ()
    background_loc: Loc | None = None
    texture_locs: dict[str, Loc] = field(default_factory=dict)  # object name -> its `texture "..."`

    @property
    def render_camera(self) -> SceneCamera:
        """The camera statement that renders (its `camera` is `self.camera`, frame 0's)."""
        for named in self.cameras:
            if named.name == self.camera_name:
                return named
        return SceneCamera(self.camera_name, self.camera, self.camera_loc)

    def sketch_camera(self, path: Path2D) -> Camera:
        """The camera `path` was sketched in (its rays place the models along it), at frame 0:
        a keyed camera moves the view, not the paths sketched on its first image."""
        for named in self.cameras:
            if named.name == path.camera:
                return named.camera
        return self.camera
