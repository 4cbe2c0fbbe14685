"""The common back half of every reader: raw points in file units -> ``MarkerTrajectory``.

A reader parses its format into ``RawPoints`` (names, points in the file's units and axes with
NaN for gaps, the rate, what the header said); ``to_trajectory`` then applies, in order: the
rate override, units, the up axis, the time window, the heading, and gap filling, recording
each decision on the result (rules in ``retarget.conventions`` and ``retarget.gaps``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from retarget import conventions
from retarget.exceptions import NoValidDataError
from retarget.gaps import MAX_GAP_SECONDS, fill_gaps
from retarget.markers import MarkerTrajectory


@dataclass
class RawPoints:
    """A reader's output before conversion.

    names: (M,) point names. points: (T, M, 3) in the file's units and axes, NaN where missing.
    rate: Hz as resolved by the reader. declared_units: the file's unit ("" if none) and
    units_field, where it was read. up_hint: the file's own statement of its up axis
    ("+z", ...) or "" when it has none. issues: what the reader noticed. inferable_units: the
    units tried when the file declares none (``conventions.INFERABLE_UNITS`` or fewer).
    """

    source: str
    names: tuple[str, ...]
    points: np.ndarray
    rate: float
    declared_units: str = ""
    units_field: str = ""
    up_hint: str = ""
    issues: list[str] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)
    inferable_units: tuple[str, ...] = conventions.INFERABLE_UNITS


def to_trajectory(raw: RawPoints, units: str | None = None, up: str | None = None,
                  start: float | None = None, end: float | None = None,
                  rate: float | None = None,
                  max_gap: float = MAX_GAP_SECONDS) -> MarkerTrajectory:
    """Convert ``raw`` to the toolkit frame. start, end: s from the first frame; rate: Hz
    overriding the file's; max_gap: longest gap filled, s."""
    issues = list(raw.issues)
    points = raw.points
    if not np.isfinite(points).any():
        raise NoValidDataError(f"{raw.source}: no valid sample of any point (every frame is a "
                               "gap)")
    clip_rate = raw.rate
    if rate is not None:
        if not rate > 0:
            raise NoValidDataError(f"{raw.source}: rate argument is {rate}, expected Hz > 0")
        if abs(rate - raw.rate) > 1e-6 * raw.rate:
            issues.append(f"rate: file gives {raw.rate:g} Hz, overridden by the caller to "
                          f"{rate:g} Hz")
        clip_rate = rate
    factor, units_applied = conventions.choose_units(
        raw.declared_units, units, points, raw.source, raw.units_field or "units", issues,
        raw.inferable_units)
    points = points * factor

    if up is not None:
        axis, sign = conventions.parse_up(up, raw.source)
        axes_in_file = f"{'+-'[sign < 0]}{'xyz'[axis]} up (given by the caller)"
    elif raw.up_hint:
        axis, sign = conventions.parse_up(raw.up_hint, raw.source)
        axes_in_file = f"{raw.up_hint} up (from the file)"
    else:
        axis, sign = conventions.detect_up(raw.names, points)
        axes_in_file = f"{'+-'[sign < 0]}{'xyz'[axis]} up (detected from the body)"
    rotation = conventions.up_to_z(axis, sign)

    first = 0 if start is None else max(0, round(start * clip_rate))
    last = len(points) if end is None else min(len(points), round(end * clip_rate) + 1)
    if last <= first:
        raise NoValidDataError(f"{raw.source}: the time window {_window(start, end)} holds no "
                               f"frame of the clip, which lasts {len(points) / clip_rate:.2f} s "
                               f"({len(points)} frames at {clip_rate:g} Hz)")
    points = points[first:last] @ rotation.T

    facing, how = conventions.heading(raw.names, points)
    turn = 0.0 if facing is None else -conventions.snapped(facing) + 0.0  # no "-0.0"
    points = points @ conventions.yaw(turn).T
    facing_text = "" if facing is None else f" facing {np.degrees(facing):.1f} deg,"
    axes_applied = (f"rotated {axes_in_file.split(' ')[0]} to +z; heading {how}:{facing_text} "
                    f"yawed {np.degrees(turn):.1f} deg to face +x")

    valid = np.all(np.isfinite(points), axis=2)
    if not valid.any():
        raise NoValidDataError(f"{raw.source}: no valid sample in the time window selected")
    points, valid, filled, gap_issues = fill_gaps(raw.names, points, valid, clip_rate, max_gap)
    issues += gap_issues
    height = conventions.body_extent(points)
    low, high = conventions.PLAUSIBLE_HEIGHT
    if not low <= height <= high:
        issues.append(f"units: the body is {height:.3g} m tall in metres, outside "
                      f"{low}-{high} m; check the units")
    metadata = dict(raw.metadata, first_frame=first, rotation=(
        conventions.yaw(turn) @ rotation).tolist(), max_gap=max_gap)
    return MarkerTrajectory(raw.names, points, clip_rate, valid, filled, raw.source,
                            raw.declared_units, units_applied, axes_in_file, axes_applied,
                            issues, metadata)


def _window(start: float | None, end: float | None) -> str:
    """The time window in words, naming only the bounds given."""
    first = "the first frame" if start is None else f"start (--start) {start:g} s"
    last = "the last frame" if end is None else f"end (--end) {end:g} s"
    return f"from {first} to {last}"
