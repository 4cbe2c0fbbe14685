"""``ActionSubspace``: a periodic motion as one closed curve of eigenposes (thesis §3.3–3.4, §6.2).

The cycle's eigenposes are put in their cylindrical frame (``CylindricalFrame``) and the curve is
learned as [r, h₁ … h_{n−2}] = g(φ) (``embedding``). Scaling by f (§3.4) multiplies the curve about
the frame's origin: g_f = f·g, so every point of the loop moves f times as far from the origin;
the frame, and so the meaning of (φ, r, h), does not change. ``refit`` learns a new g through new
coordinates in the same frame (the planner does this after each episode).

Scaling centre (a deviation from the thesis, off by default). The thesis scales about the
origin, the cycle's mean posture, assuming that posture is stable; a retargeted human cycle's
mean posture need not be one the robot can stand in. ``with_centre(θ_c)`` makes ``scaled``
shrink toward a chosen joint posture θ_c instead (e.g. the home pose): with c the centre's
eigenpose projection and θ̃ the reconstruction, a point x of the scale-1 loop becomes

    θ'(x) = θ̃(c + f (x − c)) + (1 − f) (θ_c − θ̃(c)),

so f = 1 is the original motion and f → 0 gives exactly θ_c. (θ̃ is affine, so this is
θ_c + f (θ̃(x) − θ_c): joint-space scaling about θ_c.) It is carried by the frame — its origin
moves to c + f (o − c), so [φ, r, h] keep the same relation to the loop and scaling r, h by f
still scales the loop — plus a joint offset (1 − f)(θ_c − θ̃(c)) that ``to_joints`` adds.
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
    method: "rbf" or "spline"; options: its keyword arguments. scale: the factor f applied to g.
    centre: (m,) joint posture, rad, that ``scaled`` shrinks toward; None = the frame's origin
    (the thesis). joint_offset: (m,) rad added to every reconstructed posture (the centre's
    share of its reconstruction error; zero until scaled about a centre)."""

    model: EigenposeModel
    frame: CylindricalFrame
    coords: np.ndarray
    method: str
    options: dict[str, Any] = field(default_factory=dict)
    scale: float = 1.0
    embedding: Any = field(default=None, repr=False, compare=False)
    centre: np.ndarray | None = None
    joint_offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("centre", "joint_offset"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.shape != (self.model.m,) or not np.all(np.isfinite(value)):
                    raise EmbeddingError(f"{name} has shape {value.shape}, expected finite "
                                         f"({self.model.m},) joint angles, rad")
                object.__setattr__(self, name, value)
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
        joints = self.model.to_joints(self.to_points(coords))
        return joints if self.joint_offset is None else joints + self.joint_offset

    def g(self, phi) -> np.ndarray:
        """(N, n − 1) [r, h₁ …] of the learned (scaled) curve at (N,) phases, rad."""
        return self.scale * self.embedding(phi)

    def loop(self, phi) -> np.ndarray:
        """(N, n) coordinates [φ, g(φ)] of the learned curve at (N,) phases, rad."""
        phi = np.ravel(np.asarray(phi, dtype=float))
        return np.column_stack([phi, self.g(phi)])

    def stretched_loop(self, phi, steps: int) -> np.ndarray:
        """(steps, n) ``loop`` coordinates of a cycle whose (L,) phases ``phi`` (rad, in
        order) are stretched evenly over ``steps`` rows: row j at the phase of row j · L /
        steps, unwrapped and interpolated linearly (held at the last row's past it). The
        cycle slowed (or sped up) evenly, on the curve g."""
        phase = np.unwrap(np.ravel(np.asarray(phi, dtype=float)))
        phase = np.interp(np.arange(steps) * len(phase) / steps, np.arange(len(phase)), phase)
        return self.loop(np.mod(phase, 2 * np.pi))

    def with_centre(self, posture) -> ActionSubspace:
        """The subspace whose ``scaled`` shrinks toward the (m,) joint ``posture``, rad (see the
        module docstring); None: toward the frame's origin, as the thesis."""
        return replace(self, centre=None if posture is None else np.array(posture, dtype=float),
                       embedding=self.embedding)

    def scaled(self, f: float) -> ActionSubspace:
        """The subspace with its curve scaled by f > 0 about the frame's origin (thesis §3.4),
        or about ``centre`` if set: the postures then move f times as far from it."""
        if not (np.isfinite(f) and f > 0):
            raise EmbeddingError(f"scale factor is {f}, expected a positive number")
        f = float(f)
        if self.centre is None:
            return replace(self, scale=self.scale * f, embedding=self.embedding)
        c = self.model.to_eigenposes(self.centre[None, :], self.dim)[0]
        residual = self.centre - self.model.to_joints(c[None, :])[0]
        offset = np.zeros(self.model.m) if self.joint_offset is None else self.joint_offset
        frame = replace(self.frame, origin=c + f * (self.frame.origin - c))
        return replace(self, frame=frame, scale=self.scale * f, embedding=self.embedding,
                       joint_offset=residual + f * (offset - residual))

    def refit(self, coords) -> ActionSubspace:
        """A new g through (N, n) coordinates in this frame (same method and options, scale 1)."""
        return replace(self, coords=self._coords(coords).copy(), scale=1.0, embedding=None)

    def save(self, path: str | os.PathLike) -> Path:
        """Write an ``ActionSubspace`` archive, the eigenpose model included; g is re-fitted from
        the stored training coordinates on load (the fit is deterministic)."""
        arrays = {MODEL_PREFIX + k: v for k, v in self.model.arrays().items()}
        arrays.update(origin=self.frame.origin, basis=self.frame.basis, coords=self.coords,
                      scale=np.array(self.scale))
        arrays.update({name: getattr(self, name) for name in ("centre", "joint_offset")
                       if getattr(self, name) is not None})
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
        shapes = {"basis": (n, n), "coords": (len(arrays["coords"]), n),
                  "centre": (model.m,), "joint_offset": (model.m,)}
        for name, shape in shapes.items():
            if name in arrays and arrays[name].shape != shape:
                raise ModelFileError(
                    f"{path}: field '{name}' has shape {arrays[name].shape}, expected {shape}")
        if not 3 <= n <= model.m:
            raise ModelFileError(
                f"{path}: field 'origin' has {n} components, expected 3 … {model.m}")
        try:
            return cls(model, CylindricalFrame(arrays["origin"], arrays["basis"]), arrays["coords"],
                       str(metadata.get("method")), dict(metadata.get("options", {})),
                       float(arrays["scale"]), centre=arrays.get("centre"),
                       joint_offset=arrays.get("joint_offset"))
        except EmbeddingError as exc:
            raise ModelFileError(f"{path}: field 'method': {exc}") from None
