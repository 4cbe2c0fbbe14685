"""``EigenposeModel``: normalised PCA of joint angles, direct and inverse (thesis §3.1, App. A).

Each joint is normalised over the clip, q = (θ − μ) / σ with the population σ (eq 3.3–3.6). The
covariance of the normalised data (eq 3.9–3.10, divisor n − 1) is eigen-decomposed and the
eigenvectors sorted by decreasing eigenvalue form V (eq 3.11). Eigenposes are x = Vᵀ q keeping the
first l components (eq 3.13–3.15); the inverse pads with zeros and de-normalises (eq 3.16–3.20).

A joint that does not move in the clip (σ = 0) carries no information about the posture subspace.
It is left out of the eigen-decomposition, gets a unit eigenvector of its own with eigenvalue 0
(sorted last), is normalised to q = 0 whatever its input, and is restored to its mean: the model
is finite and exact on its training clip, and holds that joint still in every generated posture.

Eigenvector signs are fixed (largest-magnitude entry positive) so the same data give the same model.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eigenpose.arrays import STILL_STD, frames_matrix, standardise
from eigenpose.exceptions import (
    ConstantDataError,
    InsufficientDataError,
    JointMismatchError,
    ModelFileError,
)
from hoap2_description.exceptions import InvalidTrajectoryError
from hoap2_description.fileio import load_archive, require, save_archive, software_versions
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS, index_of
from hoap2_description.trajectory import JointTrajectory

KIND = "EigenposeModel"
MIN_FRAMES = 3


def joint_names_for(columns: int, joints=None) -> tuple[str, ...]:
    """Validated joint names for ``columns`` columns of joint angles.

    ``joints`` may be omitted only for 25 columns (HOAP-2's canonical order) or 20 columns (the
    walking joints, canonical order).
    """
    if joints is None:
        defaults = {len(JOINT_NAMES): JOINT_NAMES, len(WALKING_JOINTS): WALKING_JOINTS}
        if columns not in defaults:
            raise JointMismatchError(
                f"data has {columns} columns; pass joints= (names of the {columns} columns) "
                f"unless it has 25 (all joints) or 20 (walking joints)")
        return defaults[columns]
    names = tuple(joints)
    if len(names) != columns:
        raise JointMismatchError(f"{len(names)} joint names given for {columns} columns")
    if len(set(names)) != len(names):
        raise JointMismatchError("joint names have duplicates")
    try:
        index_of(names)
    except KeyError as exc:
        raise JointMismatchError(str(exc.args[0])) from None
    return names


def joint_matrix(data, joints=None) -> tuple[np.ndarray, tuple[str, ...]]:
    """(n, m) joint angles (rad) and their names from a ``JointTrajectory`` or an array."""
    if isinstance(data, JointTrajectory):
        names = tuple(data.joint_names) if joints is None else tuple(joints)
        try:
            return frames_matrix(data.select(names), "trajectory q"), names
        except InvalidTrajectoryError as exc:
            raise JointMismatchError(str(exc)) from None
    array = frames_matrix(data, "joint angles")
    return array, joint_names_for(array.shape[1], joints)


@dataclass
class EigenposeModel:
    """Normalised PCA of one clip of joint angles.

    joint_names: (m,) names of the columns the model maps, in its order.
    mean: (m,) per-joint mean μ, rad.
    std: (m,) per-joint population standard deviation σ, rad; 0 for a joint that did not move.
    eigenvalues: (m,) variances of the normalised data along each eigenvector, decreasing.
    V: (m, m) orthonormal; column k is the k-th eigenvector (in normalised joint units).
    n_frames: frames of the training clip.
    metadata: provenance (source file, rate, software versions).
    """

    joint_names: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    eigenvalues: np.ndarray
    V: np.ndarray
    n_frames: int = 0
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def m(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def moving(self) -> np.ndarray:
        """(m,) True for joints that moved in the training clip."""
        return self.std > STILL_STD

    @classmethod
    def fit(cls, data, joints=None) -> EigenposeModel:
        """Fit to a ``JointTrajectory`` (all its joints, or ``joints``) or an (n, m) array, rad."""
        theta, names = joint_matrix(data, joints)
        if len(theta) < MIN_FRAMES:
            raise InsufficientDataError(
                f"{len(theta)} frames given, need at least {MIN_FRAMES} to fit a model")
        q, mean, std, moving = standardise(theta)
        if not moving.any():
            raise ConstantDataError("no joint moves in the data (every σ is 0)")
        covariance = q.T @ q / (len(q) - 1)
        values, vectors = np.linalg.eigh(covariance)
        order = np.argsort(values)[::-1]
        values, vectors = np.clip(values[order], 0.0, None), vectors[:, order]

        m, k = len(names), int(moving.sum())
        V = np.zeros((m, m))
        V[np.ix_(moving, np.arange(k))] = vectors
        V[np.flatnonzero(~moving), np.arange(k, m)] = 1.0
        pivot = np.argmax(np.abs(V), axis=0)
        V *= np.sign(V[pivot, np.arange(m)])
        eigenvalues = np.concatenate([values, np.zeros(m - k)])
        metadata = {"rate": getattr(data, "rate", None), "software": software_versions()}
        return cls(names, mean, std, eigenvalues, V, len(theta), metadata)

    def _theta(self, theta) -> np.ndarray:
        if isinstance(theta, JointTrajectory):
            return joint_matrix(theta, self.joint_names)[0]
        return frames_matrix(theta, "joint angles", columns=self.m)

    def _components(self, requested: int | None) -> int:
        count = self.m if requested is None else int(requested)
        if not 1 <= count <= self.m:
            raise InsufficientDataError(
                f"l = {count} components requested, expected 1 … {self.m}")
        return count

    def normalise(self, theta) -> np.ndarray:
        """(N, m) normalised joint data q (eq 3.6); still joints give 0."""
        theta = self._theta(theta)
        scale = np.where(self.moving, self.std, 1.0)
        return np.where(self.moving, (theta - self.mean) / scale, 0.0)

    def to_eigenposes(self, theta, l: int | None = None) -> np.ndarray:  # noqa: E741 (eq 3.14)
        """(N, l) eigenposes of (N, m) joint angles (rad) or a ``JointTrajectory``; l = m if
        None."""
        return self.normalise(theta) @ self.V[:, : self._components(l)]

    def to_joints(self, x) -> np.ndarray:
        """(N, m) joint angles, rad, from (N, l) eigenposes (zero padding, eq 3.16–3.20)."""
        x = frames_matrix(x, "eigenposes")
        count = self._components(x.shape[1])
        return (x @ self.V[:, :count].T) * self.std + self.mean

    def to_trajectory(self, x, rate: float) -> JointTrajectory:
        """Eigenposes (N, l) as a ``JointTrajectory`` of this model's joints at ``rate`` Hz."""
        return JointTrajectory(self.joint_names, rate, self.to_joints(x),
                               metadata={"source": "eigenpose.EigenposeModel.to_joints"})

    def accuracy(self) -> np.ndarray:
        """(m,) cumulative share of the training clip recovered with 1 … m components.

        Defined as explained variance of the normalised data, Σ_{i≤l} λ_i / Σ λ_i, which equals
        1 − ‖Q − Q̃_l‖²_F / ‖Q‖²_F on the training clip. Monotone; 1 from l = (moving joints) on.
        """
        return np.cumsum(self.eigenvalues) / self.eigenvalues.sum()

    def rms_error(self, theta) -> np.ndarray:
        """(m,) joint-space RMS error (rad) over all frames and joints of ``theta`` after the round
        trip through 1 … m components."""
        theta = self._theta(theta)
        x = self.to_eigenposes(theta)
        # Adding one component at a time updates the reconstruction by a rank-1 term.
        recon = np.broadcast_to(self.mean, theta.shape).copy()
        errors = np.empty(self.m)
        for k in range(self.m):
            recon += np.outer(x[:, k], self.V[:, k] * self.std)
            errors[k] = np.sqrt(np.mean((theta - recon) ** 2))
        return errors

    def accuracy_table(self, theta=None) -> list[dict[str, float]]:
        """Rows (components, accuracy %, RMS error deg) — RMS over ``theta`` if given."""
        rms = self.rms_error(theta) if theta is not None else np.full(self.m, np.nan)
        return [{"components": k + 1, "accuracy_percent": 100 * a, "rms_error_deg": np.degrees(e)}
                for k, (a, e) in enumerate(zip(self.accuracy(), rms, strict=True))]

    def save(self, path: str | os.PathLike) -> Path:
        """Write a ``EigenposeModel`` archive (hoap2_description.fileio format)."""
        return save_archive(path, KIND, self.arrays(), {**self.metadata, "n_frames": self.n_frames})

    def arrays(self) -> dict[str, np.ndarray]:
        """The model's fields as archive arrays (also embedded in ``ActionSubspace`` files)."""
        return {"joint_names": np.array(self.joint_names), "mean": self.mean, "std": self.std,
                "eigenvalues": self.eigenvalues, "V": self.V}

    @classmethod
    def from_arrays(cls, arrays: dict, metadata: dict, path) -> EigenposeModel:
        require(arrays, path, "joint_names", "mean", "std", "eigenvalues", "V")
        names = tuple(str(n) for n in arrays["joint_names"])
        m = len(names)
        for name, shape in (("mean", (m,)), ("std", (m,)), ("eigenvalues", (m,)), ("V", (m, m))):
            if arrays[name].shape != shape or not np.all(np.isfinite(arrays[name])):
                raise ModelFileError(
                    f"{path}: field '{name}' has shape {arrays[name].shape} or non-finite "
                    f"values, expected finite {shape}")
        try:
            joint_names_for(m, names)
        except JointMismatchError as exc:
            raise ModelFileError(f"{path}: field 'joint_names': {exc}") from None
        metadata = dict(metadata)
        n_frames = int(metadata.pop("n_frames", 0))
        return cls(names, arrays["mean"].astype(float), arrays["std"].astype(float),
                   arrays["eigenvalues"].astype(float), arrays["V"].astype(float), n_frames,
                   metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> EigenposeModel:
        arrays, metadata = load_archive(path, KIND)
        return cls.from_arrays(arrays, metadata, path)
