"""``ActionSubspace``: a periodic motion as one closed curve of eigenposes (thesis §3.3–3.4, §6.2).

The cycle's eigenposes are put in their cylindrical frame (``CylindricalFrame``) and the curve is
learned as [r, h₁ … h_{n−2}] = g(φ) (``embedding``). Scaling by f (§3.4) multiplies the curve about
the frame's origin: g_f = f·g, so every point of the loop moves f times as far from the origin;
the frame, and so the meaning of (φ, r, h), does not change. ``refit`` learns a new g through new
coordinates in the same frame (the planner does this after each episode).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from eigenpose.arrays import frames_matrix
from eigenpose.cylindrical import CylindricalFrame
from eigenpose.embedding import EMBEDDINGS, TWO_PI
from eigenpose.exceptions import EmbeddingError, InsufficientDataError, ModelFileError
from eigenpose.model import EigenposeModel
from hoap2_description.fileio import load_archive, require, save_archive, software_versions

KIND = "ActionSubspace"
MODEL_PREFIX = "model_"


def thesis_method(dim: int) -> str:
    """The thesis's choice of g: an RBF network for 3-D eigenposes, a cubic spline beyond."""
    return "rbf" if dim == 3 else "spline"


@dataclass(frozen=True)
class ActionSubspace:
    """model: the eigenpose model whose first ``dim`` components the subspace lives in.
    frame: the cylindrical frame. coords: (N, n) training coordinates [φ, r, h…] g was fitted to.
    method: "rbf" or "spline"; options: its keyword arguments. scale: the factor f applied to g."""

    model: EigenposeModel
    frame: CylindricalFrame
    coords: np.ndarray
    method: str
    options: dict[str, Any] = field(default_factory=dict)
    scale: float = 1.0
    embedding: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.method not in EMBEDDINGS:
            raise EmbeddingError(f"method is '{self.method}', expected one of {sorted(EMBEDDINGS)}")
        if self.embedding is None:
            fitted = EMBEDDINGS[self.method].fit(self.coords[:, 0], self.coords[:, 1:],
                                                 **self.options)
            object.__setattr__(self, "embedding", fitted)

    @property
    def dim(self) -> int:
        """n: the number of eigenpose components used."""
        return self.frame.dim

    @classmethod
    def fit(cls, model: EigenposeModel, cycle_points, method: str | None = None,
            max_gap: float = np.pi / 2, **options) -> ActionSubspace:
        """Embed an (N, n) cycle of eigenposes in temporal order; method defaults to the thesis's
        (``thesis_method``). max_gap: largest phase gap (rad) the points may leave uncovered."""
        points = frames_matrix(cycle_points, "cycle points")
        if points.shape[1] > model.m:
            raise InsufficientDataError(
                f"cycle points have {points.shape[1]} components, the model has {model.m}")
        frame = CylindricalFrame.fit(points)
        coords = frame.to_cylindrical(points)
        phases = np.sort(coords[:, 0])
        gap = np.max(np.diff(np.concatenate([phases, [phases[0] + TWO_PI]])))
        if gap > max_gap:
            raise EmbeddingError(
                f"cycle points leave a phase gap of {np.degrees(gap):.0f}° (max "
                f"{np.degrees(max_gap):.0f}°): they do not wind around their mean")
        return cls(model, frame, coords, method or thesis_method(frame.dim), dict(options))

    @classmethod
    def from_joint_cycle(cls, model: EigenposeModel, theta, dim: int, method: str | None = None,
                         **options) -> ActionSubspace:
        """Embed a cycle of (N, m) joint angles (rad) through the model's first ``dim``
        components."""
        return cls.fit(model, model.to_eigenposes(theta, dim), method, **options)

    def _coords(self, coords) -> np.ndarray:
        return frames_matrix(coords, "coordinates", columns=self.dim)

    def to_coordinates(self, points) -> np.ndarray:
        """(N, n) [φ ∈ [0, 2π), r, h₁ …] of (N, n) eigenposes."""
        return self.frame.to_cylindrical(points)

    def to_points(self, coords) -> np.ndarray:
        """(N, n) eigenposes of (N, n) coordinates [φ, r, h₁ …]."""
        return self.frame.to_cartesian(self._coords(coords))

    def to_joints(self, coords) -> np.ndarray:
        """(N, m) joint angles, rad, of (N, n) coordinates."""
        return self.model.to_joints(self.to_points(coords))

    def g(self, phi) -> np.ndarray:
        """(N, n − 1) [r, h₁ …] of the learned (scaled) curve at (N,) phases, rad."""
        return self.scale * self.embedding(phi)

    def loop(self, phi) -> np.ndarray:
        """(N, n) coordinates [φ, g(φ)] of the learned curve at (N,) phases, rad."""
        phi = np.ravel(np.asarray(phi, dtype=float))
        return np.column_stack([phi, self.g(phi)])

    def scaled(self, f: float) -> ActionSubspace:
        """The subspace with its curve scaled by f > 0 about the frame's origin (thesis §3.4)."""
        if not (np.isfinite(f) and f > 0):
            raise EmbeddingError(f"scale factor is {f}, expected a positive number")
        return replace(self, scale=self.scale * float(f), embedding=self.embedding)

    def refit(self, coords) -> ActionSubspace:
        """A new g through (N, n) coordinates in this frame (same method and options, scale 1)."""
        return replace(self, coords=self._coords(coords).copy(), scale=1.0, embedding=None)

    def save(self, path: str | os.PathLike) -> Path:
        """Write an ``ActionSubspace`` archive, the eigenpose model included; g is re-fitted from
        the stored training coordinates on load (the fit is deterministic)."""
        arrays = {MODEL_PREFIX + k: v for k, v in self.model.arrays().items()}
        arrays.update(origin=self.frame.origin, basis=self.frame.basis, coords=self.coords,
                      scale=np.array(self.scale))
        metadata = {"method": self.method, "options": self.options,
                    "embedding": self.embedding.parameters(), "model": self.model.metadata,
                    "software": software_versions()}
        return save_archive(path, KIND, arrays, metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> ActionSubspace:
        arrays, metadata = load_archive(path, KIND)
        require(arrays, path, "origin", "basis", "coords", "scale")
        model = EigenposeModel.from_arrays(
            {k[len(MODEL_PREFIX):]: v for k, v in arrays.items() if k.startswith(MODEL_PREFIX)},
            metadata.get("model", {}), path)
        n = len(arrays["origin"])
        for name, shape in (("basis", (n, n)), ("coords", (len(arrays["coords"]), n))):
            if arrays[name].shape != shape:
                raise ModelFileError(
                    f"{path}: field '{name}' has shape {arrays[name].shape}, expected {shape}")
        if not 3 <= n <= model.m:
            raise ModelFileError(
                f"{path}: field 'origin' has {n} components, expected 3 … {model.m}")
        try:
            return cls(model, CylindricalFrame(arrays["origin"], arrays["basis"]), arrays["coords"],
                       str(metadata.get("method")), dict(metadata.get("options", {})),
                       float(arrays["scale"]))
        except EmbeddingError as exc:
            raise ModelFileError(f"{path}: field 'method': {exc}") from None
