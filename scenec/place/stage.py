"""The placement stage: every `place` of a scene, in file order (DESIGN.md's pipeline).

sketch -> contact -> contact surface -> volume -> map and deform; a `solid yes` result joins
the ray-cast scene so later placements rest on it (stacking, the paper's snakes on text).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import ir
from ..camera import Camera
from ..geometry.mesh import Mesh
from ..geometry.ops import flat_mesh
from ..lang import limits
from ..lang.errors import Collector, Diagnostic, SceneError
from ..memory import release_freed, worth_releasing
from ..progress import NULL, Progress, as_progress
from ..raycast import Raycaster
from ..spline.trivariate import Trivariate
from ..threads import one_blas_thread
from .checks import Finding, cross_section, extrude_shear, section_distortion, section_scales, skin_contact
from .clearance import lift_out_of_terrain, outward_at_control_points, straight_rows
from .contact import ContactGrid, MissError, drape
from .deform import deform_measured, model_to_uvw
from .folds import check_folds, fold_warnings
from .settings import PlaceSettings
from .sketch import OffsetError, Sketch
from .springs import relax_placement
from .surface import crease_intervals, fit_contact_surface, round_concave
from .volume import build_volume


@dataclass
class Placed:
    """One placement's result: the deformed mesh and everything a report or export needs."""

    placement: ir.Placement
    mesh: Mesh
    volume: Trivariate
    uvw: np.ndarray
    sketch: Sketch
    contact: ContactGrid
    span: tuple[float, float]
    report: dict = field(default_factory=dict)


def _lattice_shape(settings: PlaceSettings) -> tuple[int, int, int]:
    if settings.lattice is not None:
        return tuple(settings.lattice)
    nu_s, nv_s = settings.samples
    p = settings.degree
    return max(p + 1, min(nu_s // 2, 64)), max(p + 1, min(nv_s // 2, 8)), 2


def _arc_length_u(volume: Trivariate, w: float, n: int = 1025) -> tuple[np.ndarray, np.ndarray]:
    """(u (n,), arc length (n,)) along the volume's line F(u, 1/2, w)."""
    u = np.linspace(0.0, 1.0, n)
    pts = volume.evaluate(np.stack([u, np.full(n, 0.5), np.full(n, w)], axis=1))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return u, s


def _neutral_height(model: Mesh) -> float:
    """The model's area-weighted centroid height as a fraction of its height: where its length
    is kept when it bends (a tube wrapped round a jar keeps its axis's length; its belly on the
    jar is shorter, its back longer)."""
    corners = model.vertices[model.faces]
    edges = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(edges, axis=1)
    low, high = model.bounds
    if not area.sum() or high[1] <= low[1]:
        return 0.5
    centroid_y = float((area * corners[:, :, 1].mean(axis=1)).sum() / area.sum())
    return float(np.clip((centroid_y - low[1]) / (high[1] - low[1]), 0.0, 1.0))


def probe_contact(volume: Trivariate, raycaster: Raycaster, span: tuple[float, float],
                  n: tuple[int, int] = (64, 9)) -> tuple[float, float, float]:
    """(largest gap, largest penetration, median gap) of the volume's bottom F(u, v, 0) over the span,
    probing the terrain along the lift direction F_w (Raycaster.offset_bounds)."""
    u = np.linspace(span[0], span[1], n[0])
    v = np.linspace(0.0, 1.0, n[1])
    uu, vv = np.meshgrid(u, v, indexing="ij")
    uvw = np.stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)], axis=1)
    points, jac = volume.evaluate_with_jacobian(uvw)
    up = jac[:, :, 2]
    height = np.linalg.norm(up, axis=1)
    up = up / np.where(height > 0, height, 1.0)[:, None]
    bound = raycaster.offset_bounds(points, up)  # > 0 inside the terrain, < 0 a gap below
    bound = bound[np.isfinite(bound)]
    if not bound.size:
        return 0.0, 0.0, 0.0
    return (float(max(0.0, -bound.min())), float(max(0.0, bound.max())),
            float(max(0.0, -np.median(bound))))


def _stages(settings: PlaceSettings) -> list[str]:
    """The stages place_one laps through, in order: what its progress bar counts."""
    return (["sketch", "contact", "surface"] + (["springs"] if settings.springs is not None else [])
            + ["clearance", "volume", "map"]
            + (["refine"] if (settings.refine or {}).get("method") != "off" else [])
            + ["deform", "folds", "probe"])


