"""Cold start (issue 11): the first compile of scenes/snake_stairs.place in a fresh copy of the
package after the setup's warm-up (`python -m scenec._warm`, which `./run setup` runs), then later
compiles of every example scene, each `scenec compile` in its own process.

The copy is the working tree's scenec/ without any __pycache__ (so without numba's cache), run
from this checkout's .venv with PYTHONPATH pointing at it: what a fresh clone has after
`./run setup`, minus installing the dependencies. Same-run baselines: the start of a bare Python
and of one that imports numpy, scipy and numba (what no compile can avoid paying).

    .venv/bin/python bench/coldstart.py

Goals: first compile <= 3 s, every later compile of an example scene <= 1 s, the clearance
stage (report.json, summed over a scene's placements) <= 0.2 s, `scenec preview` <= 1 s.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed(argv: list[str], env: dict, cwd: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds: user + system, all threads) of one child process; CPU time
    is the steadier figure on a machine other sessions load."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status):
        sys.exit(f"{' '.join(argv)} failed:\n{err}")
    return wall, usage.ru_utime + usage.ru_stime


def best(argv: list[str], env: dict, cwd: Path, repeats: int = 3) -> tuple[float, float]:
    """The run with the least wall time of `repeats`."""
    return min(timed(argv, env, cwd) for _ in range(repeats))


def main() -> None:
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "clone"
        shutil.copytree(ROOT / "scenec", clone / "scenec",
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        shutil.copytree(ROOT / "scenes", clone / "scenes")
        if (ROOT / "assets").is_dir():
            shutil.copytree(ROOT / "assets", clone / "assets")
        env = dict(os.environ, PYTHONPATH=str(clone))
        bare = best([python, "-c", "pass"], env, clone)[0]
        libs, libs_cpu = best([python, "-c", "import numpy, scipy, numba"], env, clone)
        warm = timed([python, "-m", "scenec._warm"], env, clone)[0]
        compile_ = [python, "-m", "scenec", "compile"]
        first, first_cpu = timed(compile_ + ["scenes/snake_stairs.place", "-o",
                                             str(Path(tmp) / "o")], env, clone)
        # after the first compile, so that they cannot warm anything it would have paid for
        kernels = best([python, "-c", "import scenec.spline.trivariate"], env, clone)[0]
        modules = best([python, "-c", "import scenec.cli, scenec.compile, scenec.place.stage"],
                       env, clone)[0]
        print(f"baselines: bare python {bare:.2f} s, python + import numpy scipy numba {libs:.2f} s "
              f"({libs_cpu:.2f} s CPU)")
        print(f"setup warm-up (python -m scenec._warm, once per install): {warm:.1f} s")
        print(f"start-up: import scenec.spline.trivariate (numba, its target set-up, the cached "
              f"kernel) {kernels:.2f} s; scenec.cli + compile + place.stage {modules:.2f} s")
        print(f"{'compile':<34} {'wall s':>7} {'CPU s':>6} {'vs libs':>8} {'clearance s':>12}  goal")
        print(f"{'first snake_stairs (fresh copy)':<34} {first:>7.2f} {first_cpu:>6.2f} "
              f"{first / libs:>8.1f} {'':>12}  <= 3 s")
        for scene in sorted((clone / "scenes").glob("*.place")):
            out = Path(tmp) / f"o_{scene.stem}"
            later, cpu = best(compile_ + [str(scene.relative_to(clone)), "-o", str(out)], env,
                              clone, 2)
            report = json.loads((out / "report.json").read_text())
            clearance = sum(p["seconds"].get("clearance", 0.0)
                            for p in report["placements"].values())
            print(f"{'later ' + scene.name:<34} {later:>7.2f} {cpu:>6.2f} {later / libs:>8.1f} "
                  f"{clearance:>12.3f}  <= 1 s, clearance <= 0.2 s")
        png = str(Path(tmp) / "preview.png")
        shot, cpu = best([python, "-m", "scenec", "preview", "scenes/snake_stairs.place", "-o",
                          png], env, clone, 2)
        print(f"{'preview snake_stairs':<34} {shot:>7.2f} {cpu:>6.2f} {shot / libs:>8.1f} "
              f"{'':>12}  <= 1 s")

if __name__ == "__main__":
    main()
