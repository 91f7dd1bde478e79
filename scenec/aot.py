"""scenec's numba kernels compiled ahead of time into one extension module (numba.pycc).

A compile with a placement spends ~0.9 s of CPU before any work in numba: its import, its CPU
target's set-up for the first cached kernel, the scipy.linalg it imports to look for BLAS. The
work itself is 0.2-0.4 s. `./run setup` therefore also builds `scenec/_aot_kernels*.so` (`python
-m scenec._warm` calls `build`): numba's pycc compiles every kernel the warm-up called, for the
argument types it was called with, into a C extension that needs numpy only. A kernel called
with those types runs the extension's code; any other call, and a parallel kernel on a large
input in a process that has numba already (PARALLEL_MIN), or on a huge one (PARALLEL_START),
runs numba's JIT as before (see `Variants.pick`).

The bits are numba's: the same numba and LLVM compile the same Python without fast-math, for
this machine's CPU (`target_cpu = "host"`, as numba's JIT); tests/test_aot.py and every example
scene's .pov/.inc bytes check it. What is not the same: pycc has no `parallel`, so a kernel's
prange loop runs on one thread. The index beside the extension records, per kernel, the
argument types of each compiled variant, and the sha-1 of every kernel module's source: a source
edited since the build, or another numpy, turns the build off (JIT, until `./run setup` rebuilds).

SCENEC_AOT=0 in the environment turns it off too (for timing or checking numba's path).
"""

from __future__ import annotations

import contextlib
import hashlib
import marshal
import os
import sys
from pathlib import Path

from .spline import _compiled

PACKAGE = Path(__file__).resolve().parent
NAME = "_aot_kernels"
INDEX = PACKAGE / f"{NAME}.idx"
#: Modules whose kernels are not scenec.jit's (numba dispatchers at module level).
MODULES = ("scenec.spline._kernels",)
#: A parallel kernel whose largest array argument has this many elements runs numba's JIT on
#: the machine's threads where numba is imported already (a bench, a test, a kernel that ran on
#: the JIT): below it one thread finishes in far less than the threads save.
PARALLEL_MIN = 1 << 20
#: ... and at this many even where numba is not imported yet. Starting numba's JIT costs ~0.9 s
#: of CPU, ~0.5 s of wall and ~100 MB resident (llvmlite, numba's objects, the kernels loaded
#: from its cache): a tube of 1M triangles (calls of 1.5-3M elements) compiled in 2.6-3.0 s,
#: 2.9-3.3 CPU s, 261-267 MB on one thread against 3.0-4.2 s, 3.7-4.1 CPU s, 371 MB with numba's
#: threads (the same minutes, 2 cores, load 1.4-2.2); at 4M (6-12M elements) 9.8-10.7 s, 9.2-10.4
#: CPU s, 670-690 MB against 8.7-16.1 s, 10.5-12.4 CPU s, 850-870 MB (loads 1.4-2.9: the
#: threads win only where the second core is free). Past this size one call alone is seconds
#: of work, which two threads halve.
PARALLEL_START = 1 << 25

_state: dict = {}


# ---- argument types ----------------------------------------------------------------------------


def value_key(value):
    """A hashable description of a call argument, as numba's typeof would type it (a few
    microseconds: this runs on every kernel call)."""
    kind = type(value)
    if kind is _ndarray:
        flags = value.flags
        layout = "C" if flags.c_contiguous else "F" if flags.f_contiguous else "A"
        return (value.dtype.num, value.ndim, layout, flags.writeable)
    if kind is bool:
        return "bool"
    if kind is int:
        return "int64"
    if kind is float:
        return "float64"
    if kind is tuple:
        return ("tuple", *map(value_key, value))
    dtype = getattr(value, "dtype", None)
    if dtype is not None and getattr(value, "ndim", None) == 0:
        return dtype.name  # a numpy scalar
    return ("?", kind.__name__)


def call_key(args) -> tuple:
    """(key of each argument)."""
    return tuple(map(value_key, args))


_ndarray = None  # numpy.ndarray, once a kernel is looked up (numpy is not imported for this)


def type_key(ty):
    """value_key of the values numba types as `ty`, or None for a type the build skips."""
    from numba.core import types
    from numba.np.numpy_support import as_dtype

    if isinstance(ty, types.Array) and type(ty) is types.Array:
        return (as_dtype(ty.dtype).num, ty.ndim, ty.layout, bool(ty.mutable))
    if isinstance(ty, types.Boolean):
        return "bool"
    if isinstance(ty, (types.Integer, types.Float)) and not isinstance(ty, types.Literal):
        return str(ty)
    if isinstance(ty, types.BaseTuple):
        parts = [type_key(t) for t in ty.types]
        return None if None in parts else ("tuple", *parts)
    return None


