"""scenec: a scene compiler that places deformable objects (Schein & Elber)."""

__version__ = "0.1.0"

# registers the ahead-of-time kernels (if built) with scenec.spline before any kernel is looked up
from . import aot as _aot  # noqa: E402, F401
