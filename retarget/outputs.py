"""A retargeted ``JointTrajectory`` written as the user asked: the formats, their file names, and
why an output path cannot be written."""

from __future__ import annotations

import os
from pathlib import Path

FORMAT_SUFFIXES = {"npz": ".npz", "csv": ".csv", "motionlib": ".motionlib.npz"}
"""--format -> the default output's suffix (the output must end in the last part of it)."""


def write_output(trajectory, output: Path, output_format: str, write_csv: bool) -> None:
    """Write ``trajectory`` to ``output`` in ``output_format`` (a key of ``FORMAT_SUFFIXES``),
    and with ``write_csv`` also as the CSV beside it; each file atomically."""
    if output_format == "motionlib":
        from hoap2_description.motionlib import MotionLibrary

        MotionLibrary.from_trajectory(trajectory).save(output)
    elif output_format == "csv":
        trajectory.to_csv(output)
    else:
        trajectory.save(output)
    if write_csv and output.suffix != ".csv":
        trajectory.to_csv(output.with_suffix(".csv"))


def output_problem(path: Path) -> str:
    """Why ``path`` cannot be written ('' when nothing is known against it): a regular file in
    the way of its folder, or a folder without write permission."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        return f"{folder} is a file, not a directory"
    if path.is_dir():
        return f"{path} is a directory"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"permission denied: cannot create files in {folder}"
    return ""