def largest(args) -> int:
    """Elements in the largest array argument."""
    return max((a.size for a in args if type(a) is _ndarray), default=0)


# ---- the build, at setup -----------------------------------------------------------------------


def _digest(path: Path) -> str:
    return hashlib.sha1(path.read_bytes()).hexdigest()


def _dispatchers():
    """(kernel id, module file, numba dispatcher, parallel) of every kernel compiled so far."""
    import importlib

    from numba.core.registry import CPUDispatcher

    from . import jit

    found = []
    for kernel in jit.REGISTRY:
        if kernel.called and kernel._dispatcher is not None:
            found.append((jit.kernel_id(kernel.py_func), kernel.py_func.__code__.co_filename,
                          kernel._dispatcher, bool(kernel._options.get("parallel"))))
    for name in MODULES:
        module = importlib.import_module(name)
        for attr, value in sorted(vars(module).items()):
            if isinstance(value, CPUDispatcher) and value.signatures:
                found.append((f"{name}:{attr}", module.__file__, value,
                              bool(value.targetoptions.get("parallel"))))
    return found


def _globals_read(code) -> set:
    """The global names a code object (and the code nested in it) reads; attribute names,
    which co_names lists too, are not among them."""
    import dis

    found = {i.argval for i in dis.get_instructions(code) if i.opname in ("LOAD_GLOBAL", "LOAD_NAME")}
    for const in code.co_consts:
        if hasattr(const, "co_code"):
            found |= _globals_read(const)
    return found


def _module_names(name: str) -> dict:
    """The plain values and functions of kernel module `name` that the build provides: numbers,
    and functions of numbers and builtins (their code marshalled)."""
    import builtins
    import importlib
    import types

    module = importlib.import_module(name)
    constants = {k: v for k, v in vars(module).items()
                 if type(v) in (int, float, bool) and not k.startswith("__")}
    functions = {}
    for k, v in vars(module).items():
        if (isinstance(v, types.FunctionType) and v.__module__ == name and not v.__closure__
                and not v.__defaults__ and not v.__kwdefaults__
                and all(n in constants or hasattr(builtins, n) for n in _globals_read(v.__code__))):
            functions[k] = marshal.dumps(v.__code__)
    return {"constants": constants, "functions": functions}


@contextlib.contextmanager
def _numpy_errors(functions: set):
    """numba compiles a parallel kernel's prange body with error_model "numpy" (a division by
    zero gives inf or nan, as numpy's); pycc compiles every export with "python" (it raises
    ZeroDivisionError): while the build compiles, the exports of parallel kernels get numpy's."""
    from numba.pycc import compiler

    original = compiler.compile_extra

    def compile_extra(typingctx, targetctx, func, args, return_type, flags, locals, library):
        if func in functions:
            flags = flags.copy()
            flags.error_model = "numpy"
        return original(typingctx, targetctx, func, args, return_type, flags, locals=locals,
                        library=library)

    compiler.compile_extra = compile_extra
    try:
        yield
    finally:
        compiler.compile_extra = original


@contextlib.contextmanager
def _serial_callees():
    """A parallel kernel called by another kernel (emit._text's _pack) compiles as a parfor,
    which needs numba's threading layer, not in a pycc module: while the build compiles, the
    module globals naming parallel dispatchers name serial ones instead."""
    import numba

    from . import jit

    saved = []
    for kernel in jit.REGISTRY:
        scope, name = kernel.py_func.__globals__, kernel.py_func.__name__
        value = scope.get(name)
        if kernel._options.get("parallel") and value is not None and value is not kernel:
            options = {k: v for k, v in kernel._options.items() if k not in ("parallel", "cache")}
            saved.append((scope, name, value))
            scope[name] = numba.njit(**options)(kernel.py_func)
    try:
        yield
    finally:
        for scope, name, value in saved:
            scope[name] = value


