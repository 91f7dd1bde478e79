"""Mass-springs (§3.2): bridging a gap, sag against stiffness, stability, and a contact surface
that never cuts into the terrain, all measured with independent Embree probes."""

from __future__ import annotations

import numpy as np
import pytest

from scenec.place.springs import SpringSettings, stable_timestep
from scenec.raycast import Raycaster
from tests.place.test_placement import _compile

GAP = """
image  { width 240 height 80 }
camera { location <0, 20, 0>  look_at <0, 0, 0>  angle 40  sky <0, 0, 1>  orthographic }
light  { location <0, 30, 0> }
solid floor { plane { size 60 } }
solid left  { box { corner1 <-7, 0, -2>  corner2 <-1, 1, 2> } }
solid right { box { corner1 <1, 0, -2>  corner2 <7, 1, 2> } }
model rug { rug { length 8  width 1  thickness 0.05 } }
path across { fractions <0.1, 0.5> <0.9, 0.5> }
"""


def _bottom_over_gap(result) -> float:
    placed = result.placed[0]
    v = placed.mesh.vertices
    bottom = placed.uvw[:, 2] < 1e-9
    middle = bottom & (np.abs(v[:, 0]) < 0.2)
    return float(v[middle, 1].min())


def _place(tmp_path, settings: str):
    text = GAP + f"place rug along across {{ volume extrude  height 0.1  span 0 1  {settings} }}\n"
    return _compile(text, tmp_path)


def test_without_springs_the_rug_follows_the_hits_into_the_gap(tmp_path):
    assert _bottom_over_gap(_place(tmp_path, "")) < 0.2


def test_stiff_springs_bridge_the_gap(tmp_path):
    result = _place(tmp_path, "springs { stiffness 200 }")
    assert _bottom_over_gap(result) >= 0.95
    report = result.report["placements"]["rug_along_across"]["springs"]
    assert report["converged"] and report["steps"] > 0


def test_sag_decreases_monotonically_with_stiffness(tmp_path):
    heights = [_bottom_over_gap(_place(tmp_path / str(k), f"springs {{ stiffness {k} }}"))
               for k in (0.5, 2, 8, 32, 128)]
    assert all(b > a for a, b in zip(heights, heights[1:], strict=False)), heights
    assert heights[0] < 0.9


@pytest.mark.parametrize("stiffness", [1e-3, 1e-1, 10, 1e3, 1e4])
def test_stiffness_sweep_is_stable(tmp_path, stiffness):
    result = _place(tmp_path, f"springs {{ stiffness {stiffness} bending {stiffness / 10} }}")
    mesh = result.placed[0].mesh
    assert np.isfinite(mesh.vertices).all()
    assert mesh.vertices[:, 1].max() < 1.5  # nothing flew away
    assert mesh.vertices[:, 1].min() > -1e-6  # nothing fell through the floor


def test_unstable_timestep_is_corrected_with_a_warning(tmp_path):
    result = _place(tmp_path, "springs { stiffness 50 timestep 10 }")
    assert any("would be unstable" in w.message for w in result.warnings)
    assert np.isfinite(result.placed[0].mesh.vertices).all()


def test_timestep_is_within_the_stability_limit():
    settings = SpringSettings(stiffness=10.0, bending=2.0, mass=0.5)
    dt = stable_timestep(settings, 0.2, 0.1)
    omega2 = (10 * (4 / 0.04 + 4 / 0.01) + 2 * (16 / 0.2**4 + 16 / 0.1**4)) / 0.5
    assert dt == pytest.approx(1 / np.sqrt(omega2)) and dt < 2 / np.sqrt(omega2)


STAIRS = """
image  { width 200 height 150 }
camera { location <-4, 3, -2.5>  look_at <1, 0.6, 0>  angle 50 }
light  { location <-10, 14, -8> }
solid floor { plane { size 40 } }
solid stairs { stairs { steps 4  width 3.5  depth 0.5  rise 0.3 } }
model rug { rug { length 3  width 0.8  thickness 0.03 } }
path up { pixels <45, 115> <100, 78> <138, 50> }
"""


