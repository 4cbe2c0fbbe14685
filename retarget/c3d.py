"""C3D reader (ezc3d): marker points in mm/cm/m, model outputs and unlabelled points left out.

Before ezc3d reads anything, the file's own header is checked against its size: the parameter
and data block offsets, the frame count, the point and analog counts and the sample format
give the least size a whole file has, so an empty, non-C3D or truncated file is refused in
milliseconds (ezc3d itself can spend tens of seconds and gigabytes on a cut-off file).

A sample is a gap when its residual is negative, its coordinates are all zero, or NaN (ezc3d
already turns negative-residual points into NaN). Points listed in POINT:ANGLES, FORCES,
MOMENTS, POWERS, SCALARS or REACTIONS, or named like a model output (``LKneeAngles``,
``RHipPower`` ...), are not positions: they are left out (and reported) unless named in ``keep``.
Unlabelled points (``*1``, ``*2`` ..., empty labels, points beyond POINT:LABELS) are left out,
so they count in no body measure (height, units, scaling), and reported by name; of points
sharing a label the one with the most samples is kept and the others are reported. A file
without a usable POINT:UNITS is taken as mm only when the body's size says so.
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory
from retarget.raw import RawPoints, to_trajectory

NON_POSITION_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
_MODEL_OUTPUT = re.compile(r"(Angles?|Forces?|Moments?|Powers?|GRF|Scalars?)$")
_UNLABELLED = re.compile(r"^(\*\d*)?$")  # Vicon's "*12" and empty labels
C3D_PARAMETER_KEY = 0x50  # byte 2 of every C3D file
BLOCK_BYTES = 512
PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}  # byte 4 of the parameter section
HEADER_BYTES = 24  # the header words read: up to the frame rate


@dataclass(frozen=True)
class C3DHeader:
    """The words of a C3D header that fix the file's layout.

    parameter_block, data_block: 1-based 512-byte blocks where the sections start;
    parameter_blocks: the parameter section's length in blocks; points: 3-D points per frame;
    analogs: analog samples per frame (all channels); first_frame, last_frame: 1-based, as the
    16-bit header words give them (a longer clip states more in its parameters);
    float_data: samples are 4-byte floats (scale factor < 0), else 2-byte integers.
    """

    processor: str
    parameter_block: int
    parameter_blocks: int
    points: int
    analogs: int
    first_frame: int
    last_frame: int
    data_block: int
    float_data: bool

    @property
    def frames(self) -> int:
        return max(0, self.last_frame - self.first_frame + 1)

    @property
    def least_size(self) -> int:
        """Bytes a whole file needs: through the parameter section and every frame's data."""
        sample = 4 if self.float_data else 2
        frame = (4 * self.points + self.analogs) * sample
        parameters_end = (self.parameter_block - 1 + self.parameter_blocks) * BLOCK_BYTES
        return max(parameters_end, (self.data_block - 1) * BLOCK_BYTES + self.frames * frame)


