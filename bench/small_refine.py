"""Small refinement's numba re-dispatch (issue 11's last row): issue 9's 12-triangle box over a
half-cylinder bump, compiled twice in this process, with every `Trivariate.evaluate` and
`evaluate_with_jacobian` call of each refinement timed, against the same calls on the same points
replayed right after (the same-run baseline: the kernels' own work, nothing to dispatch anew).

Before issue 11, 0.66-0.75 s of a 1.19 s refinement was re-dispatch: 24-45 ms per call over 11
calls (`literally()` re-ran type inference). Goal: re-dispatch gone, i.e. each call within
0.1 ms of its replay, and the first compile's refinement as fast as the second's.

    .venv/bin/python bench/small_refine.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from refine import INPUTS  # bench/refine.py (bench/ is the script's folder on sys.path)

from scenec.compile import compile_scene
from scenec.lang.resolve import load_scene
from scenec.spline.trivariate import Trivariate

# bench/refine.py's box over the bump, refined to issue 9's tolerance
SCENE = INPUTS["box over bump"][0].replace("span 0.25 0.75 }", "span 0.25 0.75  refine { tolerance 0.005 } }")
assert "refine {" in SCENE

CALLS: list[tuple[str, Trivariate, np.ndarray, float]] = []  # (method, volume, uvw, seconds)


def _recording(name: str):
    original = getattr(Trivariate, name)

    def timed(self, uvw, *args, **kwargs):
        start = time.perf_counter()
        out = original(self, uvw, *args, **kwargs)
        CALLS.append((name, self, np.array(uvw, dtype=np.float64), time.perf_counter() - start))
        return out

    return original, timed


def main() -> None:
    originals = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "car_bump.place"
        path.write_text(SCENE)
        scene = load_scene(path)
        for run in ("first", "second"):
            CALLS.clear()
            for name in ("evaluate", "evaluate_with_jacobian"):
                originals[name], timed = _recording(name)
                setattr(Trivariate, name, timed)
            start = time.perf_counter()
            result = compile_scene(scene, Path(tmp) / run, "bench")
            total = time.perf_counter() - start
            for name, fn in originals.items():
                setattr(Trivariate, name, fn)
            entry = next(iter(result.report["placements"].values()))
            refine = entry["refine"]
            calls = list(CALLS)
            replay = []
            for name, volume, uvw, _ in calls:
                start = time.perf_counter()
                getattr(volume, name)(uvw)
                replay.append(time.perf_counter() - start)
            seconds = np.array([c[3] for c in calls])
            extra = (seconds - np.array(replay)) * 1e3
            worst = float(extra.max()) if extra.size else 0.0
            print(f"{run} compile in this process: {total:.2f} s, refinement "
                  f"{entry['seconds']['refine']:.3f} s ({refine['triangles_in']} -> "
                  f"{refine['triangles_out']:,} triangles, "
                  f"{refine['rounds']} rounds)")
            print(f"  {len(calls)} evaluate calls of the placement: {seconds.sum() * 1e3:.1f} ms, "
                  f"replayed {sum(replay) * 1e3:.1f} ms; per call {float(extra.mean()):+.3f} ms "
                  f"(worst {worst:+.3f}) over the replay "
                  f"(goal: re-dispatch gone, <= 0.1 ms; was 24-45 ms)")


if __name__ == "__main__":
    main()