class _Run:
    """One placement's bookkeeping: seconds per stage, warnings printed and reported, and its
    progress (a bar over the stages, each stage's seconds)."""

    def __init__(self, placement: ir.Placement, out: Collector, progress: Progress = NULL):
        self.placement, self.out, self.progress = placement, out, progress
        self.timings: dict[str, float] = {}
        self.warnings: list[dict] = []
        self._stages = _stages(placement.settings)
        self.large = worth_releasing(len(placement.model.mesh.faces))
        self.bar = progress.task(f"place {placement.name}", total=len(self._stages), unit="stage")
        self.bar.advance(0, stage=self._stages[0])
        self._clock = time.perf_counter()

    def lap(self, name: str) -> None:
        if self.large:  # the stage's temporaries, before the next stage's (scenec/memory.py)
            release_freed()
        now = time.perf_counter()
        self.timings[name] = round(now - self._clock, 4)
        self._clock = now
        self.progress.timing(f"place {self.placement.name}: {name}", self.timings[name])
        if name in self._stages:  # a stage _stages does not list is timed, not counted
            following = self._stages[self._stages.index(name) + 1:]
            self.bar.advance(1, stage=following[0] if following else "")
            if not following:
                self.bar.close()

    def task(self, stage: str, total: int | None, unit: str):
        """A bar for the steps inside one stage (springs iterations, clearance and refinement
        rounds), below the placement's bar."""
        return self.progress.task(f"  {stage}", total=total, unit=unit)

    def warn(self, key: str | None, message: str, hint: str = "") -> None:
        """A located warning at the `place` line's key (or the line itself), also in report.json."""
        loc = self.placement.setting_locs.get(key, self.placement.loc) if key else self.placement.loc
        self.out.warn(loc, f"place `{self.placement.name}`: {message}", hint)
        self.warnings.append({"message": message, "hint": hint})


def _contact(camera: Camera, raycaster: Raycaster, placement: ir.Placement, sketch: Sketch,
             half_width: tuple[str, float], height: float,
             route_raycaster: Raycaster | None = None) -> ContactGrid:
    s = placement.settings
    try:
        return drape(camera, raycaster, sketch, half_width, height, s.samples, s.on_miss,
                     route_raycaster)
    except OffsetError as exc:
        loc = placement.setting_locs.get("width", placement.loc)
        raise SceneError([Diagnostic(loc, str(exc), "use a smaller `width`, or sketch a gentler "
                                     "bend there")]) from None
    except MissError as exc:
        hint = "move the path onto the terrain" + ("" if s.on_miss != "error" else
                                                    ", or set `on_miss floor` or `on_miss extend`")
        raise SceneError([Diagnostic(placement.loc, f"path `{placement.path.name}`: {exc}",
                                     hint)]) from None


_SEEN_TABLE = 2049  # samples of a SeenRoute's centre line, for its image arc length


