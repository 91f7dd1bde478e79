"""Kill safety of the output (issue 13): SIGKILL at random moments during `compile` and `render`
leaves the old complete set or the new complete set in `build/NAME`, never a mix, no temporary
file in it, and no `povray` running; two compiles into one folder end with one complete set.

The default run kills a few times; the `slow` tests (SCENEC_SLOW=1) kill 50 times each.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenec.emit.files import sets_folder, write_set
from tests.conftest import ROOT

BOXES = 24  # objects, so that the write of a set takes long enough to be hit by kills


def _scene(variant: int) -> str:
    boxes = "\n".join(f"solid b{i} {{ box {{ corner1 <{i}, 0, 0> corner2 <{i + 0.5}, {variant}, 1> }} }}"
                      for i in range(BOXES))
    return (f"image {{ width 32 height 24 }}\ncamera {{ location <0, 3, -9> look_at <0, 0, 0> }}\n"
            f"light {{ location <1, 5, -5> }}\n{boxes}\n")


# A child that compiles the two variants into one folder, alternately, until it is killed.
_LOOP = """
import sys
from pathlib import Path
from scenec.cli import main
out = sys.argv[1]
sys.stdout.write("ready\\n"); sys.stdout.flush()
while True:
    for scene in sys.argv[2:]:
        main(["compile", scene, "-o", out, "-q"])
