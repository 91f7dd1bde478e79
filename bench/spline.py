"""Throughput of scenec.spline: trivariate evaluation against scipy's NdBSpline, composition.

Run: .venv/bin/python bench/spline.py [n_points] [--against CHECKOUT]. Prints a table; ratios are
against NdBSpline measured in the same run (the machine is noisy, so compare ratios, not absolute
rates). --against also times CHECKOUT's Trivariate (another worktree, e.g. of main) in the same
process on the same lattices and points, interleaved with ours, and prints its rows below ours.
The "one thread" rows give CPU nanoseconds per point (less sensitive to other processes than
wall time); the "sort" rows time the kernel's sorting of a block's points by u span, forced on
and off, on random points and on a mesh's (a tube's rings, in order): the break-even behind
_kernels.SORT_BYTES and SORT_JUMPS.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numba
import numpy as np
from scipy.interpolate import NdBSpline

from scenec.spline.compose import chord_deviation, compose_line
from scenec.spline.knots import clamped_uniform_knots
from scenec.spline.trivariate import Trivariate

#: Points/s of float64 arithmetic the two cores could do for a cubic F (issue 11's reference).
COMPUTE_LIMIT = 150e6


def best_rate(fn, count: int, repeats: int = 5) -> float:
    """count / (best wall time of repeats calls)."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return count / best


def other_trivariate(checkout: Path):
    """CHECKOUT's scenec.spline.trivariate.Trivariate, imported as package `scenec_against`."""
    spec = importlib.util.spec_from_file_location(
        "scenec_against", checkout / "scenec" / "__init__.py",
        submodule_search_locations=[str(checkout / "scenec")])
    package = importlib.util.module_from_spec(spec)
    sys.modules["scenec_against"] = package
    spec.loader.exec_module(package)
    return importlib.import_module("scenec_against.spline.trivariate").Trivariate


def _best_times(fns, repeats: int, clock) -> list[float]:
    """The best `clock()` time of each fn over repeats, the fns called in turn (so each sees the
    same load)."""
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            start = clock()
            fn()
            best[i] = min(best[i], clock() - start)
    return best


def interleaved_rates(fns, count: int, repeats: int = 5) -> list[float]:
    """count / best wall time of each fn, the fns called in turn (so each sees the same load)."""
    return [count / b for b in _best_times(fns, repeats, time.perf_counter)]


def best_cpu_ns(fns, count: int, repeats: int = 5) -> list[float]:
    """CPU nanoseconds per point of each fn (best of repeats), the fns called in turn."""
    return [1e9 * b / count for b in _best_times(fns, repeats, time.process_time)]


def tube_points(n: int, rings: int = 2000) -> np.ndarray:
    """(n, 3) parameters in a mesh's order: a tube's vertices ring by ring along u."""
    around = n // rings
    angle = np.linspace(0, 2 * np.pi, around, endpoint=False)
    u = np.repeat(np.linspace(0, 1, rings), around)
    return np.stack([u, 0.5 + 0.45 * np.tile(np.cos(angle), rings),
                     0.5 + 0.45 * np.tile(np.sin(angle), rings)], axis=1)


def one_thread_rows(tris, uvw, name: str, labels) -> list:
    """CPU ns per point of F and of F with J on one numba thread, ours and --against's."""
    saved = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        f = best_cpu_ns([lambda t=t: t.evaluate(uvw) for t in tris], len(uvw))
        fj = best_cpu_ns([lambda t=t: t.evaluate_with_jacobian(uvw) for t in tris], len(uvw))
    finally:
        numba.set_num_threads(saved)
    return [(f"one thread {name}{label}: F {a:.1f}, F and J {b:.1f} ns/point (CPU)",
             1e9 / a, np.nan, np.nan) for a, b, label in zip(f, fj, labels, strict=True)]


