"""``read_motion``: one entry point for every motion format, chosen by extension or content."""

from __future__ import annotations

import importlib
import os
from pathlib import Path

from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory

FORMATS = {".c3d": "c3d", ".trc": "trc", ".bvh": "bvh"}
"""Extension -> the module ``retarget.<name>`` whose ``read_<name>`` reads it. A run reads one
format: the other readers are not imported."""
_SIGNATURES = ((b"HIERARCHY", ".bvh"), (b"PathFileType", ".trc"))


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
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        with open(path, "rb") as handle:
            head = handle.read(64).lstrip()
        suffix = next((s for signature, s in _SIGNATURES if head.startswith(signature)), None)
        if suffix is None and len(head) > 1 and head[1] == 0x50:
            suffix = ".c3d"
    if suffix is None:
        raise MocapFormatError(f"{path}: unknown motion format (expected .c3d, .trc or .bvh)")
    name = FORMATS[suffix]
    reader = getattr(importlib.import_module(f"retarget.{name}"), f"read_{name}")
    return reader(path, units=units, up=up, start=start, end=end, rate=rate)
