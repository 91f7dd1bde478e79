"""Issue 10's criteria on a relaxed beam (springs.py): it rests on a support, hangs between its
supports, its free ends do not lift, it sags no more than its stiffness allows."""

from __future__ import annotations

import numpy as np

from .springs_beam import LARGEST


def _row_violation(moved: np.ndarray, resting: np.ndarray, height: float,
                   stiffness: float = 0.0, free: np.ndarray | None = None,
                   tolerance: np.ndarray | None = None) -> tuple[float, float, float]:
    """(above, lift, sag) along the centre line (k, 3) ordered along u, resting (k,) bool: how far
    the strip rises between two supports above the higher of them; how far a free end rises above
    the line from its last support through the sample about h out (a cantilever under its weight
    lies below its tangent there; a ski jump does not); and how much deeper than its stiffness
    allows it sags below the chord between two supports a span L apart: eight times a simply
    supported beam's 5 w L^4 / (384 D) = L^4 / (9.6 k^4 h^3) (a span that lifts off a floor sags
    as much as a simply supported one, but it rises off the floor as x^3 and so is found
    resting, to the tolerance, some way past where it lifts off: the span found is shorter),
    plus the resting tolerance at its supports (`tolerance` (k,), at least 2% of h: a support's
    own height is known no better); only where every mass is `free` (k,) bool (with the paper's
    neighbourhood the held masses clamp the beam where the terrain put them, and what lies
    between two clamps is no beam on two supports). stiffness 0 checks no sag (relax passes 0
    where the lines are not one plane: along a curved sketch the stiff beam follows the curve,
    and the chord is no longer its straight line)."""
    rest = np.flatnonzero(resting)
    y = moved[:, 1]
    above = sag = 0.0
    if rest.size > 1 and stiffness > 0 and (free is None or free.all()):
        ends = np.flatnonzero(np.diff(rest) > 1)
        for left, right in zip(rest[ends], rest[ends + 1], strict=True):  # the unsupported spans
            span = float(np.linalg.norm(moved[right] - moved[left]))
            # the chord by arc length (the masses are not evenly spaced along a bridge on rays)
            steps = np.linalg.norm(np.diff(moved[left:right + 1], axis=0), axis=1)
            arc = np.concatenate([[0.0], np.cumsum(steps)])
            chord = y[left] + arc / max(float(arc[-1]), 1e-300) * (y[right] - y[left])
            deepest = float((chord - y[left:right + 1]).max())
            slack = 0.02 * height if tolerance is None else max(tolerance[left], tolerance[right])
            allowed = 8.0 * span**4 / (9.6 * min(stiffness, LARGEST) ** 4 * height**3) + slack
            sag = max(sag, deepest - allowed)
    if rest.size > 1:
        index = np.arange(y.size)
        left = rest[np.searchsorted(rest, index, side="right") - 1].clip(rest[0], rest[-1])
        right = rest[np.searchsorted(rest, index, side="left").clip(0, rest.size - 1)]
        inner = (index > rest[0]) & (index < rest[-1])
        top = np.maximum(y[left], y[right])
        above = float(np.max(np.where(inner, y - top, -np.inf), initial=0.0))
    lift = 0.0
    for end in (rest[0], rest[-1]) if rest.size else ():
        outward = np.arange(end - 1, -1, -1) if end == rest[0] else np.arange(end + 1, y.size)
        if not outward.size:
            continue
        foot = moved[outward][:, [0, 2]] - moved[end, [0, 2]]
        reach = np.linalg.norm(foot, axis=1)
        beyond = np.flatnonzero(reach >= min(height, 0.5 * float(reach.max())))
        if not beyond.size or reach[beyond[0]] <= 1e-9 * height:
            continue
        first = beyond[0]
        slope = (y[outward[first]] - y[end]) / reach[first]
        line = y[end] + slope * reach
        lift = max(lift, float((y[outward] - line)[first:].max()))
    return above, lift, sag


def check(centre: np.ndarray, gap: np.ndarray, below: np.ndarray, s: np.ndarray, cap: float,
          converged: bool, height: float, stiffness: float,
          free: np.ndarray | None = None) -> tuple[list[str], list[str], dict]:
    """(held, failed, measures): issue 10's criteria on the relaxed centre line (K, 3).

    gap (K,): each row's offset above its terrain bound along its line (inf with none); below
    (K,): the least distance straight down from a point of the row to the terrain. A mass
    rests where either is at most 2% of h or half its spacing (along a camera ray past a step
    nose the gap reads the tread beyond it, so the drop straight down counts too; a beam laid
    over a nose between two masses touches it there, and the masses beside it stand off by up to
    a spacing times its slope). The strip must rest somewhere; between two resting masses it may
    not rise more than a quarter of h above the higher one (an elastic beam bent over a support
    does lift off just behind it, as a ruler pressed down past a table's edge does: a tube whose
    end hangs from a table to the floor rose 10% of h behind the edge; a net flying off rose by
    many heights); past the last one a free end may not rise
    above its line out of the support; over an unsupported span it may not sag more than its
    stiffness allows."""
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    spacing = np.concatenate([step[:1], 0.5 * (step[1:] + step[:-1]), step[-1:]]) if step.size else step
    tolerance = np.maximum(2e-2 * height, 0.5 * spacing)
    resting = np.minimum(gap, below) <= tolerance
    tests = {"finite": bool(np.isfinite(s).all())}
    tests["stays near the terrain"] = tests["finite"] and bool((np.abs(s) < cap * (1 - 1e-9)).all())
    # and something holds it up: a mass on the terrain straight below it (along a camera ray a
    # mass may meet the floor far behind a silhouette while the strip hangs in the air)
    tests["rests on a support"] = bool((below <= tolerance).any())
    above, lift, sag = _row_violation(centre, resting, height, stiffness, free, tolerance)
    tests["hangs between its supports"] = above <= max(0.25 * height, 0.5 * float(np.median(spacing)))
    tests["free ends do not lift"] = lift <= 2e-2 * height
    tests["sags no more than its stiffness allows"] = sag <= 0.0
    tests["solver converged"] = converged
    tests["stays where it was sketched"] = True  # relax_placement measures it on the final rows
    held = [name for name, ok in tests.items() if ok]
    finite = np.isfinite(gap)
    measures = {"sinking": float(max(-gap[finite].min(), 0.0)) if finite.any() else 0.0,
                "above_supports": above, "end_lift": lift, "excess_sag": sag,
                "resting_samples": int(resting.sum())}
    return held, [name for name, ok in tests.items() if not ok], measures
