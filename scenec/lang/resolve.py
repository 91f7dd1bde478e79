"""AST → Scene IR: names bound, keys checked, shapes built, files loaded, errors collected."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import ir
from ..camera import Camera
from ..geometry import shapes
from ..geometry.load import load_mesh, missing_material_files
from ..geometry.mesh import Mesh
from ..geometry.transform import (
    compose,
    rotate_matrix,
    scale_matrix,
    transform_mesh,
    translate_matrix,
)
from ..keys import Key
from . import limits, schema
from .appearance import appearance_of
from .errors import Collector, Loc, did_you_mean
from .parse import Item, SceneFile, Statement, parse_file


@dataclass(frozen=True)
class Overrides:
    """Command-line settings that win over the scene file. A render size keeps the `image`
    aspect ratio (one of width and height gives the other); `camera` names the camera that
    renders (default: the first)."""

    width: int | None = None
    height: int | None = None
    memory: int | None = None  # bytes a compile may use (limits.DEFAULT_MEMORY when None)
    camera: str | None = None


class OverrideError(ValueError):
    """A command-line setting that does not fit the scene (a usage error, exit 2)."""

    def __init__(self, message: str, hint: str = ""):
        self.message, self.hint = message, hint
        super().__init__(message + (f"\n  hint: {hint}" if hint else ""))


MAX_SIZE = 16384  # pixels, as the `image` keys and --width/--height allow


def render_size(image: tuple[int, int], width: int | None, height: int | None) -> tuple[int, int]:
    """The render size for `--width`/`--height` over an `image` of size `image`: one of them
    alone scales the other by the image's aspect ratio (rounded); both must keep it (to the
    pixel), else OverrideError: another aspect would show the scene through another frame."""
    w0, h0 = image
    if width and height:
        if round(width * h0 / w0) != height and round(height * w0 / h0) != width:
            from math import gcd

            g = gcd(w0, h0)
            raise OverrideError(
                f"--width {width} --height {height} does not keep the scene's aspect ratio "
                f"{w0 // g}:{h0 // g} (its image is {w0}x{h0})",
                f"give only --width (the height follows: --width {width} makes "
                f"{width}x{max(1, round(width * h0 / w0))}), or only --height; to change the "
                "framing, change `image` in the scene")
        return width, height
    if width:
        size = (width, max(1, round(width * h0 / w0)))
    elif height:
        size = (max(1, round(height * w0 / h0)), height)
    else:
        return w0, h0
    if max(size) > MAX_SIZE:
        raise OverrideError(f"the render size {size[0]}x{size[1]} (the scene's aspect ratio) is "
                            f"over the limit of {MAX_SIZE} pixels", "give a smaller size")
    return size


def load_scene(path: str | Path, overrides: Overrides = Overrides()) -> ir.Scene:
    """Parse and resolve a scene file; raises SceneError with every problem found."""
    return resolve(parse_file(path), overrides)


def resolve(sf: SceneFile, overrides: Overrides = Overrides()) -> ir.Scene:
    r = _Resolver(sf, overrides.memory or limits.DEFAULT_MEMORY)
    for st in sf.statements:
        r.statement(st)
    return r.finish(overrides)


_SDL_HIDDEN = re.compile(r'"([^"\\\n]|\\.)*"|//[^\n]*|/\*.*?\*/', re.S)


def open_braces(sdl: str) -> int:
    """`{` minus `}` in POV-Ray text, outside its strings and comments."""
    bare = _SDL_HIDDEN.sub(" ", sdl)
    return bare.count("{") - bare.count("}")


def _short(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _refined(placement: ir.Placement) -> bool:
    """Every placement is refined unless its block says `refine { method off }`."""
    return (placement.settings.refine or {}).get("method") != "off"


_SINGLE = ("image", "background", "animate")
DEFAULT_CAMERA = "default"  # the name of an unnamed `camera { }`
MAX_PATH_POINTS = 10_000


class _Resolver:
    def __init__(self, sf: SceneFile, memory: int = limits.DEFAULT_MEMORY):
        self.sf = sf
        self.out = Collector()
        self.out.errors.extend(sf.errors)
        self.broken = sf.broken  # statements lost to syntax errors: not reported missing
        self.memory = memory
        self.estimates: list[tuple[int, Loc, str]] = []  # (bytes, where, what) per big item
        self.first: dict[str, Statement] = {}
        self.image = {"width": 640, "height": 480}
        self.cameras: list[tuple[str, dict, Statement]] = []  # (name, values, statement)
        self.camera_names: dict[str, Loc] = {}
        self.background = (0.0, 0.0, 0.0)
        self.background_loc: Loc | None = None
        self.raw: list[ir.RawPov] = []
        self.lights: list[ir.Light] = []
        self.light_statements: list[Statement] = []  # each light's (its keys are read at the end)
        self.solids: dict[str, ir.Solid] = {}
        self.models: dict[str, ir.Model] = {}
        self.paths: dict[str, ir.Path2D] = {}
        self.places: list[Statement] = []
        self.names: dict[str, Loc] = {}
        self.path_kinds: dict[str, str] = {}
        self.model_statements: dict[str, Statement] = {}
        self.sequences: dict[str, list[Path]] = {}  # a `mesh "walk_%02d.obj"` -> its files
        self.animation: ir.Animation | None = None
        self.path_cameras: dict[str, tuple[str | None, Loc | None]] = {}
        self.texture_locs: dict[str, Loc] = {}  # where each object's raw texture text is

    # ---- statements ---------------------------------------------------------------------

    def statement(self, st: Statement) -> None:
        if st.kind in _SINGLE:
            if st.kind in self.first:
                self.out.error(st.loc, f"a second `{st.kind}` statement",
                               f"the first is at {self.first[st.kind].loc}; keep one")
                return
            self.first[st.kind] = st
        if st.kind not in ("place", "animate", "camera", "light"):  # their keys may be keyed
            from ..animate.keys import reject_keys

            reject_keys(st.items + (st.shape.items if st.shape else ()), f"`{st.kind}`", self.out)
        getattr(self, f"st_{st.kind}")(st)

    def st_animate(self, st: Statement) -> None:
        from ..animate.keys import read_animate

        self.animation = read_animate(st, self.out)

    def st_image(self, st: Statement) -> None:
        self.image = schema.read_block("image", st.items, schema.IMAGE, self.out, st.loc)

    def st_camera(self, st: Statement) -> None:
        name, name_loc = st.names[0] if st.names else (DEFAULT_CAMERA, st.loc)
        what = f"camera `{name}`" if st.names else "camera"
        values = schema.read_block(what, st.items, schema.CAMERA, self.out, st.loc)
        if values.get("orthographic") and values.get("perspective"):
            self.out.error(st.loc, f"{what} is both `orthographic` and `perspective`", "keep one")
        if name in self.camera_names:
            first = self.camera_names[name]
            if st.names:
                self.out.error(name_loc, f"a second camera named `{name}`",
                               f"the first is at {first}; pick another name")
            else:
                self.out.error(st.loc, "a second unnamed `camera` statement",
                               f"the first is at {first}; to have several cameras, name them "
                               "(`camera top { ... }`) and say in each path which one it was "
                               "sketched in (`camera top`)")
            return
        if len(name) > limits.MAX_NAME:
            self.out.error(name_loc, f"the name is {len(name)} characters long; the limit is "
                           f"{limits.MAX_NAME}", "pick a shorter name")
            return
        self.camera_names[name] = name_loc
        self.cameras.append((name, values, st))

    def st_pov(self, st: Statement) -> None:
        text = "\n".join(v.value for v in st.strings)
        if "\0" in text:
            self.out.error(st.loc, "`pov` text contains a NUL character")
            return
        raw = ir.RawPov(st.loc, text=text, line_locs=tuple(v.loc for v in st.strings),
                        open_braces=open_braces(text))
        self._warn_unbalanced(raw, "the `pov` text")
        self.raw.append(raw)

    def _warn_unbalanced(self, raw: ir.RawPov, what: str) -> None:
        """POV-Ray notices an unclosed `{` only at the text after it, which scenec wrote."""
        n = raw.open_braces
        if n:
            more, fewer = ("`{`", "`}`") if n > 0 else ("`}`", "`{`")
            self.out.warn(raw.loc, f"{what} has {abs(n)} more {more} than {fewer}",
                          "POV-Ray reads it as written; an unclosed block swallows what follows")

    def st_pov_include(self, st: Statement) -> None:
        val = st.value
        name = Path(val.value).name
        if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*\.inc", name):
            self.out.error(val.loc, "`pov_include` takes a POV-Ray file named like `lights.inc`, "
                           f"got `{_short(val.value)}`", 'letters, digits, `_`, `-` and `.`, '
                           'ending in .inc; for POV-Ray\'s own include files write '
                           '`pov "#include \\"colors.inc\\""`')
            return
        file = self.sf.path.parent / val.value
        try:
            data = file.read_bytes()
        except (OSError, ValueError) as exc:
            why = "no such file" if isinstance(exc, FileNotFoundError) else (
                getattr(exc, "strerror", None) or str(exc))
            self.out.error(val.loc, f"cannot read `{_short(val.value)}`: {why}",
                           "pov_include paths are relative to the scene file")
            return
        raw = ir.RawPov(st.loc, include=name, data=data, written=val.value,
                        open_braces=open_braces(data.decode("utf-8", "replace")))
        self._warn_unbalanced(raw, f"`{_short(val.value)}`")
        self.raw.append(raw)

    def st_light(self, st: Statement) -> None:
        v = schema.read_block("light", st.items, schema.LIGHT, self.out, st.loc)
        color = v["color"]
        if color is not None and max(color) > 1 and all(float(c).is_integer() for c in color):
            item = next(i for i in st.items if i.key == "color")
            self.out.warn(item.values[0].loc if item.values else item.loc,
                          f"light colour {schema.fmt_vector(color)} looks like 0-255 values",
                          "colours run from 0 to 1 (a light may exceed 1 to be brighter): "
                          f"write {schema.fmt_vector(tuple(c / 255 for c in color))}")
        if v["location"] is not None:
            self.lights.append(ir.Light(v["location"], v["color"], bool(v["shadowless"]), st.loc))
            self.light_statements.append(st)

    def st_background(self, st: Statement) -> None:
        val = st.value
        if len(val.value) != 3 or min(val.value) < 0 or max(val.value) > 1:
            self.out.error(val.loc, "background takes a colour <r, g, b> with components in [0, 1]")
            return
        self.background = tuple(float(c) for c in val.value)
        self.background_loc = st.loc

    def _claim(self, name: str, loc: Loc) -> bool:
        if len(name) > limits.MAX_NAME:
            self.out.error(loc, f"the name is {len(name)} characters long; the limit is "
                           f"{limits.MAX_NAME}", "pick a shorter name")
            return False
        if name in self.names:
            self.out.error(loc, f"the name `{name}` is already used",
                           f"it was defined at {self.names[name]}; pick another name")
            return False
        self.names[name] = loc
        return True

    def st_solid(self, st: Statement) -> None:
        self._object(st, "solid")

    def st_model(self, st: Statement) -> None:
        self._object(st, "model")

    def _object(self, st: Statement, kind: str) -> None:
        name, name_loc = st.names[0]
        claimed = self._claim(name, name_loc)
        extra = {**schema.OBJECT_EXTRA, "gait": Key("flag")} if kind == "model" else schema.OBJECT_EXTRA
        values = schema.read_block(f"{kind} `{name}`", st.items, schema.APPEARANCE, self.out,
                                   st.loc, extra=extra)
        appearance = appearance_of(values, st.items, self.out)
        self._texture_loc(name, st)
        mesh = self._shape(st, kind, appearance.smooth)
        matrix = self._transforms(st.items)
        if mesh is None or matrix is None or not claimed:
            return
        with np.errstate(all="ignore"):
            mesh = transform_mesh(mesh, matrix)
        if not self._plausible_mesh(mesh, st.loc, f"{kind} `{name}`"):
            return
        if kind == "model":
            self.model_statements[name] = st
        if kind == "solid":
            self.solids[name] = ir.Solid(name, st.shape.kind, mesh, appearance, st.loc)
            return
        model = ir.Model(name, st.shape.kind, mesh, appearance, st.loc)
        gait = self._gait(st, matrix, appearance.smooth)
        if gait is not False:
            self.models[name] = model if gait is None else replace(model, gait=gait, box=gait.box)

    def _gait(self, st: Statement, matrix, smooth: float):
        """The model's `gait { ... }` (animate/gait.py): a Gait, None without one, False on
        errors. A mesh sequence needs one."""
        from ..animate.gait import read_gait

        items = [i for i in st.items if i.key == "gait"]
        sequence = st.shape.kind == "mesh" and "%" in st.shape.path
        if not items:
            if sequence:
                self.out.error(st.shape.loc, f"`{st.shape.path}` is a mesh sequence: the model "
                               "needs `gait { cycle D }`", "D: the distance over which the "
                               "sequence plays once, in the meshes' units")
                return False
            return None
        for extra in items[1:]:
            self.out.error(extra.loc, "`gait` is given twice")
        kind = "mesh" if sequence else st.shape.kind
        if st.shape.kind == "mesh" and not sequence:
            kind = "one mesh"
        params = None
        spec = shapes.SHAPES.get(st.shape.kind)
        if spec is not None:
            params = schema.read_block("", st.shape.items, schema.shape_keys(spec), Collector(),
                                       st.shape.loc)
        files = self.sequences.get(st.shape.path, []) if sequence else []
        try:
            with np.errstate(all="ignore"):
                gait = read_gait(items[0], kind, params, matrix, files, smooth, self.out)
        except ValueError as exc:
            self.out.error(items[0].loc, f"cannot pose `{st.shape.kind}`: {exc}")
            return False
        return False if gait is None else gait

    def _texture_loc(self, name: str, st: Statement, base: str | None = None) -> None:
        """Remember where `name`'s `texture "..."` string is (or its model's, `base`), so a
        POV-Ray error in that text is reported there."""
        item = next((i for i in st.items if i.key == "texture" and i.values), None)
        if item is not None:
            self.texture_locs[name] = item.values[0].loc
        elif base in self.texture_locs:
            self.texture_locs[name] = self.texture_locs[base]

    def _plausible_mesh(self, mesh: Mesh, loc: Loc, what: str) -> bool:
        """A located error unless every vertex and normal is finite and the object's size is
        one single-precision POV-Ray can draw (limits.MAX_COORDINATE, limits.MIN_EXTENT)."""
        if not (np.isfinite(mesh.vertices).all() and np.isfinite(mesh.normals).all()):
            self.out.error(loc, f"{what} comes out with coordinates that are not finite numbers",
                           "check its sizes and `scale`")
            return False
        if len(mesh.faces) == 0:
            self.out.error(loc, f"{what} has no triangles")
            return False
        reach = float(np.abs(mesh.vertices).max())
        extent = float(np.ptp(mesh.vertices, axis=0).max())
        if reach > limits.MAX_COORDINATE:
            self.out.error(loc, f"{what} reaches {reach:.3g} from the origin; the limit is "
                           f"{limits.MAX_COORDINATE:g}", "check its sizes, `scale` and `translate`")
            return False
        if extent < limits.MIN_EXTENT:
            self.out.error(loc, f"{what} is only {extent:.3g} across; the limit is "
                           f"{limits.MIN_EXTENT:g}", "check its sizes and `scale`")
            return False
        return True

    def _sizes_in_range(self, spec: shapes.ShapeSpec, params: dict, items, loc: Loc) -> bool:
        """Every number of a shape within the coordinate limit, and every positive size (a
        parameter that must not be negative) at least limits.MIN_EXTENT: builders that weld,
        hull or drop degenerate triangles fail or stall on sizes POV-Ray cannot draw anyway."""
        at = {item.key: item.loc for item in items}
        ok = True
        for name, key in spec.params.items():
            value = params.get(name)
            if key.kind not in ("float", "vec2", "vec3", "vec2s", "vecs") or value is None:
                continue
            flat = np.abs(np.asarray(value, dtype=np.float64).ravel())
            if flat.size and flat.max() > limits.MAX_COORDINATE:
                self.out.error(at.get(name, loc), f"`{name}` is beyond the coordinate limit "
                               f"{limits.MAX_COORDINATE:g}")
                ok = False
            elif key.kind == "float" and key.min == 0 and 0 < value < limits.MIN_EXTENT:
                self.out.error(at.get(name, loc), f"`{name}` {value:g} is below the smallest "
                               f"size, {limits.MIN_EXTENT:g}", "use a larger size and `scale` it")
                ok = False
        return ok

    def _affordable(self, kind: str, shape_kind: str, params: dict, loc: Loc) -> bool:
        """Estimate the shape's triangles and bytes before building it (limits.py)."""
        triangles = limits.shape_triangles(shape_kind, params)
        if triangles > limits.MAX_OBJECT_TRIANGLES:
            self.out.error(loc, f"`{shape_kind}` would have about {triangles:.3g} triangles; the "
                           f"limit is {limits.MAX_OBJECT_TRIANGLES:,} per object",
                           "lower its counts (`divisions`, `segments`, `rings` ...)")
            return False
        per = limits.BYTES_PER_SOLID_TRIANGLE if kind == "solid" else limits.BYTES_PER_MODEL_TRIANGLE
        need = triangles * per + limits.shape_extra_bytes(shape_kind, params)
        if limits.BASE_BYTES + need > self.memory:
            self.out.error(loc, f"`{shape_kind}` needs about {limits.gigabytes(need)} "
                           f"({triangles:,} triangles); the memory budget is "
                           f"{limits.gigabytes(self.memory)}",
                           f"lower its counts, or raise the budget with "
                           f"`{limits.memory_flag(limits.BASE_BYTES + need)}`")
            return False
        self.estimates.append((need, loc, f"`{shape_kind}`"))
        return True

    def _model_mesh(self, model: ir.Model, smooth: float) -> Mesh:
        """The model's mesh again with another crease angle (a `place` block's `smooth`)."""
        st = self.model_statements[model.name]
        with np.errstate(all="ignore"):
            return transform_mesh(self._shape(st, "model", smooth, again=True),
                                  self._transforms(st.items))

    def _shape(self, st: Statement, kind: str, smooth: float = 30.0,
               again: bool = False) -> Mesh | None:
        shape = st.shape
        if shape.kind == "mesh" and "%" in shape.path:  # a sequence: its first file is the rest pose
            from ..animate.gait import sequence_files

            try:
                files = sequence_files(self.sf.path.parent / shape.path)
            except ValueError as exc:
                self.out.error(shape.loc, f"mesh sequence `{shape.path}`: {exc}",
                               "number the files walk_00.obj, walk_01.obj ... (relative to the "
                               "scene file), one `%02d` in the name")
                return None
            self.sequences[shape.path] = files
            return self._load(files[0], shape, smooth, again)
        if shape.kind == "mesh":
            return self._load(self.sf.path.parent / shape.path, shape, smooth, again)
        spec = shapes.SHAPES.get(shape.kind)
        if spec is None:
            self.out.error(shape.loc, f"unknown shape `{shape.kind}`",
                           did_you_mean(shape.kind, list(shapes.SHAPES) + ["mesh"]))
            return None
        n_errors = len(self.out.errors)
        params = schema.read_block(f"`{shape.kind}`", shape.items, schema.shape_keys(spec),
                                   self.out, shape.loc)
        if (len(self.out.errors) > n_errors or not self._sizes_in_range(spec, params, shape.items, shape.loc)
                or not self._affordable(kind, shape.kind, params, shape.loc)):
            return None
        try:
            with np.errstate(all="ignore"):
                return spec.make(params, smooth)
        except ValueError as exc:
            self.out.error(shape.loc, f"cannot build `{shape.kind}`: {exc}")
            return None
        except Exception as exc:  # noqa: BLE001 - e.g. Qhull on degenerate sizes: still the scene's
            self.out.error(shape.loc, f"cannot build `{shape.kind}` with these sizes "
                           f"({type(exc).__name__})", "check its sizes")
            return None

    def _load(self, file: Path, shape, smooth: float, again: bool) -> Mesh | None:
        for name in [] if again else missing_material_files(file):
            self.out.warn(shape.loc, f"mesh `{file.name}` names the material file `{name}`, "
                          "which is not beside it; its faces take the object's pigment",
                          "put the .mtl next to the .obj (mtllib paths are relative to it)")
        try:
            return load_mesh(file, smooth)
        except ValueError as exc:
            self.out.error(shape.loc, f"cannot load mesh `{shape.path}`: {exc}",
                           "mesh paths are relative to the scene file")
            return None

    def _transforms(self, items: tuple[Item, ...]):
        mats = []
        ok = True
        for item in items:
            key = schema.TRANSFORMS.get(item.key)
            if key is None:
                continue
            v = schema.convert(item.key, key, item, self.out)
            if v is None:
                ok = False
                continue
            if item.key == "scale":
                if min(abs(c) for c in v) == 0:
                    self.out.error(item.loc, "`scale` by zero flattens the object",
                                   "use a small positive factor instead")
                    ok = False
                    continue
                mats.append(scale_matrix(np.array(v)))
            elif item.key == "rotate":
                mats.append(rotate_matrix(np.array(v)))
            else:
                mats.append(translate_matrix(np.array(v)))
        return compose(mats) if ok else None

    def st_path(self, st: Statement) -> None:
        name, name_loc = st.names[0]
        claimed = self._claim(name, name_loc)
        v = schema.read_block(f"path `{name}`", st.items, schema.PATH, self.out, st.loc)
        given = [k for k in ("pixels", "fractions") if k in {i.key for i in st.items}]
        if len(given) != 1:
            self.out.error(st.loc, f"path `{name}` needs exactly one of `pixels` or `fractions`",
                           "write `pixels <80, 400> <250, 330> ...`")
            return
        points = v[given[0]]
        item = next(i for i in st.items if i.key == given[0])
        if points is None or not claimed:
            return
        if len(points) < 2:
            self.out.error(item.loc, f"path `{name}` needs at least two points")
            return
        if len(points) > MAX_PATH_POINTS:
            self.out.error(item.loc, f"path `{name}` has {len(points)} points; the limit is "
                           f"{MAX_PATH_POINTS}", "sketch it with fewer points")
            return
        at = next((k for k, i in enumerate(st.items) if i.key == "camera"), None)
        where = None if at is None else (st.items[at].values[0].loc if st.items[at].values else (
            st.items[at + 1].loc if at + 1 < len(st.items) else st.items[at].loc))
        self.path_cameras[name] = (v["camera"], where)
        self.paths[name] = ir.Path2D(name, np.array(points, dtype=float), st.loc,
                                     tuple(val.loc for val in item.values))
        self.path_kinds[name] = given[0]

    def st_place(self, st: Statement) -> None:
        self.places.append(st)

    # ---- the whole scene ----------------------------------------------------------------

    def finish(self, overrides: Overrides) -> ir.Scene:
        w0, h0 = self.image["width"], self.image["height"]
        if not self.cameras:
            if not self.broken & {"camera", "*"} and (self.sf.statements or not self.sf.errors):
                first = self.sf.statements[0].loc if self.sf.statements else Loc(str(self.sf.path), 1, 1)
                what = "the scene has no camera" if self.sf.statements else (
                    "the file has no statements")
                self.out.error(first, what,
                               "add `camera { location <0, 2, -5> look_at <0, 0, 0> angle 60 }`")
        cameras = [c for c in (self._camera(name, v, st, w0, h0) for name, v, st in self.cameras)
                   if c is not None] if w0 and h0 else []
        paths = self._paths_in_pixels(w0, h0) if w0 and h0 else {}
        placements = self._placements(paths)
        self._keyed_lights()
        self._check_raw_names(placements)
        placements = self._check_budget(placements)
        self.out.raise_if_any()
        width, height = render_size((w0, h0), overrides.width, overrides.height)
        render = self._render_camera(cameras, overrides.camera)
        if not self.lights and not any("light_source" in r.text or b"light_source" in r.data
                                       for r in self.raw):
            self.out.warn(render.loc, "the scene has no light; objects show only their ambient colour",
                          "add `light { location <-20, 30, -20> }`")
        return ir.Scene(
            source=self.sf.path, name=self.sf.path.stem, width=int(width), height=int(height),
            camera=render.camera, camera_loc=render.loc, lights=tuple(self.lights),
            background=self.background, solids=tuple(self.solids.values()),
            models=tuple(self.models.values()), paths=tuple(paths.values()),
            placements=tuple(placements), warnings=tuple(self.out.warnings),
            animation=self.animation,
            image_size=(int(w0), int(h0)), cameras=tuple(cameras), camera_name=render.name,
            raw=tuple(self.raw), background_loc=self.background_loc,
            texture_locs=dict(self.texture_locs))

    def _camera(self, name: str, v: dict, st: Statement, width: int, height: int
                ) -> ir.SceneCamera | None:
        """One camera statement at the scene's image size (None after an error)."""
        if any(x is None for x in v.values()):
            return None
        what = f"camera `{name}`" if st.names else "the camera"
        if max(abs(c) for c in v["location"]) > limits.MAX_COORDINATE:
            self.out.error(st.loc, f"{what} is farther than {limits.MAX_COORDINATE:g} from the origin")
        if v["angle"] < 5 and not v["orthographic"]:
            item = next((i for i in st.items if i.key == "angle"), None)
            self.out.warn(item.loc if item else st.loc,
                          f"camera `angle {v['angle']:g}` is a very narrow view; angles are "
                          "in degrees", f"for {v['angle']:g} radians write "
                          f"`angle {math.degrees(v['angle']):.4g}`")
        try:
            camera = Camera(location=v["location"], look_at=v["look_at"], angle=v["angle"],
                            width=int(width), height=int(height), sky=v["sky"],
                            orthographic=bool(v["orthographic"]))
        except ValueError as exc:
            self.out.error(st.loc, f"impossible {what.removeprefix('the ')}: {exc}")
            return None
        from ..animate.keys import check_cameras, keyed_view

        named = ir.SceneCamera(name, camera, st.loc,
                               keyed_view(st, "camera", schema.CAMERA, self.animation, self.out))
        if self.animation is not None:
            check_cameras(named, self.animation.frames, self.out)
        return named

    def _keyed_lights(self) -> None:
        """Each light with its keyed `location` and `color` (read once the scene's `animate`
        block, wherever it stands, is known)."""
        from ..animate.keys import keyed_view

        self.lights = [replace(light, keyed=keyed_view(st, "light", schema.LIGHT, self.animation,
                                                       self.out))
                       for light, st in zip(self.lights, self.light_statements, strict=True)]

    def _render_camera(self, cameras: list[ir.SceneCamera], name: str | None) -> ir.SceneCamera:
        """The camera named on the command line (OverrideError if none is), else the first."""
        if name is None:
            return cameras[0]
        for named in cameras:
            if named.name == name:
                return named
        listed = ", ".join(f"`{c.name}` ({c.loc})" for c in cameras)
        hint = did_you_mean(name, [c.name for c in cameras])
        raise OverrideError(f"--camera {name}: the scene has no camera named `{name}`; it has "
                            f"{listed}", hint)

    def _check_raw_names(self, placements: list[ir.Placement]) -> None:
        """A `pov_include`'s file keeps its name in the output folder: it must not be one that
        scenec writes itself, nor a second file of the same name."""
        ours = {f"{n}.inc" for n in self.solids} | {f"{p.name}.inc" for p in placements}
        view = re.compile(re.escape(self.sf.path.stem) + r"\.view(\.f\d+)?\.inc")  # keyed views
        seen: dict[str, ir.RawPov] = {}
        for raw in self.raw:
            if not raw.include:
                continue
            if raw.include in ours or (self.animation is not None and view.fullmatch(raw.include)):
                self.out.error(raw.loc, f"`pov_include` of `{raw.include}`: scenec writes a file "
                               "of that name for an object of the scene", "rename the file")
            elif raw.include in seen and seen[raw.include].data != raw.data:
                self.out.error(raw.loc, f"a second `pov_include` file named `{raw.include}`, with "
                               f"other contents than the one at {seen[raw.include].loc}",
                               "rename one of them")
            seen.setdefault(raw.include, raw)

    def _check_budget(self, placements: list[ir.Placement]) -> list[ir.Placement]:
        """The whole scene's estimate, its models as loaded, against the memory budget (an
        error at its largest part when over); then the placements with what the budget leaves
        over shared equally among the refined ones as their refinement's triangle cap."""
        total = limits.BASE_BYTES + sum(b for b, _, _ in self.estimates)
        if total > self.memory and not self.out.errors:
            need, loc, what = max(self.estimates, key=lambda e: e[0])
            self.out.error(loc, f"the scene needs about {limits.gigabytes(total)}; the memory "
                           f"budget is {limits.gigabytes(self.memory)} ({what} alone needs "
                           f"{limits.gigabytes(need)})",
                           "lower the counts of its largest parts, or raise the budget with "
                           f"`{limits.memory_flag(total)}`")
            return placements
        refined = [i for i, p in enumerate(placements) if _refined(p)]
        out = list(placements)
        for i in refined:
            triangles = len(placements[i].model.mesh.faces)
            cap, by = limits.refine_cap(triangles, self.memory - total, len(refined))
            out[i] = replace(placements[i], refine_budget=ir.RefineBudget(
                cap, self.memory, total, len(refined), by))
        return out

    def _estimate_placement(self, placement: ir.Placement) -> None:
        """Its rays and its model as loaded (refinement gets what the budget leaves over)."""
        s = placement.settings
        rays = s.samples[0] * s.samples[1]
        keyed = next((t for t in placement.keyed if t.key == "samples"), None)
        if keyed is not None:  # the most any frame casts (keys hold between, no overshoot)
            rays = max(round(a) * round(b) for a, b in keyed.values)
        triangles = len(placement.model.mesh.faces)
        need = rays * limits.BYTES_PER_RAY + triangles * limits.BYTES_PER_MODEL_TRIANGLE
        self.estimates.append((need, placement.loc, f"placement `{placement.name}`"))

    def _paths_in_pixels(self, width: int, height: int) -> dict[str, ir.Path2D]:
        """Every path in pixels of the `image` size (not the render size), with its camera."""
        out = {}
        for name, p in self.paths.items():
            camera = self._path_camera(name)
            if camera is None:
                continue
            px = p.pixels * np.array([width, height]) if self.path_kinds[name] == "fractions" else p.pixels
            outside = (px[:, 0] < 0) | (px[:, 0] > width) | (px[:, 1] < 0) | (px[:, 1] > height)
            for i in np.flatnonzero(outside)[:5]:
                self.out.error(p.point_locs[i], f"point {i + 1} of path `{name}` is outside the "
                               f"{width}x{height} image",
                               "pixels run from <0, 0> (top left) to <width, height> of the "
                               "scene's `image` size, whatever size it is rendered at")
            if not outside.any() and np.linalg.norm(np.diff(px, axis=0), axis=1).sum() < 1.0:
                self.out.error(p.loc, f"the points of path `{name}` are all in one place",
                               "a path needs at least two points a pixel or more apart")
                continue
            out[name] = replace(p, pixels=px, camera=camera)
        return out

    def _path_camera(self, path: str) -> str | None:
        """The name of the camera `path` was sketched in: its `camera` key, or the first."""
        name, loc = self.path_cameras.get(path, (None, None))
        if name is None:
            return self.cameras[0][0] if self.cameras else None
        if name in self.camera_names:
            return name
        if self.cameras or not self.broken & {"camera", "*"}:
            named = [n for n, _, _ in self.cameras]
            hint = did_you_mean(name, named) if named else "the scene has no camera"
            if name == DEFAULT_CAMERA and named:
                hint = "the unnamed camera is `default` only when the scene has one"
            self.out.error(loc, f"no camera named `{name}`", hint)
        return None

    def _placements(self, paths: dict[str, ir.Path2D]) -> list[ir.Placement]:
        from ..animate.copies import expand_copies
        from ..animate.gait import pose_at
        from ..animate.keys import keyed_placement
        from ..place.settings import read_placement  # the placement stage owns its keys

        placements = []
        used: dict[str, int] = {}
        for st in self.places:
            (mname, mloc), (pname, ploc) = st.names
            model = self.models.get(mname)
            path = paths.get(pname)
            lost = self.broken & {mname, pname, "*"}
            if model is None and mname not in self.names and not lost:
                self.out.error(mloc, f"no model named `{mname}`", did_you_mean(mname, self.models))
            elif model is None and mname in self.solids:
                self.out.error(mloc, f"`{mname}` is a solid, not a model",
                               "declare it with `model` to place it")
            if path is None and pname not in self.names and not lost:
                self.out.error(ploc, f"no path named `{pname}`", did_you_mean(pname, self.paths))
            base = f"{mname}_along_{pname}"
            used[base] = used.get(base, 0) + 1
            name = base if used[base] == 1 else f"{base}_{used[base]}"
            placement = read_placement(st, name, model, path, self.out)
            self._texture_loc(name, st, base=mname)
            if (placement is not None and model is not None
                    and placement.appearance.smooth != model.appearance.smooth):
                placement = replace(placement, model=replace(
                    model, mesh=self._model_mesh(model, placement.appearance.smooth)))
            placement = keyed_placement(st, placement, self.animation, self.out)
            if placement is not None and model is not None and path is not None:
                for copy in expand_copies(placement, self.animation, self.out):
                    copy = pose_at(copy, 0)  # a gait's pose at frame 0 (or of a still scene)
                    placements.append(copy)
                    self._estimate_placement(copy)
        return placements

