"""scenec.aot: the kernels compiled ahead of time give numba's JIT's bits, and spare a placement
compile numba's start."""

from __future__ import annotations

import filecmp
import marshal
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from scenec import aot
from scenec.spline.knots import clamped_uniform_knots
from scenec.spline.trivariate import Trivariate

ROOT = Path(__file__).resolve().parents[1]


def _loaded():
    loaded = aot._load()
    assert loaded is not None, "no current ahead-of-time build: run ./run setup"
    return loaded


@pytest.mark.parametrize("value", [
    np.zeros((4, 3)), np.zeros((4, 3))[:, 1], np.zeros((4, 3)).T, np.zeros((0, 3, 3)),
    np.zeros((4, 3))[::2], np.zeros(5, dtype=np.int32), np.zeros((2, 2), dtype=np.bool_),
    np.frombuffer(b"abc", dtype=np.uint8), 3, 2.5, True, np.float64(1.5), np.int64(2),
    np.int32(7), (1.0, 2.0, 3.0), (np.zeros(3), 2),
], ids=repr)
def test_argument_keys_follow_numbas_typeof(value):
    """The run-time key of a value is the build's key of numba's type for it."""
    _loaded()
    assert aot.value_key(value) == aot.type_key(numba.typeof(value))


def test_a_read_only_array_is_not_a_writable_ones_variant():
    _loaded()
    a = np.zeros(3)
    b = a.copy()
    b.flags.writeable = False
    assert aot.value_key(a) != aot.value_key(b)


def _random_trivariate(rng, degrees):
    shape = tuple(p + 1 + int(rng.integers(1, 5)) for p in degrees)
    knots = []
    for n, p in zip(shape, degrees, strict=True):
        t = clamped_uniform_knots(n, p).copy()
        inner = slice(p + 1, n)
        t[inner] = np.sort(rng.uniform(0, 1, n - p - 1))
        knots.append(t)
    return Trivariate(rng.normal(size=shape + (3,)), tuple(knots), degrees)


@pytest.mark.parametrize("degrees", [(3, 3, 1), (2, 3, 3), (1, 1, 1), (2, 1, 3)])
def test_the_ffd_kernel_built_ahead_gives_the_jits_bits(degrees, monkeypatch):
    """F, and F with J, through the build's variant against numba's dispatcher, bit for bit,
    with points on knots, on the domain's faces and just outside it."""
    from scenec.spline import _kernels, trivariate  # _kernels: numba's

    _loaded()
    rng = np.random.default_rng(sum(degrees))
    tri = _random_trivariate(rng, degrees)
    uvw = rng.uniform(-1e-10, 1.0 + 1e-10, (5000, 3))
    uvw[:300] = np.round(uvw[:300] * 4) / 4
    served = trivariate._kernels.evaluate
    assert isinstance(served, aot.Kernel)
    picked = []
    pick = served._variants.pick
    monkeypatch.setattr(served._variants, "pick",
                        lambda args: picked.append(pick(args)) or picked[-1])
    built = (tri.evaluate(uvw), *tri.evaluate_with_jacobian(uvw))
    assert len(picked) == 2 and None not in picked  # the build's code ran, not numba's
    monkeypatch.setattr(trivariate._kernels, "evaluate", _kernels.evaluate)
    jit = (tri.evaluate(uvw), *tri.evaluate_with_jacobian(uvw))
    assert [a.tobytes() for a in built] == [a.tobytes() for a in jit]


def test_a_large_call_of_a_parallel_kernel_runs_numbas_threads_where_numba_is_started(monkeypatch):
    """PARALLEL_MIN elements go to numba's threads in a process that has numba (this one: the
    test imports it), not in one that has not (its start would cost more than the threads
    save); PARALLEL_START elements go to them either way."""
    import sys

    _loaded()
    small, big = np.zeros(10), np.zeros(aot.PARALLEL_MIN)
    huge = np.zeros(aot.PARALLEL_START)  # untouched pages: not resident
    def function(x):
        return x

    module = type("Built", (), {"k": staticmethod(function)})
    for parallel, expected in ((True, None), (False, function)):
        found = aot.Variants(module, parallel, [(aot.call_key((small,)), "k")], None)
        assert found.pick((small,)) is function
        assert found.pick((big,)) is expected
        assert found.pick((huge,)) is expected
        with monkeypatch.context() as patch:
            patch.delitem(sys.modules, "numba")
            assert found.pick((big,)) is function
            assert found.pick((huge,)) is expected
    assert aot.variants("scenec.spline._kernels:evaluate", None).parallel


