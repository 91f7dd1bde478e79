"""Cold start (issue 11): the first compile of scenes/snake_stairs.place in a fresh copy of the
package after the setup's warm-up (`python -m scenec._warm`, which `./run setup` runs), then later
compiles of every example scene, each `scenec compile` in its own process.

The copy is the working tree's scenec/ without any __pycache__ (so without numba's cache), run
from this checkout's .venv with PYTHONPATH pointing at it: what a fresh clone has after
`./run setup`, minus installing the dependencies. Same-run baselines: the start of a bare Python,
of one that imports numpy, numba, scipy's sparse and linalg (which every placement's clearance
and sketch use), of one that starts numba with a cached kernel (what main's compiles with a
placement all paid) and of one that loads the kernels compiled ahead of time instead (scenec.aot);
with `--against main`, main's scenec timed scene by scene in the same run.

    .venv/bin/python bench/coldstart.py                    # every example scene
    .venv/bin/python bench/coldstart.py stairs bridge --against main --repeats 3

Goals: first compile <= 3 s, every later compile of an example scene <= 1 s, the clearance
stage (report.json, summed over a scene's placements) <= 0.2 s, `scenec preview` <= 1 s, each
scene's row saying which it meets.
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


def _stage_seconds(report: dict) -> dict:
    """Seconds per placement stage, summed over a scene's placements (report.json)."""
    total: dict = {}
    for placement in report["placements"].values():
        for stage, seconds in placement["seconds"].items():
            total[stage] = total.get(stage, 0.0) + seconds
    return total


def _copy(tree: Path, clone: Path, rev: str | None = None) -> None:
    """scenec/ and scenes/ of the working tree (or of git revision `rev`) into `clone`,
    without __pycache__: a fresh clone's files."""
    if rev is None:
        shutil.copytree(tree / "scenec", clone / "scenec",
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "_aot_kernels.*"))
        shutil.copytree(tree / "scenes", clone / "scenes")
        return
    clone.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", rev, "scenec", "scenes", "templates"], cwd=tree,
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(clone)], input=archive, check=True)


def _set_up(clone: Path, env: dict, rev: str | None = None) -> float:
    """What `./run setup` (of the working tree, or of `rev`) does in a fresh clone: bytecode
    where that setup writes it, then the kernels' cache; seconds of the warm-up."""
    python = sys.executable
    run = (ROOT / "run").read_text() if rev is None else subprocess.run(
        ["git", "show", f"{rev}:run"], cwd=ROOT, capture_output=True, text=True).stdout
    if "compileall" in run:
        subprocess.run([python, "-m", "compileall", "-q", "scenec"], cwd=clone, env=env,
                       check=True, stdout=subprocess.DEVNULL)
    return timed([python, "-m", "scenec._warm"], env, clone)[0]