def build(verbose: bool = False) -> str:
    """Compile every kernel called in this process so far into the extension; a line to print."""
    import time
    import warnings

    import numpy as np

    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending deprecation
        from numba.pycc import CC

    cc = CC(NAME)
    cc.output_dir = str(PACKAGE)
    cc.target_cpu = "host"  # numba's JIT compiles for this machine's CPU too
    cc.verbose = verbose
    kernels: dict = {}
    sources = {"aot.py": _digest(PACKAGE / "aot.py")}  # the index's own format
    count = 0
    parallel_functions = set()
    for kernel_id, filename, dispatcher, parallel in _dispatchers():
        if parallel:
            parallel_functions.add(dispatcher.py_func)
        path = Path(filename).resolve()
        sources[str(path.relative_to(PACKAGE))] = _digest(path)
        variants = []
        for args in dispatcher.signatures:
            key = tuple(type_key(t) for t in args)
            if None in key:
                continue
            signature = dispatcher.overloads[args].signature
            export = f"k{count}"
            count += 1
            cc.export(export, signature)(dispatcher.py_func)
            variants.append((key, export))
        if variants:
            kernels[kernel_id] = (parallel, variants)
    from . import jit

    for kernel in jit.REGISTRY:  # callees too: a callee's source is compiled into its callers
        if kernel._dispatcher is not None:
            path = Path(kernel.py_func.__code__.co_filename).resolve()
            sources[str(path.relative_to(PACKAGE))] = _digest(path)
    for old in PACKAGE.glob(f"{NAME}.*"):
        old.unlink()
    with warnings.catch_warnings(), _serial_callees(), _numpy_errors(parallel_functions):
        warnings.simplefilter("ignore")
        cc.compile()
    index = {"numpy": np.__version__, "python": sys.version, "sources": sources,
             "kernels": kernels, "modules": {name: _module_names(name) for name in MODULES}}
    tmp = INDEX.with_suffix(".tmp")
    tmp.write_bytes(marshal.dumps(index))
    os.replace(tmp, INDEX)
    return (f"scenec: {count} kernel variants ({len(kernels)} kernels) compiled ahead of time "
            f"in {time.perf_counter() - start:.1f} s")


# ---- loading, at run time ----------------------------------------------------------------------


def _load():
    """(index, extension module) when the build is there and current, else None."""
    if "loaded" in _state:
        return _state["loaded"]
    global _ndarray
    import numpy as np

    _ndarray = np.ndarray
    _state["loaded"] = None
    if os.environ.get("SCENEC_AOT", "1") == "0" or not INDEX.is_file():
        return None
    try:
        index = marshal.loads(INDEX.read_bytes())
        if index["numpy"] != np.__version__ or index["python"] != sys.version:
            return None
        for rel, digest in index["sources"].items():
            if _digest(PACKAGE / rel) != digest:
                return None
        import importlib

        module = importlib.import_module(f"{__package__}.{NAME}")
    except (OSError, ImportError, ValueError, KeyError, EOFError):
        return None
    _state["loaded"] = (index, module)
    return _state["loaded"]


class Variants:
    """A kernel's compiled variants, by argument types; `jit()` gives numba's dispatcher."""

    def __init__(self, module, parallel: bool, variants, jit):
        self.parallel = parallel
        self.by_key = {key: getattr(module, export) for key, export in variants}
        self.jit = jit

    def pick(self, args):
        """The compiled function for these arguments, or None (numba's JIT runs them): a
        parallel kernel's large call runs on numba's threads where numba's start is paid
        already or is small against the call (PARALLEL_MIN, PARALLEL_START)."""
        function = self.by_key.get(call_key(args))
        if function is not None and self.parallel:
            size = largest(args)
            if size >= PARALLEL_START or (size >= PARALLEL_MIN and "numba" in sys.modules):
                return None
        return function


def variants(kernel_id: str, jit) -> Variants | None:
    """The build's variants of kernel `kernel_id` ("module:qualname"), or None."""
    loaded = _load()
    if loaded is None:
        return None
    index, module = loaded
    entry = index["kernels"].get(kernel_id)
    if entry is None:
        return None
    parallel, found = entry
    return Variants(module, parallel, found, jit)


class Kernel:
    """A module-level numba kernel's stand-in: the build's variant where one fits, else JIT."""

    def __init__(self, variants: Variants):
        self._variants = variants
        self._jit = None

    def __call__(self, *args):
        function = self._variants.pick(args)
        if function is None:
            if self._jit is None:
                self._jit = self._variants.jit()
            function = self._jit
        return function(*args)


def _lookup(module_name: str, attr: str):
    """spline._compiled's provider: the build's value of `module_name.attr`, or MISSING."""
    loaded = _load()
    if loaded is None or module_name not in MODULES:
        return _compiled.MISSING
    index, _ = loaded
    names = index["modules"][module_name]
    if attr in names["constants"]:
        return names["constants"][attr]
    if attr in names["functions"]:
        import types

        scope = dict(names["constants"], __builtins__=__builtins__, __name__=module_name)
        return types.FunctionType(marshal.loads(names["functions"][attr]), scope, attr)

    def jit():
        import importlib

        return getattr(importlib.import_module(module_name), attr)

    found = variants(f"{module_name}:{attr}", jit)
    return _compiled.MISSING if found is None else Kernel(found)


_compiled.provide(_lookup)