def test_large_rows_are_written_without_numba_as_pythons_percent_writes_them():
    """A plain (untextured) mesh's face rows and a piece of float rows past PARALLEL_MIN run
    the build's kernels in a process without numba (the warm-up built _int_rows; a large call
    no longer starts numba's JIT), with the bytes of Python's `%d` / `%.9g`."""
    _loaded()
    code = textwrap.dedent("""\
        import sys
        import numpy as np
        from scenec import aot
        from scenec.emit import _text

        def rows(a, fmt):
            row = "  <" + ",".join([fmt] * 3) + ">"
            return (",\\n".join([row] * len(a)) % tuple(a.ravel().tolist())).encode()

        rng = np.random.default_rng(3)
        n = aot.PARALLEL_MIN // 3 + 1
        x = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-6, 9, size=(n, 3))
        f = rng.integers(0, 2**31, size=(n, 3))
        floats, ints = bytes(_text.float_rows_bytes(x)), bytes(_text.int_rows_bytes(f))
        assert "numba" not in sys.modules
        assert floats == rows(x, "%.9g") and ints == rows(f, "%d")
        print("ok")
    """)
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "ok"


def test_an_edited_kernel_source_turns_the_build_off(tmp_path, monkeypatch):
    index = marshal.loads(aot.INDEX.read_bytes())
    first = next(iter(index["sources"]))
    index["sources"][first] = "0" * 40
    stale = tmp_path / "stale.idx"
    stale.write_bytes(marshal.dumps(index))
    monkeypatch.setattr(aot, "INDEX", stale)
    monkeypatch.setattr(aot, "_state", {})
    assert aot._load() is None
    monkeypatch.setattr(aot, "_state", {})
    monkeypatch.setattr(aot, "INDEX", tmp_path / "none.idx")
    assert aot._load() is None


def _compile(scene: str, out: Path, aot_on: bool) -> str:
    code = ("import sys\nfrom scenec.cli import main\n"
            f"assert main(['compile', 'scenes/{scene}.place', '-o', {str(out)!r}, '-q']) == 0\n"
            "print('numba' in sys.modules)")
    env = dict(os.environ, SCENEC_AOT="1" if aot_on else "0")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, check=True)
    return run.stdout.strip()


@pytest.mark.parametrize("scene", ["car_bump", "teapot_snake"])
def test_a_placement_compile_without_numba_writes_numbas_bytes(tmp_path, scene):
    """Refinement (both rules), stacking, springs, the skin checks and the writer's kernels:
    the .pov/.inc files of the build's kernels are those of numba's JIT, and numba is not
    imported."""
    _loaded()
    assert _compile(scene, tmp_path / "aot", True) == "False"
    assert _compile(scene, tmp_path / "jit", False) == "True"
    names = sorted(p.name for p in (tmp_path / "jit").iterdir() if p.name != "report.json")
    assert names and names == sorted(p.name for p in (tmp_path / "aot").iterdir()
                                     if p.name != "report.json")
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "jit", tmp_path / "aot", names,
                                               shallow=False)
    assert (mismatch, errors) == ([], []), mismatch


def test_the_kernel_modules_names_come_from_the_build_with_the_modules_values():
    """spline._kernels' constants and its plain `supports` served from the build (no numba)
    equal the module's own."""
    from scenec.spline import _compiled, _kernels

    _loaded()
    served = _compiled.LazyModule("scenec.spline._kernels")
    for name in ("M", "EDGE", "BLOCK"):
        assert getattr(served, name) == getattr(_kernels, name)
    assert served._module is None  # not imported for them
    for degrees in [(1, 1, 1), (3, 3, 3), (3, 4, 1), (5, 2, 2)]:
        assert served.supports(degrees) == _kernels.supports(degrees)


def test_a_name_the_build_lacks_comes_from_the_module(monkeypatch):
    from scenec.spline import _compiled, knots

    monkeypatch.setattr(_compiled, "_lookup", lambda module, name: _compiled.MISSING)
    served = _compiled.LazyModule("scenec.spline.knots")
    assert served.greville is knots.greville


def test_a_parallel_kernel_divides_by_zero_as_numbas_prange_does():
    """numba compiles a prange body with numpy's error model (inf, nan: no exception); the
    build's serial variant of a parallel kernel must too (a `width 0` placement's distortion
    divides by a zero scale)."""
    from scenec.place import checks

    _loaded()
    total = np.random.default_rng(5).normal(size=(40, 3, 3))
    total[:5] = 0.0
    args = (total, 0.0, 0.0)
    built = aot.variants("scenec.place.checks:_distortion", None).pick(args)
    assert built is not None
    numba_kernel = checks._distortion.dispatcher()
    assert built(*args).tobytes() == numba_kernel(*args).tobytes()
