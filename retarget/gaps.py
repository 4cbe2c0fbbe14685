"""Gap handling: short gaps filled by a cubic spline, long gaps reported and left invalid.

A gap is a run of invalid frames of one marker. A gap of at most ``max_gap`` seconds with valid
samples on both sides is filled with a cubic spline through that marker's valid samples (C2,
so velocities and accelerations stay smooth across the fill). Longer gaps, and gaps at the
start or end of the clip, stay invalid: the IK drops that target in those frames.
"""

from __future__ import annotations

import numpy as np

from hoap2_description.support import runs

MAX_GAP_SECONDS = 0.1
"""Default longest gap that is filled, s (10 frames at 100 Hz; human joints barely curve in it)."""


def gap_runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) frame ranges (stop exclusive) of the runs where ``valid`` (T,) is False."""
    return [(start, stop) for start, stop, seen in runs(valid) if not seen]


def fill_gaps(names: tuple[str, ...], positions: np.ndarray, valid: np.ndarray, rate: float,
              max_gap: float = MAX_GAP_SECONDS) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                          list[str]]:
    """Fill the short interior gaps of every marker.

    positions: (T, M, 3) m, NaN where invalid; valid: (T, M) bool; rate: Hz; max_gap: s.
    Returns (positions, valid, filled, issues): the filled copies, the (T, M) mask of filled
    samples and one issue line per marker that had gaps.
    """
    positions, valid = positions.copy(), valid.copy()
    filled = np.zeros_like(valid)
    longest_filled = int(np.floor(max_gap * rate + 1e-9))
    issues = []
    frames = np.arange(len(positions))
    for m, name in enumerate(names):
        seen = valid[:, m]
        if not seen.any():
            issues.append(f"{name}: never visible; left out of every frame")
            continue
        runs = gap_runs(seen)
        if not runs:
            continue
        interior = [(a, b) for a, b in runs if a > 0 and b < len(seen)]
        short = [(a, b) for a, b in interior if b - a <= longest_filled]
        if short and seen.sum() >= 4:
            from scipy.interpolate import CubicSpline  # SciPy's interpolation loads slowly

            spline = CubicSpline(frames[seen], positions[seen, m])
            for a, b in short:
                positions[a:b, m] = spline(frames[a:b])
                filled[a:b, m] = valid[a:b, m] = True
        else:
            short = []
        long_runs = [(a, b) for a, b in runs if (a, b) not in short]
        parts = []
        if short:
            parts.append(f"{len(short)} gap(s) <= {max_gap:g} s filled "
                         f"({sum(b - a for a, b in short)} frames)")
        if long_runs:
            longest = max(b - a for a, b in long_runs) / rate
            parts.append(f"{len(long_runs)} gap(s) left invalid "
                         f"({sum(b - a for a, b in long_runs)} frames, longest {longest:.2f} s)")
        issues.append(f"{name}: " + "; ".join(parts))
    return positions, valid, filled, issues
