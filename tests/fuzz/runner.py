"""Run fuzz cases through `scenec.cli.main` in a guarded worker process and classify them.

The worker is one long-lived Python process (numba's and trimesh's start-up is paid once); it
reads one case per line on stdin, runs `main([command, case.place, ...])` in-process and answers
with the exit code, stderr, seconds and peak memory (VmHWM, reset per case through
/proc/self/clear_refs). The parent watches the worker's resident memory and the clock and kills
it when a case runs past `timeout` seconds or `memory_mb` MB; a killed worker is restarted.

Verdicts (one per case; any but `ok` is a failure):
  exit70     internal error           traceback  a Python traceback reached the user
  unlocated  exit 1 with an error line not starting `file:line:col`
  slow       over `slow_s` seconds    memory     over `memory_mb` MB
  warning    a library warning (`...py:N: SomethingWarning`) reached the user
  usage      exit 2 (the runner passes valid arguments)
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .generate import ROOT, Case

VERDICTS = ("exit70", "traceback", "unlocated", "slow", "memory", "warning", "usage")
_LOCATED = re.compile(r"^[^\s:][^:]*:\d+:\d+: error: ")
_ERROR_LINE = re.compile(r"(^|: )error: ")
_LIB_WARNING = re.compile(r"\.py:\d+: \w*Warning")


@dataclass
class Outcome:
    case: Case
    code: int
    stderr: str
    seconds: float
    peak_mb: float
    killed: str = ""  # "timeout" or "memory" when the parent killed the worker

    def verdicts(self, slow_s: float = 10.0, memory_mb: float = 1024.0) -> list[str]:
        out = []
        if self.code == 70:
            out.append("exit70")
        if "Traceback (most recent call last)" in self.stderr:
            out.append("traceback")
        if self.code == 1:
            errors = [line for line in self.stderr.splitlines() if _ERROR_LINE.search(line)
                      and not line.startswith(" ")]
            if not errors or any(not _LOCATED.match(line) for line in errors):
                out.append("unlocated")
        if (self.seconds > slow_s and not self.case.big) or self.killed == "timeout":
            out.append("slow")
        if self.peak_mb > memory_mb or self.killed == "memory":
            out.append("memory")
        if _LIB_WARNING.search(self.stderr):
            out.append("warning")
        if self.code == 2:
            out.append("usage")
        return out


def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


class Worker:
    """The guarded worker process; `run(case)` never raises for anything the case does."""

    def __init__(self, base: Path, timeout: float = 20.0, memory_mb: float = 1536.0):
        self.base, self.timeout, self.memory_mb = base, timeout, memory_mb
        self.proc: subprocess.Popen | None = None

    def _start(self) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1",
                   NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.fuzz.runner", "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, cwd=self.base, env=env, text=True,
                                     start_new_session=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], 300.0)
        if not ready or self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the fuzz worker did not start")

    def close(self) -> None:
        if self.proc is not None:
            self._kill()

    def _kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        self.proc = None

    def run(self, case: Case) -> Outcome:
        if self.proc is None:
            self._start()
        (self.base / "case.place").write_bytes(case.text)
        out = self.base / "out"
        shutil.rmtree(out, ignore_errors=True)
        args = [case.command, "case.place", *case.args]
        if case.big:
            args += ["--memory", "1G"]
        if case.command in ("compile", "render", "export"):
            args += ["-o", "out"] if case.command != "render" else ["--outdir", "out"]
        self.proc.stdin.write(json.dumps(args) + "\n")
        self.proc.stdin.flush()
        start = time.monotonic()
        peak = 0.0
        while True:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.05)
            elapsed = time.monotonic() - start
            if ready:
                line = self.proc.stdout.readline()
                if not line:  # the worker died (a segfault, the OOM killer)
                    self._kill()
                    return Outcome(case, 70, "worker died", elapsed, peak)
                reply = json.loads(line)
                peak = max(peak, reply["peak_mb"])
                if peak > self.memory_mb:
                    self._kill()
                return Outcome(case, reply["code"], reply["stderr"], reply["seconds"], peak)
            peak = max(peak, _rss_mb(self.proc.pid))
            if peak > self.memory_mb or elapsed > self.timeout * (6 if case.big else 1):
                self._kill()
                return Outcome(case, -9, "", elapsed, peak,
                               "memory" if peak > self.memory_mb else "timeout")


def run_cases(cases: Iterable[Case], timeout: float = 20.0, memory_mb: float = 1536.0,
              progress=None) -> list[Outcome]:
    """Every case through one guarded worker, in a temporary folder with `scenes/parts`."""
    outcomes = []
    with tempfile.TemporaryDirectory(prefix="scenec-fuzz-") as tmp:
        base = Path(tmp)
        shutil.copytree(ROOT / "scenes" / "parts", base / "parts")
        worker = Worker(base, timeout, memory_mb)
        try:
            for i, case in enumerate(cases):
                outcomes.append(worker.run(case))
                if progress:
                    progress(i, outcomes[-1])
        finally:
            worker.close()
    return outcomes


def table(outcomes: list[Outcome], slow_s: float = 10.0, memory_mb: float = 1024.0) -> str:
    """The issue's table, one row per command: cases, exits and each failure class."""
    rows = [("| run | cases | exit 0 | exit 1 | exit 70 | traceback | unlocated error | over "
             f"{slow_s:g} s | over {memory_mb:g} MB | library warning |"),
            "|---|---|---|---|---|---|---|---|---|---|"]
    for command in sorted({o.case.command for o in outcomes}):
        sel = [o for o in outcomes if o.case.command == command]
        counts = Counter(v for o in sel for v in o.verdicts(slow_s, memory_mb))
        codes = Counter(o.code for o in sel)
        rows.append(f"| `scenec {command}` | {len(sel)} | {codes[0]} | {codes[1]} | {counts['exit70']} | "
                    f"{counts['traceback']} | {counts['unlocated']} | {counts['slow']} | "
                    f"{counts['memory']} | {counts['warning']} |")
    return "\n".join(rows)