def sort_rows(rng, n_points: int) -> list:
    """F and F with J with the kernel's sorting forced on (1) and off (0), one thread: random
    points and a mesh's, on lattices whose rows fit the core's caches and do not."""
    rows = []
    saved = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        points = {"random": rng.random((n_points, 3)), "mesh-ordered": tube_points(n_points)}
        for shape in [(128, 16, 4), (512, 32, 4)]:
            knots = tuple(clamped_uniform_knots(n, 3) for n in shape)
            tri = Trivariate(rng.normal(size=shape + (3,)), knots, (3, 3, 3))
            name = "x".join(map(str, shape))
            kb = tri._rows.nbytes >> 10
            for label, uvw in points.items():
                for jac in (False, True):
                    off, on = best_cpu_ns([lambda s=s, t=tri, x=uvw, j=jac: t._run(x, j, s)
                                           for s in (0, 1)], n_points, repeats=3)
                    what = "F and J" if jac else "F"
                    text = (f"sort {what} {name} ({kb} KB) {label}: on {on:.1f} / off {off:.1f} "
                            f"ns ({off / on:.2f}x)")
                    rows.append((text, 1e9 / on, np.nan, np.nan))
    finally:
        numba.set_num_threads(saved)
    return rows


def main(n_points: int = 1_000_000, n_segments: int = 20_000, against: Path | None = None) -> None:
    rng = np.random.default_rng(0)
    uvw = rng.random((n_points, 3))
    Other = other_trivariate(against) if against else None
    rows = []
    for shape in [(32, 8, 4), (128, 16, 4)]:
        knots = tuple(clamped_uniform_knots(n, 3) for n in shape)
        tri = Trivariate(rng.normal(size=shape + (3,)), knots, (3, 3, 3))
        nd = NdBSpline(tri.knots, tri.lattice, 3)
        tris = [tri] + ([Other(tri.lattice, tri.knots, tri.degrees)] if Other else [])
        for _ in range(3):  # numba JIT / cache load, thread pool start, CPU clocks up
            for t in tris:
                t.evaluate(uvw)
                t.evaluate_with_jacobian(uvw)
        err = np.abs(tri.evaluate(uvw[:100_000]) - nd(uvw[:100_000])).max()
        ours = interleaved_rates([lambda t=t: t.evaluate(uvw) for t in tris], n_points)
        jac = interleaved_rates([lambda t=t: t.evaluate_with_jacobian(uvw) for t in tris],
                                n_points)
        ref = best_rate(lambda f=nd: f(uvw), n_points, repeats=3)
        name = "x".join(map(str, shape))
        rows.append((f"F(uvw) cubic {name} (goal 20 M/s, 15x)", ours[0], ref, err))
        rows.append((f"F and J cubic {name} (goal 8 M/s)", jac[0], ref, np.nan))
        if Other:
            rows.append((f"F(uvw) cubic {name}, --against", ours[1], ref, np.nan))
            rows.append((f"F and J cubic {name}, --against", jac[1], ref, np.nan))
        labels = [""] + ([", --against"] if Other else [])
        rows.extend(one_thread_rows(tris, uvw, name, labels))
        few = uvw[:10]
        latency = 10 / best_rate(lambda t=tri, few=few: t.evaluate(few), 10, repeats=200)
        rows.append((f"F(uvw) 10 points {name}: {latency * 1e3:.3f} ms (goal <= 0.1)",
                     10 / latency, np.nan, np.nan))
        a, b = rng.random((2, n_segments, 3))
        short = a + 0.02 * rng.normal(size=a.shape)
        for label, end in [("random", b), ("short", np.clip(short, 0, 1))]:
            compose_line(tri, a[:10], end[:10])

            def compose(t=tri, a=a, end=end):
                pieces = compose_line(t, a, end)
                chord_deviation(pieces, t.evaluate(a), t.evaluate(end))

            pieces = compose_line(tri, a, end).segment.size / n_segments
            rows.append((f"compose {label} segs {name} ({pieces:.1f} pieces/seg)",
                         best_rate(compose, n_segments, repeats=3), np.nan, np.nan))
    rows.extend(sort_rows(rng, n_points))
    print(f"{'benchmark':<70} {'per s':>12} {'NdBSpline/s':>12} {'ratio':>7} {'max err':>9} "
          f"{'of 150M':>8}")
    for label, rate, ref, err in rows:
        ratio = rate / ref if np.isfinite(ref) else np.nan
        share = (100 * rate / COMPUTE_LIMIT if label.startswith("F") and "points" not in label
                 else np.nan)
        print(f"{label:<70} {rate:>12,.0f} {ref:>12,.0f} {ratio:>7.1f} {err:>9.1e} {share:>7.1f}%"
              .replace("nan", "  -").replace("  -%", "   -"))


if __name__ == "__main__":
    from _against import split_against  # bench/_against.py (bench/ is the script's folder)

    args, base = split_against(sys.argv[1:])
    main(*(int(x) for x in args[:1]), against=base)
