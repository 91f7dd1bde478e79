"""AST → Scene IR: names bound, keys checked, shapes built, files loaded, errors collected."""

from __future__ import annotations

import math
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
from . import limits, schema
from .appearance import appearance_of
from .errors import Collector, Loc, did_you_mean
from .parse import Item, SceneFile, Statement, parse_file


@dataclass(frozen=True)
class Overrides:
    """Command-line settings that win over the scene file."""

    width: int | None = None
    height: int | None = None
    memory: int | None = None  # bytes a compile may use (limits.DEFAULT_MEMORY when None)


def load_scene(path: str | Path, overrides: Overrides = Overrides()) -> ir.Scene:
    """Parse and resolve a scene file; raises SceneError with every problem found."""
    return resolve(parse_file(path), overrides)


def resolve(sf: SceneFile, overrides: Overrides = Overrides()) -> ir.Scene:
    r = _Resolver(sf, overrides.memory or limits.DEFAULT_MEMORY)
    for st in sf.statements:
        r.statement(st)
    return r.finish(overrides)


_SINGLE = ("image", "camera", "background", "animate")
MAX_PATH_POINTS = 10_000
REFINE_GROWTH = 16  # refinement may split a model's triangles this many times over (its caps)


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
        self.camera_values: dict | None = None
        self.camera_loc: Loc | None = None
        self.background = (0.0, 0.0, 0.0)
        self.lights: list[ir.Light] = []
        self.solids: dict[str, ir.Solid] = {}
        self.models: dict[str, ir.Model] = {}
        self.paths: dict[str, ir.Path2D] = {}
        self.places: list[Statement] = []
        self.names: dict[str, Loc] = {}
        self.path_kinds: dict[str, str] = {}
        self.model_statements: dict[str, Statement] = {}
        self.animation: ir.Animation | None = None

    # ---- statements ---------------------------------------------------------------------

    def statement(self, st: Statement) -> None:
        if st.kind in _SINGLE:
            if st.kind in self.first:
                self.out.error(st.loc, f"a second `{st.kind}` statement",
                               f"the first is at {self.first[st.kind].loc}; keep one")
                return
            self.first[st.kind] = st
        if st.kind not in ("place", "animate"):  # only place keys take values at frames
            from ..animate.keys import reject_keys

            reject_keys(st.items + (st.shape.items if st.shape else ()), f"`{st.kind}`", self.out)
        getattr(self, f"st_{st.kind}")(st)

    def st_animate(self, st: Statement) -> None:
        from ..animate.keys import read_animate

        self.animation = read_animate(st, self.out)

    def st_image(self, st: Statement) -> None:
        self.image = schema.read_block("image", st.items, schema.IMAGE, self.out, st.loc)

    def st_camera(self, st: Statement) -> None:
        self.camera_values = schema.read_block("camera", st.items, schema.CAMERA, self.out, st.loc)
        self.camera_loc = st.loc
        self.camera_items = st.items
        if self.camera_values.get("orthographic") and self.camera_values.get("perspective"):
            self.out.error(st.loc, "camera is both `orthographic` and `perspective`", "keep one")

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

    def st_background(self, st: Statement) -> None:
        val = st.value
        if len(val.value) != 3 or min(val.value) < 0 or max(val.value) > 1:
            self.out.error(val.loc, "background takes a colour <r, g, b> with components in [0, 1]")
            return
        self.background = tuple(float(c) for c in val.value)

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
        values = schema.read_block(f"{kind} `{name}`", st.items, schema.APPEARANCE, self.out,
                                   st.loc, extra=schema.OBJECT_EXTRA)
        appearance = appearance_of(values, st.items, self.out)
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
        else:
            self.models[name] = ir.Model(name, st.shape.kind, mesh, appearance, st.loc)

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
                           "lower its counts, or raise the budget with `--memory 8G`")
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
        if shape.kind == "mesh":
            file = (self.sf.path.parent / shape.path)
            for name in [] if again else missing_material_files(file):
                self.out.warn(shape.loc, f"mesh `{shape.path}` names the material file `{name}`, "
                              "which is not beside it; its faces take the object's pigment",
                              "put the .mtl next to the .obj (mtllib paths are relative to it)")
            try:
                return load_mesh(file, smooth)
            except ValueError as exc:
                self.out.error(shape.loc, f"cannot load mesh `{shape.path}`: {exc}",
                               "mesh paths are relative to the scene file")
                return None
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
        self.paths[name] = ir.Path2D(name, np.array(points, dtype=float), st.loc,
                                     tuple(val.loc for val in item.values))
        self.path_kinds[name] = given[0]

    def st_place(self, st: Statement) -> None:
        self.places.append(st)

    # ---- the whole scene ----------------------------------------------------------------

    def finish(self, overrides: Overrides) -> ir.Scene:
        width = overrides.width or self.image["width"]
        height = overrides.height or self.image["height"]
        camera = None
        if self.camera_values is None:
            if not self.broken & {"camera", "*"} and (self.sf.statements or not self.sf.errors):
                first = self.sf.statements[0].loc if self.sf.statements else Loc(
                    self.sf.statements[0].loc.file if self.sf.statements else str(self.sf.path), 1, 1)
                what = "the scene has no camera" if self.sf.statements else (
                    "the file has no statements")
                self.out.error(first, what,
                               "add `camera { location <0, 2, -5> look_at <0, 0, 0> angle 60 }`")
        elif all(x is not None for x in self.camera_values.values()) and width and height:
            v = self.camera_values
            if max(abs(c) for c in v["location"]) > limits.MAX_COORDINATE:
                self.out.error(self.camera_loc, f"the camera is farther than "
                               f"{limits.MAX_COORDINATE:g} from the origin")
            if v["angle"] < 5 and not v["orthographic"]:
                item = next((i for i in self.camera_items if i.key == "angle"), None)
                self.out.warn(item.loc if item else self.camera_loc,
                              f"camera `angle {v['angle']:g}` is a very narrow view; angles are "
                              "in degrees", f"for {v['angle']:g} radians write "
                              f"`angle {math.degrees(v['angle']):.4g}`")
            try:
                camera = Camera(location=v["location"], look_at=v["look_at"], angle=v["angle"],
                                width=int(width), height=int(height), sky=v["sky"],
                                orthographic=bool(v["orthographic"]))
            except ValueError as exc:
                self.out.error(self.camera_loc, f"impossible camera: {exc}")
        paths = self._paths_in_pixels(width, height) if width and height else {}
        placements = self._placements(paths)
        self._check_budget()
        self.out.raise_if_any()
        if not self.lights:
            self.out.warn(self.camera_loc, "the scene has no light; objects show only their ambient colour",
                          "add `light { location <-20, 30, -20> }`")
        return ir.Scene(
            source=self.sf.path, name=self.sf.path.stem, width=int(width), height=int(height),
            camera=camera, camera_loc=self.camera_loc, lights=tuple(self.lights),
            background=self.background, solids=tuple(self.solids.values()),
            models=tuple(self.models.values()), paths=tuple(paths.values()),
            placements=tuple(placements), warnings=tuple(self.out.warnings),
            animation=self.animation)

    def _check_budget(self) -> None:
        """The whole scene's estimate against the memory budget, named by its largest part."""
        total = limits.BASE_BYTES + sum(b for b, _, _ in self.estimates)
        if total > self.memory and not self.out.errors:
            need, loc, what = max(self.estimates, key=lambda e: e[0])
            self.out.error(loc, f"the scene needs about {limits.gigabytes(total)}; the memory "
                           f"budget is {limits.gigabytes(self.memory)} ({what} alone needs "
                           f"{limits.gigabytes(need)})",
                           "lower the counts of its largest parts, or raise the budget with "
                           "`--memory 8G`")

    def _estimate_placement(self, placement: ir.Placement) -> None:
        s = placement.settings
        rays = s.samples[0] * s.samples[1]
        refined = (s.refine or {}).get("method") != "off"  # every placement is refined by default
        triangles = len(placement.model.mesh.faces) * (REFINE_GROWTH if refined else 1)
        need = rays * limits.BYTES_PER_RAY + triangles * limits.BYTES_PER_MODEL_TRIANGLE
        self.estimates.append((need, placement.loc, f"placement `{placement.name}`"))

    def _paths_in_pixels(self, width: int, height: int) -> dict[str, ir.Path2D]:
        out = {}
        for name, p in self.paths.items():
            px = p.pixels * np.array([width, height]) if self.path_kinds[name] == "fractions" else p.pixels
            outside = (px[:, 0] < 0) | (px[:, 0] > width) | (px[:, 1] < 0) | (px[:, 1] > height)
            for i in np.flatnonzero(outside)[:5]:
                self.out.error(p.point_locs[i], f"point {i + 1} of path `{name}` is outside the "
                               f"{width}x{height} image",
                               "pixels run from <0, 0> (top left) to <width, height>")
            if not outside.any() and np.linalg.norm(np.diff(px, axis=0), axis=1).sum() < 1.0:
                self.out.error(p.loc, f"the points of path `{name}` are all in one place",
                               "a path needs at least two points a pixel or more apart")
                continue
            out[name] = replace(p, pixels=px)
        return out

    def _placements(self, paths: dict[str, ir.Path2D]) -> list[ir.Placement]:
        from ..animate.copies import expand_copies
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
            if (placement is not None and model is not None
                    and placement.appearance.smooth != model.appearance.smooth):
                placement = replace(placement, model=replace(
                    model, mesh=self._model_mesh(model, placement.appearance.smooth)))
            placement = keyed_placement(st, placement, self.animation, self.out)
            if placement is not None and model is not None and path is not None:
                for copy in expand_copies(placement, self.animation, self.out):
                    placements.append(copy)
                    self._estimate_placement(copy)
        return placements

