"""The POV-Ray camera block that realises a ``scenec.camera.Camera`` exactly.

Since language version 3.5 POV-Ray applies camera modifiers in a fixed order (right,
direction, angle, up, sky, location, look_at) whatever their order in the block; we still
write them in that order so the block reads the way it is evaluated, and so it would mean
the same under an older ``#version``. Numbers use ``%.9g``.

Orthographic: ``right`` and ``up`` are written with their world lengths and no ``angle``.
With ``up``/``right`` given and no ``angle``, POV-Ray's look_at keeps their lengths and it
does not apply its "same area as the perspective camera" rescaling (that happens only when
neither was given, or an angle was).
"""

from __future__ import annotations

from scenec.camera import Camera


def _num(value: float) -> str:
    return format(value, ".9g")


def _vec(values) -> str:
    return "<" + ", ".join(_num(v) for v in values) + ">"


def pov_camera(camera: Camera) -> str:
    """POV-Ray SDL text of a camera block (ends with a newline)."""
    if camera.orthographic:
        width, height = camera.ortho_size
        lines = [
            "camera {",
            "  orthographic",
            f"  location {_vec(camera.location)}",
            f"  right x*{_num(width)}",
            f"  up y*{_num(height)}",
            f"  sky {_vec(camera.sky)}",
            f"  look_at {_vec(camera.look_at)}",
            "}",
        ]
    else:
        lines = [
            "camera {",
            "  perspective",
            f"  location {_vec(camera.location)}",
            f"  right x*{_num(camera.aspect)}",
            "  up y",
            f"  sky {_vec(camera.sky)}",
            f"  angle {_num(camera.angle)}",
            f"  look_at {_vec(camera.look_at)}",
            "}",
        ]
    return "\n".join(lines) + "\n"
