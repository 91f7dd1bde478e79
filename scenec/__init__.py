"""scenec: a scene compiler that places deformable objects (Schein & Elber)."""

__version__ = "0.1.0"
