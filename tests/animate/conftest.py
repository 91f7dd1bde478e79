"""Fixtures shared by the animation tests."""

from __future__ import annotations

import pytest

from scenec.animate import frames as frames_mod


@pytest.fixture
def rendered(monkeypatch) -> list[int]:
    """The frame numbers POV-Ray is asked to render, in order (render_frame still renders)."""
    calls: list[int] = []
    real = frames_mod.render_frame
    monkeypatch.setattr(frames_mod, "render_frame",
                        lambda pov, png, k, *a: calls.append(k) or real(pov, png, k, *a))
    return calls
