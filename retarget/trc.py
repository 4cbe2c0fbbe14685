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
        text = path.read_text(encoding="utf-8", errors="replace")
    except UnicodeError as exc:
        raise MocapFormatError(f"{path}: not a text TRC file ({exc})") from exc
    lines = text.splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MocapFormatError(f"{path}: not a TRC file (line 1 should start with "
                               "'PathFileType')")
    header, issues = _header(path, lines[1], lines[2])
    marker_count = _header_number(path, header, "NumMarkers", int)
    header_rate = _header_number(path, header, "DataRate", float)
    columns = lines[3].split("\t")
    names = tuple(c.strip() for c in columns[2:] if c.strip())
    if len(names) != marker_count:
        raise MocapFormatError(f"{path}: header NumMarkers is {marker_count}, the name row "
                               f"(line 4) lists {len(names)} markers")
    width = 1 + 3 * len(names)  # Time and x, y, z per marker, after the Frame# column
    rows, short = [], []
    data_lines = lines[5:]
    for number, line in enumerate(data_lines, start=6):
        if not line.strip():
            continue
        cells = line.split("\t")[1:1 + width]
        if len(cells) < width:
            if number == 5 + len(data_lines) and not text.endswith("\n"):
                raise MocapFormatError(f"{path}: line {number} has {len(cells) + 1} columns, "
                                       f"expected {width + 1}: the file ends inside it "
                                       "(truncated)")
            short.append(number)
        try:
            rows.append([float(c) if c.strip() else np.nan for c in cells]
                        + [np.nan] * (width - len(cells)))
        except ValueError as exc:
            raise MocapFormatError(f"{path}: line {number}: {exc}") from None
    if short:
        issues.append(f"columns: {len(short)} row(s) end before the last marker's columns "
                      f"(first: line {short[0]}); the missing cells are gaps")
    if not rows:
        raise MocapFormatError(f"{path}: no data rows")
    announced = header.get("NumFrames", "")
    if announced.isdigit() and int(announced) != len(rows):
        issues.append(f"frames: header NumFrames is {announced}, the file holds {len(rows)} "
                      "rows; read the rows")
    table = np.array(rows)
    times, points = table[:, 0], table[:, 1:].reshape(len(table), len(names), 3)
    rate, keep = _resolve_rate(path, header_rate, times, issues)
    points = points[keep]
    points[np.all(points == 0, axis=2)] = np.nan
    return RawPoints(str(path), names, points, rate, header["Units"], "TRC header Units", "",
                     issues, {"format": "trc", "header": header})


def read_trc(path: str | os.PathLike, units: str | None = None, up: str | None = None,
             start: float | None = None, end: float | None = None,
             rate: float | None = None) -> MarkerTrajectory:
    """Read a TRC file as a ``MarkerTrajectory`` (see ``retarget.raw.to_trajectory``)."""
    return to_trajectory(read_trc_raw(path), units, up, start, end, rate)


def _header(path: Path, keys_line: str, values_line: str) -> tuple[dict[str, str], list[str]]:
    """The header fields of lines 2 and 3 by name, and issue lines. Tabs may be repeated
    (OpenSim's own examples have them); fields are then matched by position."""
    keys, values = keys_line.split(), values_line.split()
    issues = []
    if len(keys) != len(values):
        issues.append(f"header: line 2 names {len(keys)} fields, line 3 gives {len(values)} "
                      "values; matched by position")
    header = dict(zip(keys, values, strict=False))
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in header:
            raise MocapFormatError(f"{path}: header field '{key}' missing (lines 2-3 give "
                                   f"{', '.join(header) or 'none'}; expected DataRate, "
                                   "NumMarkers and Units among them)")
    return header, issues


def _header_number(path: Path, header: dict[str, str], key: str, kind: type) -> float:
    try:
        return kind(header[key])
    except ValueError:
        raise MocapFormatError(f"{path}: header {key} is '{header[key]}', expected "
                               f"{'an integer' if kind is int else 'a number'}") from None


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
