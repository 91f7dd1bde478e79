"""A fast subset of bench/springs.py's sweep (issue 10), measured outside the pipeline: the tube's
rings against its radius, its bottom against the terrain with trimesh's closest points
(scenec.measure), its belly over the gap and its length from the mesh itself."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from scenec import measure
from scenec.compile import compile_scene
from scenec.lang.parse import SceneFile, parse_text
from scenec.lang.resolve import resolve
from tests.place.test_springs import _ring_errors

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_springs", ROOT / "bench" / "springs.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

CELLS = [("gap", 35, 1000, 2), ("gap", 60, 20, 0), ("table", 35, 20, 2), ("table", 15, 100, 0),
         ("stairs", 60, 20, 2), ("bump", 60, 20, 0), ("sphere", 60, 100, 2)]


@pytest.mark.parametrize("terrain, elevation, stiffness, bending", CELLS,
                         ids=[f"{t}/e{e}/k{k}/b{b}" for t, e, k, b in CELLS])
def test_sweep_cell_meets_issue_10s_targets(tmp_path, terrain, elevation, stiffness, bending):
    text = bench._scene_text(terrain, elevation, f"springs {{ stiffness {stiffness} bending {bending} }}")
    path = tmp_path / "s.place"
    path.write_text(text)
    scene = resolve(SceneFile(path, parse_text(text, str(path)), (path,)))
    placed = compile_scene(scene, tmp_path / "out", "s.place").placed[0]
    report, h = placed.report, placed.report["height"]
    assert report["springs"]["converged"], report["springs"]["failed"]
    # keeps its shape: every ring round to 3% on average and 10% at most (the two end rings
    # hold the caps' centres)
    rings = _ring_errors(placed, (-np.inf, np.inf))[1:-1]
    assert rings.size > 20 and rings.mean() <= 0.03 and rings.max() <= 0.10, (rings.mean(), rings.max())
    # rests on its supports: its lowest ring touches the terrain (to 2% of h), and on the blocks
    # and the table top it lies on them (median gap 2% of h; a stiff tube over stair noses or a
    # bump touches them along a line and stands over the treads and the floor beside them)
    terrains = [measure.terrain(s.mesh.vertices, s.mesh.faces) for s in scene.solids]
    u, w = np.round(placed.uvw[:, 0], 6), placed.uvw[:, 2]
    order = np.lexsort((w, u))  # each ring's (same u) lowest vertex first
    lowest = order[np.r_[True, np.diff(u[order]) != 0]]
    gaps = measure._nearest(terrains, placed.mesh.vertices[lowest])
    assert gaps.min() <= 0.02 * h, gaps.min() / h
    mesh = measure.trimesh.Trimesh(placed.mesh.vertices, placed.mesh.faces, process=False)
    rest = measure.rest(placed.mesh.vertices, mesh, terrains, h, index=lowest)
    if terrain in ("gap", "table"):
        assert rest["rest_points"] > 10 and rest["rest_median"] <= 2.0, rest
    # its length is the model's (slice centroids along u, as the bench measures it)
    m = bench.measure(type("Result", (), {"placed": [placed]})(), terrain)
    assert abs(m["length"]) <= 5.0, m["length"]
    if terrain == "gap":  # stiff, it bridges at the blocks' height
        assert m["belly"] >= 0.95 * 1.5, m["belly"]


ROUND = [("bump", 35, 0, 2), ("sphere", 35, 0, 2), ("sphere", 15, 0, 8)]


@pytest.mark.parametrize("terrain, elevation, stiffness, bending", ROUND,
                         ids=[f"{t}/e{e}/k{k}/b{b}" for t, e, k, b in ROUND])
def test_a_tube_without_stiffness_stays_round_across_a_ball(tmp_path, terrain, elevation, stiffness,
                                                            bending):
    """Bending alone (stiffness 0) over a ball or a bump: the tube is as high as the strip is
    wide, so its rows lie straight across (its body holds its section), not round the ball
    across the strip, which sheared its rings by the angle the ball turns over the strip's width
    (2.8-90% on these cells before, against the tube's radius)."""
    text = bench._scene_text(terrain, elevation, f"springs {{ stiffness {stiffness} bending {bending} }}")
    path = tmp_path / "s.place"
    path.write_text(text)
    scene = resolve(SceneFile(path, parse_text(text, str(path)), (path,)))
    placed = compile_scene(scene, tmp_path / "out", "s.place").placed[0]
    assert placed.report["springs"]["converged"], placed.report["springs"]["failed"]
    rings = _ring_errors(placed, (-np.inf, np.inf))[1:-1]
    assert rings.size > 20 and rings.max() <= 0.02, (rings.mean(), rings.max())
    # and the skin still rests on the terrain where it touches (its lowest ring to 2% of h)
    terrains = [measure.terrain(s.mesh.vertices, s.mesh.faces) for s in scene.solids]
    gaps = measure._nearest(terrains, placed.mesh.vertices[placed.uvw[:, 2] < 1e-9])
    assert gaps.min() <= 0.02 * placed.report["height"], gaps.min()
