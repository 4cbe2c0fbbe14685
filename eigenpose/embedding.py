"""Periodic functions of the phase φ, the embedding [r, h₁ …] = g(φ) (thesis eq 3.23, 6.10).

Both are 2π-periodic by construction, so fitting them to the points of an open (not quite
closed) cycle bridges the gap smoothly:

- ``PeriodicRBF`` (the thesis's 3-D choice): a radial-basis network on the circle. K kernels
  exp(κ (cos(φ − c_k) − 1)) — a Gaussian of width 1/√κ in angle that wraps around — at evenly
  spaced centres c_k, plus a constant, with linear output weights fitted by ridge-regularised
  least squares. It smooths: it passes near, not through, its training points.
- ``PeriodicSpline`` (the thesis's 20-D choice): scipy's periodic cubic spline through the
  points sorted by φ. It interpolates them exactly, but for points nearer in φ than
  ``MIN_KNOT_SPACING`` of the mean spacing, which are one knot at their mean: a recorded cycle's
  phase is not quite monotone (the phase of a pose that hardly moves jitters back and forth),
  and a spline through two different poses 0.001 rad apart swings far outside the motion
  between its knots, which any re-timing of the cycle then commands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from eigenpose.arrays import frames_matrix
from eigenpose.exceptions import InsufficientDataError

TWO_PI = 2 * np.pi
MIN_KNOT_SPACING = 0.25
"""Points of a spline nearer in phase than this fraction of the mean spacing (2π / points) are
one knot, at their mean phase and mean value."""


def _phase_values(phi, values) -> tuple[np.ndarray, np.ndarray]:
    phi = np.mod(frames_matrix(np.reshape(phi, (-1, 1)), "phases")[:, 0], TWO_PI)
    values = frames_matrix(values, "embedding values")
    if len(values) != len(phi):
        raise InsufficientDataError(f"{len(phi)} phases given for {len(values)} values")
    return phi, values


@dataclass(frozen=True)
class PeriodicRBF:
    """centres: (K,) rad. kappa: kernel concentration, 1/rad². weights: (K + 1, k), the last row
    is the constant term."""

    centres: np.ndarray
    kappa: float
    weights: np.ndarray
    name: ClassVar[str] = "rbf"

    @classmethod
    def fit(cls, phi, values, kernels: int = 16, width: float = 1.0,
            ridge: float = 1e-6) -> PeriodicRBF:
        """Fit to (N,) phases, rad, and (N, k) values. width: kernel width in units of the centre
        spacing. ridge: Tikhonov weight relative to the mean squared kernel activation."""
        phi, values = _phase_values(phi, values)
        kernels = int(min(kernels, len(phi)))
        if kernels < 3:
            raise InsufficientDataError(f"{len(phi)} points given, the RBF needs at least 3")
        centres = np.arange(kernels) * TWO_PI / kernels
        kappa = 1.0 / (width * TWO_PI / kernels) ** 2
        design = cls(centres, kappa, np.zeros((kernels + 1, 0)))._design(phi)
        gram = design.T @ design
        gram[np.diag_indices_from(gram)] += ridge * np.trace(gram) / len(gram)
        return cls(centres, kappa, np.linalg.solve(gram, design.T @ values))

    def _design(self, phi: np.ndarray) -> np.ndarray:
        # cos(φ − c) = cos φ cos c + sin φ sin c: one small matrix product instead of N·K cosines.
        trig = np.column_stack([np.cos(phi), np.sin(phi)])
        cosine = trig @ np.vstack([np.cos(self.centres), np.sin(self.centres)])
        return np.column_stack([np.exp(self.kappa * (cosine - 1.0)), np.ones(len(phi))])

    def __call__(self, phi) -> np.ndarray:
        """(N, k) values at (N,) phases, rad (any real phase; periodic)."""
        return self._design(np.ravel(np.asarray(phi, dtype=float))) @ self.weights

    def parameters(self) -> dict:
        return {"kernels": len(self.centres), "kappa": self.kappa}


@dataclass(frozen=True)
class PeriodicSpline:
    """spline: scipy periodic ``CubicSpline`` over one period starting at ``phase0``, rad."""

    spline: CubicSpline
    phase0: float
    name: ClassVar[str] = "spline"

    @classmethod
    def fit(cls, phi, values) -> PeriodicSpline:
        """Interpolate (N, k) values at (N,) phases, rad."""
        phi, values = _phase_values(phi, values)
        order = np.argsort(phi, kind="stable")
        phi, values = phi[order], values[order]
        near = MIN_KNOT_SPACING * TWO_PI / len(phi)
        knot = np.concatenate([[0], np.cumsum(np.diff(phi) >= near)])
        if phi[0] + TWO_PI - phi[-1] < near:  # the last knot wraps onto the first (phase < 0)
            phi = np.where(knot == knot[-1], phi - TWO_PI, phi)
            knot = np.where(knot == knot[-1], 0, knot)
        counts = np.bincount(knot)
        phi = np.bincount(knot, phi) / counts
        values = np.stack([np.bincount(knot, v) / counts for v in values.T], axis=1)
        if len(phi) < 3:
            raise InsufficientDataError(
                f"{len(phi)} distinct phases given, the spline needs at least 3")
        knots = np.concatenate([phi, [phi[0] + TWO_PI]])
        closed = np.vstack([values, values[:1]])
        return cls(CubicSpline(knots, closed, bc_type="periodic", axis=0), float(phi[0]))

    def __call__(self, phi) -> np.ndarray:
        """(N, k) values at (N,) phases, rad (any real phase; periodic)."""
        phi = np.ravel(np.asarray(phi, dtype=float))
        return self.spline(np.mod(phi - self.phase0, TWO_PI) + self.phase0)

    def parameters(self) -> dict:
        return {"knots": len(self.spline.x) - 1}


EMBEDDINGS = {"rbf": PeriodicRBF, "spline": PeriodicSpline}