"""


def _reference(tmp_path: Path, variant: int) -> dict[str, bytes]:
    """The set a complete compile of `variant` writes (report.json aside: it holds times)."""
    scene = tmp_path / f"v{variant}" / "s.place"
    scene.parent.mkdir()
    scene.write_text(_scene(variant))
    out = tmp_path / f"ref{variant}"
    subprocess.run([sys.executable, "-m", "scenec.cli", "compile", str(scene), "-o", str(out), "-q"],
                   check=True, cwd=ROOT)
    return {p.name: p.read_bytes() for p in out.iterdir() if p.name != "report.json"}


def _assert_one_complete_set(out: Path, sets: list[dict[str, bytes]]) -> None:
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.startswith(".") or n.endswith(".tmp")], names
    got = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "report.json"}
    assert "report.json" in names
    assert any(got == s for s in sets), f"a mix of sets: {names}"
    beside = [p.name for p in out.parent.iterdir() if p.name.startswith(".")]
    assert all(n.endswith(".sets") for n in beside), beside  # no temporary file beside it either


def _kill_compiles(tmp_path: Path, kills: int, seed: int) -> None:
    sets = [_reference(tmp_path, 1), _reference(tmp_path, 2)]
    out = tmp_path / "build"
    scenes = [str(tmp_path / "v1" / "s.place"), str(tmp_path / "v2" / "s.place")]
    rng = random.Random(seed)
    for _ in range(kills):
        child = subprocess.Popen([sys.executable, "-c", _LOOP, str(out), *scenes], cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        assert child.stdout.readline() == b"ready\n"
        time.sleep(rng.uniform(0.05, 1.5))
        child.send_signal(signal.SIGKILL)
        child.wait()
        if out.exists() or out.is_symlink():
            _assert_one_complete_set(out, sets)
    # the next compile finds whatever a kill left in the sets folder and removes it
    subprocess.run([sys.executable, "-m", "scenec.cli", "compile", scenes[0], "-o", str(out), "-q"],
                   check=True, cwd=ROOT)
    _assert_one_complete_set(out, sets[:1])
    store = sorted(p.name for p in sets_folder(out).iterdir())
    assert store[0] == "lock" and len(store) == 2 and store[1].startswith("set-"), store


def test_kills_during_compile_leave_one_complete_set(tmp_path):
    _kill_compiles(tmp_path, kills=6, seed=1)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("SCENEC_SLOW"), reason="set SCENEC_SLOW=1 to run")
def test_many_kills_during_compile(tmp_path):
    _kill_compiles(tmp_path, kills=50, seed=2)


def test_concurrent_compiles_end_with_one_complete_set(tmp_path):
    sets = [_reference(tmp_path, 1), _reference(tmp_path, 2)]
    out = tmp_path / "build"
    children = [subprocess.Popen([sys.executable, "-m", "scenec.cli", "compile",
                                  str(tmp_path / f"v{v}" / "s.place"), "-o", str(out), "-q"], cwd=ROOT)
                for v in (1, 2, 1, 2)]
    assert [c.wait() for c in children] == [0, 0, 0, 0]
    _assert_one_complete_set(out, sets)
    assert len(list(sets_folder(out).iterdir())) == 2  # the lock and the one set


def test_write_set_replaces_an_older_real_folder_of_outputs(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "old.inc").write_text("old")
    write_set(out, {out / "a.pov": "new"})
    assert out.is_symlink() and sorted(p.name for p in out.iterdir()) == ["a.pov"]


def test_write_set_never_moves_a_folder_with_other_things(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    write_set(out, {out / "a.pov": "new"})
    assert not out.is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["a.pov", "notes.txt"]


def _povray_children(marker: str) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes()
        except OSError:
            continue
        if b"povray" in cmd.split(b"\0")[0] and marker.encode() in cmd:
            pids.append(int(proc.name))
    return pids


def _kill_renders(tmp_path: Path, kills: int, seed: int) -> None:
    scene = tmp_path / "v" / "s.place"
    scene.parent.mkdir()
    scene.write_text(_scene(1).replace("width 32 height 24", "width 160 height 120"))
    out = tmp_path / "build"
    rng = random.Random(seed)
    for _ in range(kills):
        child = subprocess.Popen([sys.executable, "-m", "scenec.cli", "render", str(scene), "--outdir",
                                  str(out), "-q"], cwd=ROOT, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 3.0))
        child.send_signal(signal.SIGKILL)
        child.wait()
        deadline = time.monotonic() + 5.0
        while _povray_children(str(tmp_path)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _povray_children(str(tmp_path)) == [], "povray outlived a killed scenec"
        if out.exists():
            stray = [p.name for p in out.iterdir() if p.name.startswith(".")]
            # only the dead render's own temporary PNG (removed by the next render)
            assert all(n.startswith(".s.png.") for n in stray), stray
    subprocess.run([sys.executable, "-m", "scenec.cli", "render", str(scene), "--outdir", str(out), "-q"],
                   check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []
    assert (out / "s.png").stat().st_size > 0


@pytest.mark.povray
def test_kills_during_render_leave_no_povray_and_no_temp(tmp_path):
    _kill_renders(tmp_path, kills=3, seed=3)


@pytest.mark.povray
@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("SCENEC_SLOW"), reason="set SCENEC_SLOW=1 to run")
def test_many_kills_during_render(tmp_path):
    _kill_renders(tmp_path, kills=50, seed=4)


def test_no_pdeathsig_needed_for_finished_renders():
    """The preexec hook leaves a normally exiting child alone (it only arms a signal)."""
    from scenec.render import _die_with_parent

    proc = subprocess.run([sys.executable, "-c", "print(1)"], capture_output=True,
                          preexec_fn=_die_with_parent(os.getpid()))
    assert proc.returncode == 0 and proc.stdout == b"1\n"


def _killed_at(out: Path, files: dict, step: str, nth: int) -> None:
    """Fork; the child runs write_set and SIGKILLs itself at the `nth` call of `step`."""
    import scenec.emit.files as files_module

    pid = os.fork()
    if pid == 0:  # the child: never returns
        calls = {"n": 0}
        target = {"write": (files_module, "_write_file"), "symlink": (os, "symlink"),
                  "replace": (os, "replace"), "rmtree": (files_module.shutil, "rmtree")}[step]
        original = getattr(*target)

        def hooked(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] == nth:
                os.kill(os.getpid(), signal.SIGKILL)
            return original(*args, **kwargs)

        setattr(*target, hooked)
        try:
            write_set(out, files)
        finally:
            os._exit(0)
    os.waitpid(pid, 0)


@pytest.mark.parametrize(("step", "nth"), [("write", 1), ("write", 7), ("write", 20), ("symlink", 1),
                                           ("replace", 1), ("rmtree", 1)])
def test_kill_aimed_at_each_step_of_the_switch(tmp_path, step, nth):
    out = tmp_path / "build"
    old = {out / f"f{i}.inc": f"old {i}" for i in range(20)}
    new = {out / f"f{i}.inc": f"new {i}" for i in range(20)}
    write_set(out, old)
    write_set(out, old)  # a second set, so the kill may also land in the removal of the first
    _killed_at(out, new, step, nth)
    got = {p: p.read_text() for p in (out / f"f{i}.inc" for i in range(20))}
    assert got in ({p: str(v) for p, v in old.items()}, {p: str(v) for p, v in new.items()})
    assert sorted(p.name for p in out.iterdir()) == sorted(f"f{i}.inc" for i in range(20))
    write_set(out, new)
    assert len(list(sets_folder(out).iterdir())) == 2