def read_header(path: str | os.PathLike) -> C3DHeader:
    """The header of a C3D file, checked against the file's size; ``MocapFormatError`` for an
    empty, non-C3D or truncated file. Reads a few hundred bytes, never the data."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as handle:
        head = handle.read(HEADER_BYTES)
        if size == 0:
            raise MocapFormatError(f"{path}: empty file (0 bytes), expected a C3D file")
        if len(head) < 2 or head[1] != C3D_PARAMETER_KEY:
            raise MocapFormatError(f"{path}: not a C3D file (byte 2 is not 0x50, the C3D "
                                   "parameter key)")
        if len(head) < HEADER_BYTES:
            raise MocapFormatError(f"{path}: truncated: {size} bytes, header says >= "
                                   f"{BLOCK_BYTES} (the header block)")
        parameter_block = head[0]
        if parameter_block < 2:
            raise MocapFormatError(f"{path}: not a C3D file (byte 1 puts the parameter section "
                                   f"at block {parameter_block}, expected block 2 or later)")
        handle.seek((parameter_block - 1) * BLOCK_BYTES)
        section = handle.read(4)
    if len(section) < 4:
        least = parameter_block * BLOCK_BYTES
        raise MocapFormatError(f"{path}: truncated: {size} bytes, header says >= {least} "
                               f"(the parameter section starts at block {parameter_block})")
    if section[3] not in PROCESSORS:
        raise MocapFormatError(f"{path}: not a C3D file (processor type {section[3]} at the "
                               f"start of the parameter section, expected one of "
                               f"{', '.join(f'{k} ({v})' for k, v in PROCESSORS.items())})")
    processor = PROCESSORS[section[3]]
    order = ">" if processor == "MIPS" else "<"
    points, analogs, first, last = struct.unpack(f"{order}4H", head[2:10])
    scale_bytes = head[12:16]
    if processor == "DEC":  # DEC floats keep the sign in the second byte's top bit
        scale_bytes = scale_bytes[2:] + scale_bytes[:2]
    scale = struct.unpack(f"{order}f", scale_bytes)[0]
    (data_block,) = struct.unpack(f"{order}H", head[16:18])
    header = C3DHeader(processor, parameter_block, section[2], points, analogs, first, last,
                       data_block, scale < 0)
    if size < header.least_size:
        raise MocapFormatError(
            f"{path}: truncated: {size} bytes, header says >= {header.least_size} "
            f"({header.frames} frames of {points} points and {analogs} analog samples, "
            f"{'float' if header.float_data else 'integer'} data from block {data_block})")
    return header


def read_c3d_raw(path: str | os.PathLike, keep: Collection[str] = ()) -> RawPoints:
    """Parse a C3D file into ``RawPoints`` (file units and axes). keep: model outputs to keep."""
    import ezc3d

    path = Path(path)
    read_header(path)
    try:
        c3d = ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise MocapFormatError(f"{path}: unreadable C3D ({exc})") from exc
    point = c3d["parameters"]["POINT"]
    data = c3d["data"]["points"]  # (4, M, T)
    header = c3d["header"]["points"]
    residuals = c3d["data"]["meta_points"]["residuals"][0]  # (M, T)
    xyz = np.transpose(data[:3], (2, 1, 0)).astype(float)  # (T, M, 3)
    gap = (residuals.T < 0) | np.all(xyz == 0, axis=2)
    xyz[gap] = np.nan

    issues: list[str] = []
    labels = _labels(point, xyz.shape[1], issues)
    non_positions = {n.strip() for group in NON_POSITION_GROUPS if group in point
                     for n in point[group]["value"]}
    non_positions |= {n for n in labels if _MODEL_OUTPUT.search(n)}
    left_out = sorted(non_positions & set(labels) - set(keep))
    if left_out:
        issues.append(f"left out {len(left_out)} non-position point(s) (model outputs: angles, "
                      f"forces, moments, powers): {_listed(left_out)}")
    unlabelled = [i for i, n in enumerate(labels) if _UNLABELLED.match(n)]
    if unlabelled:
        issues.append(f"left out {len(unlabelled)} unlabelled point(s), not used for the body's "
                      f"size or scaling: {_listed([_point_name(labels, i) for i in unlabelled])}")
    chosen = [i for i, n in enumerate(labels) if n not in left_out and i not in unlabelled]
    chosen, duplicates = _one_per_label(labels, chosen, np.isfinite(xyz[..., 0]), issues)
    units, units_field = _declared_units(point)
    rate = float(point["RATE"]["value"][0]) if "RATE" in point else float(header["frame_rate"])
    return RawPoints(str(path), tuple(labels[i] for i in chosen), xyz[:, chosen], rate,
                     units, units_field, _up_hint(point), issues,
                     {"format": "c3d", "first_frame_in_file": int(header["first_frame"]),
                      "left_out": left_out,
                      "unlabelled": [_point_name(labels, i) for i in unlabelled],
                      "duplicates": duplicates},
                     inferable_units=("mm",))


def read_c3d(path: str | os.PathLike, units: str | None = None, up: str | None = None,
             start: float | None = None, end: float | None = None, rate: float | None = None,
             keep: Collection[str] = ()) -> MarkerTrajectory:
    """Read a C3D file as a ``MarkerTrajectory`` (see ``retarget.raw.to_trajectory``)."""
    return to_trajectory(read_c3d_raw(path, keep), units, up, start, end, rate)


def _labels(point: dict, count: int, issues: list[str]) -> list[str]:
    """One label per data point: POINT:LABELS, LABELS2 ... cut or padded (with "") to
    ``count``, the points each frame holds; a disagreement is reported."""
    labels: list[str] = []
    for key in ["LABELS", *(f"LABELS{i}" for i in range(2, 100))]:
        if key not in point:
            break
        labels += [str(n).strip() for n in point[key]["value"]]
    used = int(point["USED"]["value"][0]) if len(point.get("USED", {}).get("value", [])) else count
    if len(labels) > count:
        issues.append(f"POINT:LABELS lists {len(labels)} names for {count} points (POINT:USED "
                      f"{used}); used the first {count}, ignored {_listed(labels[count:])}")
    elif len(labels) < count:
        issues.append(f"POINT:LABELS lists {len(labels)} names for {count} points (POINT:USED "
                      f"{used}); points {len(labels) + 1}-{count} have no label")
    return (labels + [""] * count)[:count]


def _one_per_label(labels: list[str], chosen: list[int], seen: np.ndarray,
                   issues: list[str]) -> tuple[list[int], dict[str, list[int]]]:
    """``chosen`` with one point per label, the one with the most samples (seen: (T, M)), and
    the duplicated labels with their 1-based point numbers."""
    groups: dict[str, list[int]] = {}
    for i in chosen:
        groups.setdefault(labels[i], []).append(i)
    duplicates = {name: [i + 1 for i in group] for name, group in groups.items()
                  if len(group) > 1}
    if duplicates:
        issues.append("duplicate labels, kept the point with the most samples of each: "
                      + "; ".join(f"{name} (points {', '.join(map(str, numbers))})"
                                  for name, numbers in duplicates.items()))
    kept = {max(group, key=lambda i: (seen[:, i].sum(), -i)) for group in groups.values()}
    return [i for i in chosen if i in kept], duplicates


def _declared_units(point: dict) -> tuple[str, str]:
    """(the unit POINT:UNITS declares or "", where it was looked for). ezc3d gives a missing
    POINT:UNITS as an empty one."""
    values = [str(v).strip() for v in point.get("UNITS", {}).get("value", [])]
    if values and values[0]:
        return values[0], "POINT:UNITS"
    return "", "POINT:UNITS (empty or missing)"


def _point_name(labels: list[str], index: int) -> str:
    return labels[index] or f"'' (point {index + 1})"


def _listed(names: list[str], most: int = 6) -> str:
    return ", ".join(names[:most]) + (f" ... ({len(names)} in all)" if len(names) > most else "")


def _up_hint(point: dict) -> str:
    """The up axis from POINT:Y_SCREEN ('+Z' -> '+z'), the axis a C3D viewer draws upward."""
    if "Y_SCREEN" not in point or not len(point["Y_SCREEN"]["value"]):
        return ""
    value = str(point["Y_SCREEN"]["value"][0]).strip().lower()
    return value if re.fullmatch(r"[+-][xyz]", value) else ""
