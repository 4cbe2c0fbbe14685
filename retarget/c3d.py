"""C3D reader (ezc3d): marker points in mm/cm/m, model outputs recognised and left out.

A sample is a gap when its residual is negative, its coordinates are all zero, or NaN (ezc3d
already turns negative-residual points into NaN). Points listed in POINT:ANGLES, FORCES,
MOMENTS, POWERS, SCALARS or REACTIONS, or named like a model output (``LKneeAngles``,
``RHipPower`` ...), are not positions: they are left out (and reported) unless named in ``keep``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Collection
from pathlib import Path

import numpy as np

from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory
from retarget.raw import RawPoints, to_trajectory

NON_POSITION_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
_MODEL_OUTPUT = re.compile(r"(Angles?|Forces?|Moments?|Powers?|GRF|Scalars?)$")
C3D_PARAMETER_KEY = 0x50  # byte 2 of every C3D file


def read_c3d_raw(path: str | os.PathLike, keep: Collection[str] = ()) -> RawPoints:
    """Parse a C3D file into ``RawPoints`` (file units and axes). keep: model outputs to keep."""
    import ezc3d

    path = Path(path)
    with open(path, "rb") as handle:
        head = handle.read(10)
    if len(head) < 10 or head[1] != C3D_PARAMETER_KEY:
        raise MocapFormatError(f"{path}: not a C3D file (byte 2 is not 0x50)")
    try:
        c3d = ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise MocapFormatError(f"{path}: unreadable C3D ({exc})") from exc
    point = c3d["parameters"]["POINT"]
    labels = [str(n).strip() for n in point["LABELS"]["value"]]
    data = c3d["data"]["points"]  # (4, M, T)
    header = c3d["header"]["points"]
    # ezc3d rewrites its header to what it managed to read: check the file's own header words.
    announced = {int.from_bytes(head[8:10], order) - int.from_bytes(head[6:8], order) + 1
                 for order in ("little", "big")}
    if data.shape[2] not in announced:
        expected = min(n for n in announced if n > 0) if any(n > 0 for n in announced) else 0
        raise MocapFormatError(f"{path}: truncated: header announces {expected} frames, the "
                               f"file holds {data.shape[2]}")
    residuals = c3d["data"]["meta_points"]["residuals"][0]  # (M, T)
    xyz = np.transpose(data[:3], (2, 1, 0)).astype(float)  # (T, M, 3)
    gap = (residuals.T < 0) | np.all(xyz == 0, axis=2)
    xyz[gap] = np.nan

    non_positions = {n.strip() for group in NON_POSITION_GROUPS if group in point
                     for n in point[group]["value"]}
    non_positions |= {n for n in labels if _MODEL_OUTPUT.search(n)}
    left_out = sorted(non_positions & set(labels) - set(keep))
    chosen = [i for i, n in enumerate(labels) if n not in left_out]
    issues = []
    if left_out:
        issues.append(f"left out {len(left_out)} non-position point(s) (model outputs: angles, "
                      f"forces, moments, powers): {', '.join(left_out[:6])}"
                      f"{' ...' if len(left_out) > 6 else ''}")
    units = point["UNITS"]["value"][0].strip() if "UNITS" in point else ""
    rate = float(point["RATE"]["value"][0]) if "RATE" in point else float(header["frame_rate"])
    return RawPoints(str(path), tuple(labels[i] for i in chosen), xyz[:, chosen], rate,
                     units, "POINT:UNITS", _up_hint(point), issues,
                     {"format": "c3d", "first_frame_in_file": int(header["first_frame"]),
                      "left_out": left_out})


def read_c3d(path: str | os.PathLike, units: str | None = None, up: str | None = None,
             start: float | None = None, end: float | None = None, rate: float | None = None,
             keep: Collection[str] = ()) -> MarkerTrajectory:
    """Read a C3D file as a ``MarkerTrajectory`` (see ``retarget.raw.to_trajectory``)."""
    return to_trajectory(read_c3d_raw(path, keep), units, up, start, end, rate)


def _up_hint(point: dict) -> str:
    """The up axis from POINT:Y_SCREEN ('+Z' -> '+z'), the axis a C3D viewer draws upward."""
    if "Y_SCREEN" not in point:
        return ""
    value = str(point["Y_SCREEN"]["value"][0]).strip().lower()
    return value if re.fullmatch(r"[+-][xyz]", value) else ""
