"""Certified adaptive refinement (paper §4.2): a placeholder until the refinement stage lands."""

from __future__ import annotations


def refine(volume, mesh, uvw, settings: dict):
    """(refined model mesh, its uvw, report) — not implemented yet."""
    raise NotImplementedError("refine")
