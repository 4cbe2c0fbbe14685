"""The cylindrical frame of a loop of eigenposes (thesis eq 3.22, §6.2) and (φ, r, h…) coordinates.

Origin: the mean of the cycle's points. Rotation: the loop's "angular momentum"
W = Σᵢ (x̂ᵢ x̂ᵢ₊₁ᵀ − x̂ᵢ₊₁ x̂ᵢᵀ) over consecutive re-centred points, the pair (last, first) included
since the cycle is a loop. In 3-D, W is the cross-product matrix of Σᵢ x̂ᵢ × x̂ᵢ₊₁, so the plane it
rotates in is the one orthogonal to eq 3.22's z_θ; in n-D the rotation plane is W's dominant
2-plane (its two leading singular vectors), which generalises eq 3.22 without privileging the
first two eigenpose axes.

x_θ: direction of largest variance of the points within the rotation plane. y_θ: the in-plane unit
vector orthogonal to x_θ with x_θᵀ W y_θ > 0, so the loop runs counter-clockwise (φ increases).
Heights h₁ … h_{n−2}: an orthonormal basis of the rest, ordered by decreasing variance of the
points, the last flipped if needed to make det[x y h…] = +1 (right-handed; in 3-D this makes
h₁ = z_θ = x_θ × y_θ, eq 3.22's axis exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eigenpose.arrays import frames_matrix
from eigenpose.exceptions import EmbeddingError, InsufficientDataError

MIN_POINTS = 4


@dataclass(frozen=True)
class CylindricalFrame:
    """origin: (n,) eigenpose at the frame's zero. basis: (n, n) orthonormal, det +1; columns are
    x_θ, y_θ, h₁ … h_{n−2} expressed in eigenpose coordinates."""

    origin: np.ndarray
    basis: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.origin)

    @classmethod
    def fit(cls, points) -> CylindricalFrame:
        """Frame of an (N, n) cycle of eigenposes in temporal order (n ≥ 3)."""
        points = frames_matrix(points, "cycle points", min_rows=MIN_POINTS)
        n = points.shape[1]
        if n < 3:
            raise InsufficientDataError(
                f"cycle points have {n} components, need at least 3 (φ, r and one height)")
        origin = points.mean(axis=0)
        centred = points - origin
        following = np.roll(centred, -1, axis=0)
        momentum = centred.T @ following - following.T @ centred
        u, s, _ = np.linalg.svd(momentum)
        if s[0] <= 1e-12 * max(1.0, np.sum(centred**2)):
            raise EmbeddingError("cycle points do not rotate about their mean (no loop)")
        plane = u[:, :2]
        x_axis = plane @ np.linalg.svd(centred @ plane, full_matrices=False)[2][0]
        x_axis *= np.sign(x_axis[np.argmax(np.abs(x_axis))])
        x_in_plane = plane.T @ x_axis
        y_axis = plane @ np.array([-x_in_plane[1], x_in_plane[0]])
        if x_axis @ momentum @ y_axis < 0:
            y_axis = -y_axis
        in_plane = np.column_stack([x_axis, y_axis])
        heights = np.linalg.svd(np.eye(n) - in_plane @ in_plane.T)[0][:, : n - 2]
        # Principal axes of the points within the complement: h₁ carries the most variance.
        spread = centred @ heights
        variances, axes = np.linalg.eigh(spread.T @ spread)
        heights = heights @ axes[:, np.argsort(variances)[::-1]]
        heights *= np.sign(heights[np.argmax(np.abs(heights), axis=0), np.arange(n - 2)])
        basis = np.column_stack([in_plane, heights])
        if np.linalg.det(basis) < 0:
            basis[:, -1] *= -1
        return cls(origin, basis)

    def to_cylindrical(self, points) -> np.ndarray:
        """(N, n) [φ ∈ [0, 2π), r, h₁ … h_{n−2}] of (N, n) eigenposes."""
        local = (frames_matrix(points, "eigenposes", columns=self.dim) - self.origin) @ self.basis
        phi = np.mod(np.arctan2(local[:, 1], local[:, 0]), 2 * np.pi)
        return np.column_stack([phi, np.hypot(local[:, 0], local[:, 1]), local[:, 2:]])

    def to_cartesian(self, coords) -> np.ndarray:
        """(N, n) eigenposes of (N, n) coordinates [φ, r, h₁ …]."""
        coords = frames_matrix(coords, "cylindrical coordinates", columns=self.dim)
        phi, r = coords[:, 0], coords[:, 1]
        local = np.column_stack([r * np.cos(phi), r * np.sin(phi), coords[:, 2:]])
        return self.origin + local @ self.basis.T
