"""TRC reader (OpenSim / Motion Analysis marker text files).

Header rule for the rate: the Time column, when present, is the truth if its steps are uniform
(every step within 1 % of the median, the last step excepted): a header DataRate that disagrees
with it by more than 1 % is reported and the rate becomes 1 / median step. Frames whose time
lies off that uniform grid by more than 10 % of a step (e.g. a shorter last step left by
downsampling) are dropped and reported. Without a usable Time column the header rate is used.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory
from retarget.raw import RawPoints, to_trajectory

STEP_TOLERANCE = 0.01  # relative spread of time steps still called uniform
GRID_TOLERANCE = 0.1  # fraction of a step a frame's time may lie off the grid


def read_trc_raw(path: str | os.PathLike) -> RawPoints:
    """Parse a TRC file into ``RawPoints`` (file units and axes)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except UnicodeError as exc:
        raise MocapFormatError(f"{path}: not a text TRC file ({exc})") from exc
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MocapFormatError(f"{path}: not a TRC file (line 1 should start with "
                               "'PathFileType')")
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    header = dict(zip((k.strip() for k in keys), (v.strip() for v in values), strict=False))
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in header:
            raise MocapFormatError(f"{path}: header field '{key}' missing (line 2)")
    columns = lines[3].split("\t")
    names = tuple(c.strip() for c in columns[2:] if c.strip())
    if len(names) != int(header["NumMarkers"]):
        raise MocapFormatError(f"{path}: header NumMarkers is {header['NumMarkers']}, the "
                               f"name row lists {len(names)} markers")
    rows = []
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")
        if len(cells) < 2 + 3 * len(names):
            raise MocapFormatError(f"{path}: line {number} has {len(cells)} columns, expected "
                                   f"{2 + 3 * len(names)} (truncated?)")
        try:
            rows.append([float(c) if c.strip() else np.nan for c in cells[1:2 + 3 * len(names)]])
        except ValueError as exc:
            raise MocapFormatError(f"{path}: line {number}: {exc}") from None
    if not rows:
        raise MocapFormatError(f"{path}: no data rows")
    table = np.array(rows)
    times, points = table[:, 0], table[:, 1:].reshape(len(table), len(names), 3)
    issues: list[str] = []
    rate, keep = _resolve_rate(path, float(header["DataRate"]), times, issues)
    points = points[keep]
    points[np.all(points == 0, axis=2)] = np.nan
    return RawPoints(str(path), names, points, rate, header["Units"], "TRC header Units", "",
                     issues, {"format": "trc", "header": header})


def read_trc(path: str | os.PathLike, units: str | None = None, up: str | None = None,
             start: float | None = None, end: float | None = None,
             rate: float | None = None) -> MarkerTrajectory:
    """Read a TRC file as a ``MarkerTrajectory`` (see ``retarget.raw.to_trajectory``)."""
    return to_trajectory(read_trc_raw(path), units, up, start, end, rate)


def _resolve_rate(path: Path, header_rate: float, times: np.ndarray,
                  issues: list[str]) -> tuple[float, np.ndarray]:
    """(rate Hz, (T,) mask of frames kept) by the module's header rule."""
    keep = np.ones(len(times), dtype=bool)
    steps = np.diff(times)
    if len(steps) < 2 or not np.all(np.isfinite(times)):
        return header_rate, keep
    step = float(np.median(steps))
    if not step > 0 or np.any(np.abs(steps[:-1] - step) > STEP_TOLERANCE * step):
        issues.append(f"rate: Time column is not uniform; used the header DataRate "
                      f"{header_rate:g} Hz")
        return header_rate, keep
    rate = float(np.round(1.0 / step, 6))  # 1 / 0.04 is 24.999999999999996 in floats
    if abs(rate - header_rate) > STEP_TOLERANCE * header_rate:
        issues.append(f"rate: header DataRate says {header_rate:g} Hz but the Time column "
                      f"steps {step:g} s; used {rate:g} Hz (the Time column is uniform)")
    off_grid = np.abs((times - times[0]) / step - np.round((times - times[0]) / step))
    keep = off_grid <= GRID_TOLERANCE
    if not keep.all():
        issues.append(f"frames: dropped {int((~keep).sum())} frame(s) off the uniform time "
                      f"grid (times {', '.join(f'{t:g}' for t in times[~keep])} s)")
    return rate, keep