@pytest.mark.parametrize("springs", ["", "springs { stiffness 20 bending 0.01 }"])
def test_contact_surface_never_cuts_into_the_stairs(tmp_path, springs):
    """Dense samples of F(u, v, 0), judged by trimesh's signed distance to the stairs (positive
    inside) and by the floor's height: nowhere deeper than the clearance, 1% of the height."""
    import trimesh

    text = STAIRS + f"place rug along up {{ height 0.1 {springs} }}\n"
    result = _compile(text, tmp_path)
    placed = result.placed[0]
    tolerance = 0.01 * 0.1
    u = np.linspace(0, 1, 240)
    v = np.linspace(0, 1, 24)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    points = placed.volume.evaluate(np.stack([uu.ravel(), vv.ravel(), np.zeros(uu.size)], axis=1))
    stairs = next(s for s in _solids(tmp_path, text) if s.name == "stairs").mesh
    solid = trimesh.Trimesh(stairs.vertices, stairs.faces, process=True)
    assert solid.is_watertight
    depth = trimesh.proximity.signed_distance(solid, points)
    assert depth.max() < tolerance + 1e-9, depth.max()
    assert points[:, 1].min() > -tolerance - 1e-9


def test_masses_never_end_below_the_terrain(tmp_path):
    """relax() alone: a net dropped onto two blocks and the floor between them; every mass ends
    on or above the closed-form terrain (floor y = 0, block tops y = 1), none fell through."""
    from scenec.place.springs import relax

    scene = _scene_of(tmp_path, GAP)
    raycaster = Raycaster([s.mesh for s in scene.solids])
    x, z = np.meshgrid(np.linspace(-6, 6, 40), np.linspace(-0.5, 0.5, 5), indexing="ij")
    ctrl = np.stack([x, np.full_like(x, 1.5), z], axis=-1)
    dirs = np.tile([0.0, 1.0, 0.0], x.shape + (1,))
    for k in (1e-3, 1e-1, 1.0, 10.0, 1e3, 1e4):
        out, stats = relax(ctrl, dirs, raycaster, SpringSettings(stiffness=k, bending=k / 10,
                                                                  neighborhood=40, threshold=0.0,
                                                                  steps=5000))
        terrain = np.where(np.abs(out[..., 0]) >= 1.0, 1.0, 0.0)
        assert (out[..., 1] >= terrain - 1e-9).all(), k
        assert np.isfinite(out).all() and stats["steps"] > 0
        # the energy (sampled every 50 steps) never grows: damping and collisions only remove it
        energy = np.array(stats["energy"])
        assert len(energy) >= 1 and np.isfinite(energy).all()
        assert (np.diff(energy) <= 1e-9 * (1 + np.abs(energy).max())).all(), (k, energy[:8])


def _scene_of(tmp_path, text):
    from tests.place.test_placement import _scene

    return _scene(text, tmp_path / "terrain")


def _solids(tmp_path, text):
    return _scene_of(tmp_path, text).solids


def test_linear_system_matches_the_force_formula():
    """The sparse K s + c of the time loop equals the forces derived from positions."""
    from scenec.place.springs import _spring_acceleration, linear_system

    rng = np.random.default_rng(3)
    ctrl = np.stack(np.meshgrid(np.linspace(0, 3, 9), [0.0], np.linspace(0, 1, 5), indexing="ij"),
                    axis=-1)[:, 0] + rng.normal(0, 0.05, (9, 5, 3))
    dirs = rng.normal([0, 1, 0.2], 0.2, (9, 5, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    offsets = rng.normal(0, 0.1, (9, 5))
    K, c = linear_system(ctrl, dirs, 3.0, 0.2, 2.0, 1.5, 0.4, 0.25)
    direct = _spring_acceleration(ctrl + offsets[..., None] * dirs, dirs, 3.0, 0.2, 2.0, 1.5, 0.4, 0.25)
    assert np.allclose(K @ offsets.ravel() + c, direct.ravel(), atol=1e-10)


def test_springs_along_the_normal_bridge_worse_than_along_the_ray(tmp_path):
    """`direction normal` (the paper's F2 masses) works, but at the gap's walls the normals of
    the contact surface turn sideways and those masses slide instead of rising: the reason the
    default is `ray`. Both stay finite and out of the terrain."""
    def bottom(direction):
        result = _compile(GAP + "place rug along across { height 0.1  span 0 1  volume offset  "
                          f"springs {{ stiffness 200  direction {direction} }} }}\n",
                          tmp_path / direction)
        assert np.isfinite(result.placed[0].mesh.vertices).all()
        return _bottom_over_gap(result)

    along_ray, along_normal = bottom("ray"), bottom("normal")
    assert along_ray >= 0.95 and along_normal < along_ray
    with pytest.raises(Exception, match="`direction` takes `ray` or `normal`"):
        _compile(GAP + "place rug along across { springs { direction sideways } }\n", tmp_path / "bad")
