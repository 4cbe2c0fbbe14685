"""``MarkerTrajectory``: human landmarks over time, whatever file they came from.

Positions are in metres in the toolkit's frame: right-handed, z up, x forward (the subject's
facing direction where the readers can detect it). Every reader produces this type; the
marker-set and scaling code consume it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.fileio import load_archive, require, save_archive, software_versions
from retarget.exceptions import InvalidMarkerTrajectoryError

KIND = "MarkerTrajectory"


@dataclass
class MarkerTrajectory:
    """Landmark positions sampled at a constant rate.

    names: (M,) marker (or BVH joint) names, unique.
    positions: (T, M, 3) positions, m, toolkit frame; NaN where ``valid`` is False.
    rate: samples per second, Hz.
    valid: (T, M) True where the marker was seen (or a short gap was filled).
    filled: (T, M) True where a short gap was filled by interpolation (a subset of ``valid``).
    source: the file read, for messages.
    units_in_file: the length unit the file declared ("" if it declared none).
    units_applied: the unit used and how it was chosen, e.g. "mm (POINT:UNITS)".
    axes_in_file: the file's up axis and how it was known, e.g. "+y up (detected)".
    axes_applied: the rotation applied to reach the toolkit frame, in words.
    issues: one line per thing a quality report should show (gaps, mismatches, dropped points).
    metadata: provenance and parameters (reader options, header fields).
    """

    names: tuple[str, ...]
    positions: np.ndarray
    rate: float
    valid: np.ndarray
    filled: np.ndarray | None = None
    source: str = ""
    units_in_file: str = ""
    units_applied: str = ""
    axes_in_file: str = ""
    axes_applied: str = ""
    issues: list[str] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.names = tuple(str(n) for n in self.names)
        self.positions = np.asarray(self.positions, dtype=float)
        self.valid = np.asarray(self.valid, dtype=bool)
        count = len(self.names)
        where = f"{self.source}: " if self.source else ""
        if self.positions.ndim != 3 or self.positions.shape[1:] != (count, 3):
            raise InvalidMarkerTrajectoryError(
                f"{where}positions has shape {self.positions.shape}, expected (T, {count}, 3)")
        if self.valid.shape != self.positions.shape[:2]:
            raise InvalidMarkerTrajectoryError(
                f"{where}valid has shape {self.valid.shape}, expected {self.positions.shape[:2]}")
        self.filled = (np.zeros_like(self.valid) if self.filled is None
                       else np.asarray(self.filled, dtype=bool))
        if self.filled.shape != self.valid.shape or np.any(self.filled & ~self.valid):
            raise InvalidMarkerTrajectoryError(f"{where}filled must be a (T, M) subset of valid")
        if len(set(self.names)) != count:
            repeated = sorted({n for n in self.names if self.names.count(n) > 1})
            raise InvalidMarkerTrajectoryError(f"{where}marker names must be unique; repeated: "
                                               f"{', '.join(repeated)}")
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise InvalidMarkerTrajectoryError(
                f"{where}rate is {self.rate}, expected a positive number of Hz")
        self.rate = float(self.rate)
        # Invalid samples carry NaN so that no consumer can use them by accident.
        self.valid &= np.all(np.isfinite(self.positions), axis=2)
        self.positions[~self.valid] = np.nan

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def time(self) -> np.ndarray:
        """(T,) sample times from 0, s."""
        return np.arange(self.n_frames) / self.rate

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InvalidMarkerTrajectoryError(
                f"{self.source}: no marker named '{name}'") from None

    def marker(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(T, 3) positions (m) and (T,) validity of one marker."""
        i = self.index(name)
        return self.positions[:, i], self.valid[:, i]

    def frames(self, start: int, stop: int) -> MarkerTrajectory:
        """Frames ``start`` to ``stop`` (exclusive) as a new trajectory."""
        return MarkerTrajectory(
            self.names, self.positions[start:stop].copy(), self.rate,
            self.valid[start:stop].copy(), self.filled[start:stop].copy(), self.source,
            self.units_in_file, self.units_applied, self.axes_in_file, self.axes_applied,
            list(self.issues), dict(self.metadata))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the archive (``.npz``) atomically."""
        arrays = {"names": np.array(self.names), "positions": self.positions,
                  "rate": np.array(self.rate), "valid": self.valid, "filled": self.filled}
        metadata = {"source": self.source, "units_in_file": self.units_in_file,
                    "units_applied": self.units_applied, "axes_in_file": self.axes_in_file,
                    "axes_applied": self.axes_applied, "issues": self.issues,
                    "metadata": self.metadata, "software": software_versions()}
        return save_archive(path, KIND, arrays, metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> MarkerTrajectory:
        arrays, meta = load_archive(path, KIND)
        require(arrays, path, "names", "positions", "rate", "valid", "filled")
        try:
            return cls(tuple(arrays["names"]), arrays["positions"], float(arrays["rate"]),
                       arrays["valid"], arrays["filled"], meta.get("source", ""),
                       meta.get("units_in_file", ""), meta.get("units_applied", ""),
                       meta.get("axes_in_file", ""), meta.get("axes_applied", ""),
                       list(meta.get("issues", [])), dict(meta.get("metadata", {})))
        except InvalidMarkerTrajectoryError as exc:
            raise InvalidMarkerTrajectoryError(f"{path}: {exc}") from None