def failures(outcomes: list[Outcome], slow_s: float = 10.0, memory_mb: float = 1024.0) -> list[str]:
    """One line per failing case: its name, verdicts, seconds, MB and the first stderr line."""
    lines = []
    for o in outcomes:
        v = o.verdicts(slow_s, memory_mb)
        if v:
            first = next((ln for ln in o.stderr.splitlines() if "error" in ln or "Warning" in ln),
                         o.stderr.strip().splitlines()[0] if o.stderr.strip() else "")
            lines.append(f"{o.case.name} [{o.case.command}] {','.join(v)} {o.seconds:.1f}s "
                         f"{o.peak_mb:.0f}MB: {first[:200]}")
    return lines


# ---- the worker side -----------------------------------------------------------------------

def _peak_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def _reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


WARM_UP = """image { width 160 height 120 }
camera { location <0, 3, -6>  look_at <0, 0, 0>  angle 60 }
solid floor { plane { size 40 } }
model m { snake { length 2 radius 0.1 rings 24 segments 8 } }
path p { fractions <0.3, 0.8> <0.5, 0.75> <0.7, 0.8> }
place m along p { samples 24 5  springs { steps 50 }  refine { tolerance 0.05 } }
"""


def worker_main() -> None:
    import contextlib
    import io

    from scenec.cli import main

    # Warm up (imports, numba's compiled kernels, Embree) so no case pays the start-up.
    Path("warm.place").write_text(WARM_UP)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        main(["compile", "warm.place", "-o", "warm"])
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    for line in sys.stdin:
        args = json.loads(line)
        err = io.StringIO()
        _reset_peak()
        start = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main(args)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
            except BaseException as exc:  # noqa: BLE001 - anything escaping main is a bug
                import traceback

                traceback.print_exc()
                code = 70 if not isinstance(exc, KeyboardInterrupt) else 130
        reply = {"code": code, "stderr": err.getvalue()[:20_000],
                 "seconds": time.perf_counter() - start, "peak_mb": _peak_mb()}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        worker_main()
