"""Each stage's resident peak in one compile of scale.py's tube (issue 11's memory row): where
a large compile's peak memory is.

The compile runs in a child process (one per checkout) with a Progress whose `timing` reads
VmHWM and VmRSS from /proc/self/status when a stage ends and then resets VmHWM to the current
resident size (`5` into /proc/self/clear_refs), so each line is the peak *within* that stage.
"numba" says whether numba was imported by then (its start: ~100 MB resident). Linux only.

    .venv/bin/python bench/stage_memory.py [triangles] [--against CHECKOUT]

triangles defaults to 1000000 (scale.py's cached OBJ files). --against prints another
checkout's stages beside (the same tube, right after).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """\
import sys, time
from pathlib import Path
from scenec.compile import compile_scene
from scenec.lang.resolve import Overrides, load_scene
from scenec.progress import Progress

def status():
    found = {}
    for line in open("/proc/self/status"):
        key, value = line.split(":", 1)
        if key in ("VmHWM", "VmRSS"):
            found[key] = int(value.split()[0]) / 1024
    return found

def reset():
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")

def line(label, seconds):
    s = status()
    numba = "numba" if "numba" in sys.modules else "-"
    print(f"{label}\\t{seconds:.3f}\\t{s['VmHWM']:.1f}\\t{s['VmRSS']:.1f}\\t{numba}", flush=True)
    reset()

class Stages(Progress):
    def timing(self, label, seconds):
        line(label, seconds)

reset()
start = time.perf_counter()
scene = load_scene(sys.argv[1], Overrides(None, None, 64 << 30, None))
line("load (parse, resolve, the OBJ)", time.perf_counter() - start)
compile_scene(scene, Path(sys.argv[2]), "tube.place", progress=Stages())
"""


def stages(root: Path, scene: Path, out: Path) -> list[tuple[str, float, float, float, str]]:
    """(stage, seconds, peak MB, resident MB at its end, numba imported) of one compile by the
    scenec of checkout `root`."""
    run = subprocess.run([sys.executable, "-c", CHILD, str(scene), str(out)], cwd=root,
                         env=dict(os.environ, PYTHONPATH=str(root)),
                         capture_output=True, text=True, check=True)
    rows = []
    for text in run.stdout.splitlines():
        label, seconds, peak, rss, numba = text.split("\t")
        rows.append((label, float(seconds), float(peak), float(rss), numba))
    return rows


def main(triangles: int = 1_000_000, against: Path | None = None) -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    import scale  # bench/scale.py: the tube and its scene

    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "tube.place"
        scene.write_text(scale.SCENE.format(obj=scale.obj_file(triangles)))
        ours = stages(ROOT, scene, Path(tmp) / "ours")
        theirs = stages(against, scene, Path(tmp) / "theirs") if against else None
    print(f"{triangles:,} triangles: each stage's resident peak (MB), VmHWM reset per stage")
    head = f"{'stage':<44} {'s':>6} {'peak':>7} {'end':>7} {'numba':>6}"
    print(head + ("   against: s, peak, end, numba" if theirs else ""))
    for i, (label, seconds, peak, rss, numba) in enumerate(ours):
        row = f"{label[:44]:<44} {seconds:>6.2f} {peak:>7.1f} {rss:>7.1f} {numba:>6}"
        if theirs and i < len(theirs) and theirs[i][0] == label:
            _, s2, p2, r2, n2 = theirs[i]
            row += f"   {s2:>6.2f} {p2:>7.1f} {r2:>7.1f} {n2:>6}"
        print(row)
    print(f"{'the compile':<44} {'':>6} {max(r[2] for r in ours):>7.1f}" +
          (f"{'':>19}{max(r[2] for r in theirs):>7.1f}" if theirs else ""))


if __name__ == "__main__":
    from _against import split_against  # bench/_against.py (bench/ is the script's folder)

    args, base = split_against(sys.argv[1:])
    main(int(args[0]) if args else 1_000_000, base)