@dataclass(frozen=True)
class SeenRoute:
    """A copy's route as the camera sees it, in the place of the sketch for its springs: the
    image of the contact surface's centre line S(u, 1/2), by its arc length in the image (as a
    sketch's parameter is: springs.py lays its taut and rigid starts out over that coordinate,
    in which a straight line in the world is straight).

    A row's later copy does not lie where the path was sketched: its route was found on the
    terrain under the row and lifted onto the earlier copies (contact.drape's route_raycaster),
    so it is seen above the sketch. The springs move each mass along the camera ray through the
    sketch at its row (§3.2); through the sketch, those rays pass in front of the lifted route
    (by the stack's height over the tangent of the camera's elevation), and the masses started
    off their route and relaxed onto the near side of the copy below. Through this curve each
    ray passes through its row's own centre, as they do for a placement sketched where it lies.
    Same interface as sketch.Sketch's evaluate (what springs.py reads)."""

    camera: Camera
    ctrl: np.ndarray  # (nu, nv, 3)
    knots_u: np.ndarray
    knots_v: np.ndarray
    pu: int
    pv: int
    u: np.ndarray  # (_SEEN_TABLE,) the surface's u
    s: np.ndarray  # (_SEEN_TABLE,) the image arc length there, 0 .. 1, increasing

    @classmethod
    def of(cls, camera: Camera, ctrl, knots_u, knots_v, pu: int, pv: int) -> SeenRoute:
        route = cls(camera, ctrl, knots_u, knots_v, pu, pv, np.zeros(0), np.zeros(0))
        u = np.linspace(0.0, 1.0, _SEEN_TABLE)
        pixels = camera.project(route._centre(u))[0]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pixels, axis=0), axis=1))])
        arc = arc / max(float(arc[-1]), 1e-300) + 1e-9 * u  # strictly increasing for interp
        return replace(route, u=u, s=arc / arc[-1])

    def at(self, u: np.ndarray) -> np.ndarray:
        """(m,) the sketch parameter (image arc length) of the surface's u (m,)."""
        return np.interp(u, self.u, self.s)

    def _centre(self, u: np.ndarray) -> np.ndarray:
        from ..spline.basis import basis_matrix

        nu, nv, _ = self.ctrl.shape
        along = (basis_matrix(self.knots_u, self.pu, u) @ self.ctrl.reshape(nu, -1)).reshape(len(u), nv, 3)
        return np.einsum("l,kld->kd", basis_matrix(self.knots_v, self.pv, np.array([0.5]))[0], along)

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At (m,) sketch parameters t: pixels (m, 2), unit image normals (m, 2) as Sketch's
        (the tangent turned +90 degrees), curvature (m,) zeros (springs.py reads none)."""
        u = np.interp(np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0), self.s, self.u)
        step = 1e-4
        pixels = self.camera.project(self._centre(u))[0]
        ahead = self.camera.project(self._centre(np.minimum(u + step, 1.0)))[0]
        behind = self.camera.project(self._centre(np.maximum(u - step, 0.0)))[0]
        tangent = ahead - behind
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
        return pixels, np.stack([-tangent[:, 1], tangent[:, 0]], axis=1), np.zeros(len(u))


def _springs(run: _Run, ctrl, knots_u, knots_v, pu, pv, camera, raycaster, sketch, grid, height,
             warm: dict | None = None, lifted_route: bool = False):
    """§3.2's relaxation of the contact surface (springs.py), when the placement asks for it;
    warm: the relaxation's state from the previous frame of an animation, updated;
    lifted_route: the route was lifted onto earlier copies of a row, so the masses' rays go
    through the route as seen (SeenRoute), not through the sketch."""
    s = run.placement.settings
    route_u = grid.route_u
    if lifted_route:
        sketch = SeenRoute.of(camera, ctrl, knots_u, knots_v, pu, pv)
        route_u = sketch.at(grid.u)
    with run.task("springs", s.springs["steps"], "it") as task:
        relaxed = relax_placement(ctrl, knots_u, knots_v, pu, pv, camera, raycaster, sketch, grid.u,
                                  route_u, s.springs, s.volume, height, tick=task.advance,
                                  warm=warm)
    for message, hint in relaxed.warnings:
        run.warn("springs", message, hint)
    return relaxed


def _span(run: _Run, volume: Trivariate, length: float) -> tuple[float, float]:
    """Where the model lies along u: the `span` key, or its own length from the start, measured
    at its neutral height."""
    s = run.placement.settings
    if s.span is not None:
        return tuple(s.span)
    u, arc = _arc_length_u(volume, _neutral_height(run.placement.model.mesh))
    if length > arc[-1]:
        run.warn(None, f"model `{run.placement.model.name}` ({length:.3g} long) is longer than the "
                 f"path on the terrain ({arc[-1]:.3g}); it is squeezed to fit",
                 "sketch a longer path, or set `span 0 1` to say so")
        return (0.0, 1.0)
    return (0.0, float(np.interp(length, arc, u)))


CLEARANCE_ROUNDS = 30  # lift_out_of_terrain's rounds at most
DEFAULT_REFINE_TOLERANCE = 0.01  # of the height: every placement is refined this finely by default


def _refine(run: _Run, volume: Trivariate, model: Mesh, uvw: np.ndarray, height: float):
    """§4.2's certified refinement (refine/): a model's long triangles bend with the volume
    (a box car over a bump cuts into it otherwise), to `tolerance` or 1% of the height, making
    no more triangles than the memory budget leaves the placement (ir.RefineBudget)."""
    from .refine import RefineOptions, refine

    keys = dict(run.placement.settings.refine or {"method": "maxerror", "faces": False})
    if keys.get("tolerance") is None:
        keys["tolerance"] = DEFAULT_REFINE_TOLERANCE * height
    options = RefineOptions.from_dict(keys)
    budget = run.placement.refine_budget
    if budget is not None:
        options = replace(options, max_triangles=budget.triangles)
    with run.task("refine", None, "round") as task:
        model, uvw, report = refine(volume, model, uvw, options, tick=task.advance)
    if report.get("stopped_by") == "triangles" and budget is not None:
        _warn_refine_cap(run, report, budget)
    elif not report.get("converged", True):
        run.warn("refine", "refinement stopped at its round or triangle cap with "
                 f"{report.get('edges_over_tolerance', '?')} edges over the tolerance",
                 "raise `tolerance`, or give the model more triangles to start with")
    return model, uvw, report


def _warn_refine_cap(run: _Run, report: dict, budget: ir.RefineBudget) -> None:
    """Refinement stopped before a round that would pass the triangles the memory budget (or
    the per-object limit) leaves it: say which, and what would let it go on."""
    made = f"refinement stopped at {report['triangles_out']:,} triangles"
    over = f"{report['edges_over_tolerance']:,} edges are over the tolerance"
    if budget.by == "limit":
        run.warn("refine", f"{made}: another round would pass the limit of "
                 f"{budget.triangles:,} triangles per object; {over}", "raise `tolerance`")
        return
    shared = "" if budget.sharing == 1 else f", shared by {budget.sharing} refined placements"
    flag = limits.memory_flag(2 * budget.memory)
    room, _ = limits.refine_cap(report["triangles_in"],
                                limits.parse_memory(flag.split()[1]) - budget.loaded, budget.sharing)
    run.warn("refine", f"{made}: another round would pass the {budget.triangles:,} that the "
             f"memory budget ({limits.gigabytes(budget.memory)}{shared}) leaves it; {over}",
             f"raise `tolerance`, or the budget: `{flag}` leaves it about {room:,} triangles")


def _volume_warnings(run: _Run, record: dict) -> None:
    """F2's fold limit (volume.py): smoothing its normals is reported; lowering its height,
    which squashes the model there, is also a warning."""
    if record.get("offset_limited"):
        u0, u1 = record.get("offset_limited_u") or (0.0, 1.0)
        run.warn("height", f"volume offset: the height is lowered to {record['offset_min_height']:.3g} at "
                 f"{record['offset_limited']} control points (u {u0:.2f}..{u1:.2f}) so the volume "
                 "does not fold; the model is squashed there",
                 "lower `height`, or sketch the path over gentler terrain")


@dataclass
class _Surface:
    """The contact surface S(u, v) = F(u, v, 0) after springs and clearance (§3.1, §3.2)."""

    grid: ContactGrid
    ctrl: np.ndarray  # (nu, nv, 3)
    knots_u: np.ndarray
    knots_v: np.ndarray
    pu: int
    pv: int
    outward: np.ndarray  # (nu, nv, 3) terrain normals at the control points
    figures: dict  # report.json's contact figures of this stage
    springs: dict | None
    bridged: np.ndarray  # (k, 2) u-intervals where springs lifted the strip off the terrain


def _contact_surface(run: _Run, camera: Camera, raycaster: Raycaster, sketch: Sketch,
                     half_width: tuple[str, float], height: float,
                     warm: dict | None = None, route_raycaster: Raycaster | None = None) -> _Surface:
    """Route and strip on the terrain (contact.py), S fitted through them (surface.py), relaxed
    (springs), filled where an offset volume would fold, and lifted out of the terrain."""
    s = run.placement.settings
    grid = _contact(camera, raycaster, run.placement, sketch, half_width, height, route_raycaster)
    run.lap("contact")
    nu, nv, _ = _lattice_shape(s)
    pu, pv = min(s.degree, nu - 1), min(s.degree, nv - 1)
    ctrl, knots_u, knots_v, _ = fit_contact_surface(grid.points, nu, nv, pu, pv)
    run.lap("surface")
    springs_report, bridged = None, np.zeros((0, 2))
    if s.springs is not None:
        lifted_route = route_raycaster is not None and route_raycaster is not raycaster
        relaxed = _springs(run, ctrl, knots_u, knots_v, pu, pv, camera, raycaster, sketch, grid, height,
                           warm, lifted_route)
        ctrl, knots_u, knots_v = relaxed.ctrl, relaxed.knots_u, relaxed.knots_v
        # u is the relaxed strip's arc length now: the grid's rows keep their place on it
        moved_u = relaxed.remap(grid.u)
        grid = replace(grid, u=moved_u, normals=relaxed.outward(moved_u, grid.normals))
        springs_report, bridged = relaxed.report, relaxed.bridged()
        run.lap("springs")
    outward = outward_at_control_points(grid.u, grid.normals, knots_u, pu, nv)
    rounded = 0
    if s.volume == "offset":  # Eq. 6 folds where S bends concavely more tightly than h
        ctrl, rounded = round_concave(ctrl, outward, height)
    # the springs laid straight rows across (springs_rows.rest_across): they lift and tilt whole
    straight = straight_rows(ctrl, height) if s.springs is not None else None
    with run.task("clearance", CLEARANCE_ROUNDS, "round") as task:
        ctrl, lifted, penetration = lift_out_of_terrain(ctrl, knots_u, knots_v, pu, pv, outward,
                                                        raycaster, s.clearance * height,
                                                        max_rounds=CLEARANCE_ROUNDS, tick=task.advance,
                                                        straight=straight,
                                                        reach=height + 2.0 * grid.half_width)
    if springs_report is not None:
        springs_report.update(lifted=lifted, penetration=penetration)
    run.lap("clearance")
    figures = {"surface_penetration": penetration, "control_points_lifted": lifted,
               "control_points_rounded": rounded}
    return _Surface(grid, ctrl, knots_u, knots_v, pu, pv, outward, figures, springs_report, bridged)


@dataclass
class _Deformed:
    """The volume over S and the model mapped through it (§3.3, §4.1, §4.2)."""

    volume: Trivariate
    span: tuple[float, float]
    mesh: Mesh
    uvw: np.ndarray  # (n, 3) the emitted vertices' parameters
    model_from_uvw: np.ndarray  # A of model_to_uvw: the model's frame from (u, v, w)
    volume_record: dict
    refine: dict | None
    distortion: np.ndarray  # (n,) checks.cross_section's figure at the emitted vertices
    det_f: np.ndarray  # (n,) det J_F at the emitted vertices (the fold check's count)


def _volume(run: _Run, camera: Camera, surface: _Surface, height: float) -> tuple[Trivariate, dict]:
    """F1 or F2 over S (volume.py) and its record (report.json's volume_limits)."""
    s = run.placement.settings
    record: dict = {}
    volume = build_volume(surface.ctrl, surface.knots_u, surface.knots_v, s.degree, camera, height,
                          s.volume, _lattice_shape(s)[2], record=record, outward=surface.outward)
    return volume, record


def _deform_model(run: _Run, camera: Camera, surface: _Surface, volume: Trivariate, record: dict,
                  height: float, length: float) -> _Deformed:
    """The model over the volume: its span along u, refinement, deformation."""
    s = run.placement.settings
    model = run.placement.model.mesh
    _volume_warnings(run, record)
    run.lap("volume")
    # x -> u, z -> v, y -> w keeps the model unmirrored when (F_u x F_v) . F_w < 0
    _, jac = volume.evaluate_with_jacobian(np.array([[0.5, 0.5, 0.0]]))
    flip_v = bool(np.dot(np.cross(jac[0, :, 0], jac[0, :, 1]), jac[0, :, 2]) > 0)
    span = _span(run, volume, length)
    uvw, A = model_to_uvw(model, span, flip_v, run.placement.model.frame_box)
    run.lap("map")
    refine_report = None
    if (s.refine or {}).get("method") != "off":
        model, uvw, refine_report = _refine(run, volume, model, uvw, height)
        run.lap("refine")
    low, high = run.placement.model.frame_box
    scale_y, scale_z = section_scales(height, surface.grid.half_width, high - low)
    mesh, distortion, det_f = deform_measured(
        volume, model, uvw, A, lambda total: section_distortion(total, scale_y, scale_z))
    if run.placement.appearance.smooth <= 0:  # `smooth flat`: the deformed triangles' own normals
        corners = mesh.faces.reshape(-1)
        uvw, distortion, det_f = uvw[corners], distortion[corners], det_f[corners]
        mesh = flat_mesh(mesh)
    run.lap("deform")
    return _Deformed(volume, span, mesh, uvw, A, record, refine_report, distortion, det_f)


def _check_result(run: _Run, camera: Camera, raycaster: Raycaster, surface: _Surface,
                  result: _Deformed, height: float, extent: np.ndarray) -> dict:
    """The emitted mesh against the terrain and the asked-for shape (folds.py, checks.py); each
    figure past its limit becomes a located warning. Returns report.json's figures."""
    s, grid = run.placement.settings, surface.grid
    volume, span, uvw = result.volume, result.span, result.uvw
    folds = check_folds(volume, span, camera, det_at_vertices=result.det_f)
    for message, hint in fold_warnings(folds, s.volume):
        run.warn("height", message, hint)
    run.lap("folds")
    gap, probe_penetration, median_gap = probe_contact(volume, raycaster, span)
    skin, findings = skin_contact(result.mesh, uvw, grid.u, grid.normals, raycaster, camera, height,
                                  near_crease=np.concatenate([crease_intervals(grid.points, grid.u, height),
                                                              surface.bridged]),
                                  must_touch=not len(surface.bridged))
    section, distorted = cross_section(volume, uvw, result.model_from_uvw,
                                       *section_scales(height, grid.half_width, extent), camera,
                                       result.mesh.vertices, distortion=result.distortion)
    findings += [distorted] if distorted else []
    nowhere = skin["bottom_samples"] and skin["bottom_unsupported"] == skin["bottom_samples"]
    if nowhere and median_gap > height:
        # no part of the bottom near the terrain, and the volume's bottom a height or more above
        # it in the median: the model hangs in the air (springs holding it up over a silhouette)
        findings.append(Finding(f"the model rests nowhere: its bottom is {median_gap:.3g} above the "
                                f"terrain in the median ({median_gap / height:.1f} times its height)",
                                "sketch the path over the terrain, or lower `stiffness` if springs "
                                "hold it up", span[0], span[1], None))
    shear = None
    if s.volume == "extrude":
        shear, sheared = extrude_shear(volume, grid.u, grid.normals, span, camera)
        findings += [sheared] if sheared else []
    for finding in findings:
        run.warn(None, finding.text(), finding.hint)
    run.lap("probe")
    contact = {"largest_gap": gap, "median_gap": median_gap,
               "largest_penetration": probe_penetration, **surface.figures,
               "skin": skin, "extrude_shear_degrees": shear}
    return {"contact": contact, "cross_section": section, "folds": folds.as_dict()}


def _surface_key(camera: Camera, raycaster: Raycaster, route_raycaster: Raycaster | None,
                 placement: ir.Placement, half_width: tuple[str, float], height: float) -> tuple:
    """All that a placement's contact surface and volume depend on when it has no springs (whose
    warm start carries each frame's rest state into the next): the camera, the terrain, the
    path, the settings but the span (which places the model in the volume, later), and the
    model only through the strip's half-width and the height. A keyed span or a row of copies
    changes nothing here, so their frames and copies share one surface and volume, the same
    arrays the stages would make again (ant_row: 18 placements, one surface)."""
    return (id(camera), id(raycaster), id(route_raycaster), id(placement.path),
            repr(replace(placement.settings, span=None)), half_width, height)


@one_blas_thread()
def place_one(camera: Camera, raycaster: Raycaster, placement: ir.Placement,
              out: Collector, progress: Progress = NULL, warm: dict | None = None,
              route_raycaster: Raycaster | None = None, shared: dict | None = None) -> Placed:
    """One `place` block, stage by stage (DESIGN.md's pipeline; the paper's §3.1, §3.2, §4.2).
    warm: state carried from one frame of an animation to the next (the springs' rest state);
    route_raycaster: the terrain the path's route is found on when it is not `raycaster` (a
    copy of a row: row_terrain); shared: contact surfaces and volumes already made, by
    _surface_key, for an animation's frames and copies to reuse (None: make them).
    BLAS runs on one thread throughout: a placement's products are small or skinny (the det J
    certificate's tensordots, (n, 3) by 3 x 3), and OpenBLAS waking a second thread for each
    cost more than it saved (snake_stairs: the volume and folds stages 0.31 -> 0.17 s)."""
    s = placement.settings
    run = _Run(placement, out, progress)
    model = placement.model.mesh
    low, high = placement.model.frame_box
    extent = high - low
    half_width = s.width or ("world", float(max(extent[2], 1e-6)) / 2.0)
    height = s.height or float(max(extent[1], 1e-6))
    made = (shared or {}).get(("sketch", id(placement.path)))
    sketch = made[1] if made else Sketch.through(placement.path.pixels)
    if shared is not None and not made:  # frozen, from the path alone: its frames share it
        shared[("sketch", id(placement.path))] = (placement.path, sketch)
    run.lap("sketch")
    key = None if shared is None or s.springs is not None else _surface_key(
        camera, raycaster, route_raycaster, placement, half_width, height)
    if key in (shared or {}):
        surface, volume, record = shared[key][1:]
        for stage in ("contact", "surface", "clearance"):  # done: the bar counts them
            run.lap(stage)
    else:
        surface = _contact_surface(run, camera, raycaster, sketch, half_width, height, warm,
                                   route_raycaster)
        volume, record = _volume(run, camera, surface, height)
        if key is not None:  # the objects the key names by id stay alive with it
            shared[key] = ((camera, raycaster, route_raycaster, placement.path), surface, volume,
                           record)
    result = _deform_model(run, camera, surface, volume, dict(record), height, float(extent[0]))
    checked = _check_result(run, camera, raycaster, surface, result, height, extent)
    grid, volume, span = surface.grid, result.volume, result.span
    report = {
        "model": placement.model.name, "path": placement.path.name,
        "line": placement.loc.line if placement.loc else None,
        "rays": int(grid.missed.size), "missed": int(grid.missed.sum()),
        "hidden": int(grid.hidden.sum()), "unsupported": int(grid.unsupported.sum()),
        "lattice": list(volume.shape), "degrees": list(volume.degrees),
        "span": [round(span[0], 6), round(span[1], 6)],
        "half_width_px": [round(float(grid.half_width_px.min()), 3),
                          round(float(grid.half_width_px.max()), 3)],
        "height": height, "volume": s.volume,
        "triangles_in": int(len(model.faces)), "triangles_out": int(len(result.mesh.faces)),
        **checked,
        "volume_limits": result.volume_record,
        "springs": surface.springs,
        "refine": result.refine,
        "warnings": run.warnings,
        "seconds": run.timings,
    }
    return Placed(placement, result.mesh, volume, result.uvw, sketch, grid, span, report)


def row_terrain(placement: ir.Placement, raycaster: Raycaster,
                rows: dict[str, Raycaster]) -> Raycaster | None:
    """The terrain a copy's route is found on: what lay under its row before the first copy
    (`rows` remembers it per row, filled as the copies are placed in order). The path was
    sketched on that terrain; through the earlier copies' top and near side, as the camera sees
    them, a later copy's route runs beside the copy it should rest on (copies.py). None for a
    placement that is no copy."""
    return rows.setdefault(placement.row, raycaster) if placement.row else None


def run_placements(scene: ir.Scene, progress: Progress | None = None) -> tuple[list[Placed], list]:
    """Every placement in file order (an animation's at frame 0: `preview`, `export`); returns
    the results and the warnings they raised.
    progress: a Progress (scenec/progress.py), a callable taking a message, or None."""
    progress = as_progress(progress)
    clock = time.perf_counter()
    raycaster = Raycaster([solid.mesh for solid in scene.solids])
    progress.timing("ray-cast scene (Embree)", round(time.perf_counter() - clock, 4))
    out = Collector()
    results: list[Placed] = []
    rows: dict[str, Raycaster] = {}
    for i, placement in enumerate(scene.placements):
        if not placement.present_at(0):  # a copy of a keyed `copies` that frame 0 lacks
            continue
        progress.message(f"scenec: placing {placement.name} ({i + 1}/{len(scene.placements)})")
        placed = place_one(scene.sketch_camera(placement.path), raycaster, placement, out, progress,
                           route_raycaster=row_terrain(placement, raycaster, rows))
        results.append(placed)
        if placement.settings.solid:
            raycaster = raycaster.with_mesh(placed.mesh)
    return results, out.warnings
