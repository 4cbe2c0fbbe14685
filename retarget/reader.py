"""``read_motion``: one entry point for every motion format, chosen by extension or content."""

from __future__ import annotations

import os
from pathlib import Path

from retarget.bvh import read_bvh
from retarget.c3d import read_c3d
from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory
from retarget.trc import read_trc

READERS = {".c3d": read_c3d, ".trc": read_trc, ".bvh": read_bvh}
_SIGNATURES = ((b"HIERARCHY", read_bvh), (b"PathFileType", read_trc))


def read_motion(path: str | os.PathLike, units: str | None = None, up: str | None = None,
                start: float | None = None, end: float | None = None,
                rate: float | None = None) -> MarkerTrajectory:
    """Read a C3D, TRC or BVH file as a ``MarkerTrajectory`` (metres, z up, x forward).

    units: overrides the file's length unit (a name of ``conventions.UNIT_FACTORS``: "mm",
    "cm", "m", "cmu" ...); up: the file's up axis ("y", "-z" ...) instead of the detected one;
    start, end: time window, s from the first frame; rate: Hz, overriding the file's. An
    unknown extension is recognised by content.
    """
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        with open(path, "rb") as handle:
            head = handle.read(64).lstrip()
        reader = next((r for sig, r in _SIGNATURES if head.startswith(sig)), None)
        if reader is None and len(head) > 1 and head[1] == 0x50:
            reader = read_c3d
    if reader is None:
        raise MocapFormatError(f"{path}: unknown motion format (expected .c3d, .trc or .bvh)")
    return reader(path, units=units, up=up, start=start, end=end, rate=rate)