def _later(clone: Path, env: dict, name: str, out: Path, repeats: int) -> dict:
    """Best-of-`repeats` later compile and preview of scenes/NAME.place in `clone`."""
    python = sys.executable
    compile_ = [python, "-m", "scenec", "compile", f"scenes/{name}.place", "-o", str(out)]
    timed(compile_, env, clone)  # the kernels it needs, loaded once
    wall, cpu = best(compile_, env, clone, repeats)
    report = json.loads((out / "report.json").read_text())
    stages = None if "animation" in report else _stage_seconds(report)
    shot, shot_cpu = best([python, "-m", "scenec", "preview", f"scenes/{name}.place", "-o",
                           str(out.with_suffix(".png"))], env, clone, repeats)
    return {"compile": wall, "compile_cpu": cpu, "preview": shot, "preview_cpu": shot_cpu,
            "stages": stages}


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", help="scene names (default: every scenes/*.place)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per later compile/preview")
    parser.add_argument("--against", metavar="REV", help="also time git revision REV's scenec "
                        "(e.g. main), interleaved scene by scene: a same-run baseline")
    args = parser.parse_args()
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "clone"
        _copy(ROOT, clone)
        env = dict(os.environ, PYTHONPATH=str(clone))
        floors = {name: best([python, "-c", code], env, clone) for name, code in (
            ("bare python", "pass"), ("import numpy", "import numpy"),
            ("import numba", "import numba"),
            ("import scipy.sparse, scipy.linalg", "import scipy.sparse, scipy.linalg"))}
        libs, libs_cpu = best([python, "-c", "import numpy, scipy, numba"], env, clone)
        warm = _set_up(clone, env)
        first, first_cpu = timed([python, "-m", "scenec", "compile", "scenes/snake_stairs.place",
                                  "-o", str(Path(tmp) / "o")], env, clone)
        # after the first compile, so that they cannot warm anything it would have paid for
        kernels, kernels_cpu = best([python, "-c", "import scenec.spline._kernels"],
                                    dict(env, SCENEC_AOT="0"), clone)
        aot, aot_cpu = best([python, "-c", "import scenec.aot as a; assert a._load()"], env, clone)
        modules = best([python, "-c", "import scenec.cli, scenec.compile, scenec.place.stage"],
                       env, clone)[0]
        base_env = None
        if args.against:
            base = Path(tmp) / "base"
            _copy(ROOT, base, args.against)
            base_env = dict(os.environ, PYTHONPATH=str(base))
            _set_up(base, base_env, args.against)
        print("baselines (same run), wall s / CPU s: " + "; ".join(
            f"{name} {wall:.2f} / {cpu:.2f}" for name, (wall, cpu) in floors.items()))
        print(f"  python + import numpy scipy numba {libs:.2f} / {libs_cpu:.2f}; numba started "
              f"with a cached kernel (import scenec.spline._kernels, SCENEC_AOT=0) {kernels:.2f} "
              f"/ {kernels_cpu:.2f}: main's floor of a compile with a placement; the kernels "
              f"compiled ahead of time loaded instead (scenec.aot) {aot:.2f} / {aot_cpu:.2f}")
        print(f"setup warm-up (python -m scenec._warm, once per install): {warm:.1f} s; "
              f"import scenec.cli + compile + place.stage {modules:.2f} s")
        print(f"first compile of snake_stairs in a fresh copy: {first:.2f} s ({first_cpu:.2f} s "
              f"CPU), {first / libs:.1f}x the libraries' import; goal <= 3 s")
        print(f"later runs, best of {args.repeats}, wall s / CPU s; goals: compile <= 1 s, "
              "preview <= 1 s, clearance <= 0.2 s (report.json, all placements); 'meets' says "
              "y/n for the three; top stages from report.json (seconds, all placements)")
        against = f" {args.against + ' compile':>13} {args.against + ' preview':>13}" if args.against else ""
        print(f"{'scene':<15} {'compile':>13} {'preview':>13} {'clear.':>6}  meets{against}  "
              "top stages")
        names = args.scenes or sorted(p.stem for p in (clone / "scenes").glob("*.place"))
        met = 0
        for name in names:
            row = _later(clone, env, name, Path(tmp) / f"o_{name}", args.repeats)
            # an animation's report.json has no stage seconds: its clearance is not read here
            clearance = None if row["stages"] is None else row["stages"].get("clearance", 0.0)
            ok = [row["compile"] <= 1.0, row["preview"] <= 1.0,
                  None if clearance is None else clearance <= 0.2]
            met += all(ok)
            marks = "".join("-" if o is None else "y" if o else "n" for o in ok)
            theirs = ""
            if base_env is not None:
                b = _later(base, base_env, name, Path(tmp) / f"b_{name}", args.repeats)
                theirs = (f" {b['compile']:>6.2f} /{b['compile_cpu']:>5.2f} {b['preview']:>6.2f}"
                          f" /{b['preview_cpu']:>5.2f}")
            top = ", ".join(f"{k} {v:.2f}" for k, v in
                            sorted((row["stages"] or {}).items(), key=lambda kv: -kv[1])[:3])
            print(f"{name:<15} {row['compile']:>6.2f} /{row['compile_cpu']:>5.2f} "
                  f"{row['preview']:>6.2f} /{row['preview_cpu']:>5.2f} "
                  f"{'-' if clearance is None else f'{clearance:.3f}':>6}  "
                  f"{marks:<5}{theirs}  {top}", flush=True)
        print(f"{met} of {len(names)} scenes meet all three goals")


if __name__ == "__main__":
    main()
