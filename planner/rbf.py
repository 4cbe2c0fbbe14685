"""Time-delay RBF network (thesis §4.1, eq 4.1–4.4): Gaussian kernels on the scaled input α plus
an affine part, with linear output weights.

Design, and why:
- Centres: k-means++ seeding on the scaled training rows, then a few Lloyd iterations
  (``scipy.cluster.vq.kmeans2``). Seeding is written here because SciPy's recomputes every
  distance for every new centre (O(K² N)); this one keeps the running minimum (O(K N)).
- Widths: one per kernel, ``width_scale`` × the distance from the centre to its nearest
  *earlier* centre (k-means++ order). Early centres lie far apart and get wide kernels, late
  ones fill gaps with narrow kernels, so every prefix of the centre list is a complete
  multi-resolution basis — which lets the kernel count be chosen from nested prefixes for free.
  In the scaled space a kernel is exp(−‖α − μ_k‖² / (2σ_k²)), i.e. eq 4.2 with
  Σ_k = 2σ_k² diag(input_std²) in raw units.
- Affine part [1, α]: carries the near-linear share of the dynamics and makes the model fall
  back to a linear extrapolation rather than to zero outside the kernels.
- Output weights: ridge regression from the normal equations, accumulated over chunks of rows:
  memory is O(K² + chunk·K) whatever the number of rows N (the thesis stored the N × K design
  matrix and stopped at 3,000 kernels). The kernel count (nested prefixes K/4, K/2, K) and the
  ridge λ are chosen on held-out rows (the last episode, or the last 20 % of a single one).
- Prediction: the part of α shared by every candidate of a planning step (past states and
  actions) enters the squared distances once; only the candidate's few features cost
  K × (its width) per candidate. That shared distance also bounds each kernel's value for every
  candidate, so kernels far from the current history are skipped with a guaranteed bound on
  the error (``truncation``): in a step, typically only the kernels near the current history
  matter. Candidates are evaluated in chunks.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.linalg import LinAlgError, cho_factor, cho_solve, solve

from planner.predictor import Predictor

_RIDGE_GRID = (1e-8, 1e-6, 1e-4, 1e-2, 1e-1)


class TimeDelayRBF(Predictor):
    """n_kernels: kernel count (None: ``rows_per_kernel`` training rows per kernel, at most
        ``max_kernels``; the fit may keep a prefix of K/4 or K/2 if held-out error says so).
    width_scale: kernel width relative to the spacing of the centres.
    ridge: λ relative to the mean diagonal of the normal matrix (None: chosen from a grid).
    lloyd_iterations: k-means refinement steps after seeding (0 keeps seeded data points).
    chunk_size: rows per block in fitting and candidates per block in prediction.
    truncation: in a planning step, kernels are skipped when the bounds of their contributions
        sum to less than this (scaled output units; 0 evaluates every kernel).
    """

    kind = "TimeDelayRBF"
    weight_fields = ("centres", "widths", "weights")

    def __init__(self, order: int = 2, *, n_kernels: int | None = None, max_kernels: int = 3000,
                 rows_per_kernel: int = 4, width_scale: float = 2.0, ridge: float | None = None,
                 lloyd_iterations: int = 3, chunk_size: int = 2048, truncation: float = 1e-6,
                 **base: Any) -> None:
        super().__init__(order, **base)
        self.n_kernels = n_kernels
        self.max_kernels = int(max_kernels)
        self.rows_per_kernel = int(rows_per_kernel)
        self.width_scale = float(width_scale)
        self.ridge = ridge
        self.lloyd_iterations = int(lloyd_iterations)
        self.chunk_size = int(chunk_size)
        self.truncation = float(truncation)
        self.centres = np.empty((0, 0))  # (K, D) scaled input units
        self.widths = np.empty(0)        # (K,) scaled input units
        self.weights = np.empty((0, 0))  # (1 + D + K, S): bias, linear, kernels

    def _parameters(self) -> dict[str, Any]:
        return {"n_kernels": self.n_kernels, "max_kernels": self.max_kernels,
                "rows_per_kernel": self.rows_per_kernel, "width_scale": self.width_scale,
                "ridge": self.ridge, "lloyd_iterations": self.lloyd_iterations,
                "chunk_size": self.chunk_size, "truncation": self.truncation}

    def _weights(self) -> dict[str, np.ndarray]:
        return {"centres": self.centres, "widths": self.widths, "weights": self.weights}

    def _set_weights(self, weights: dict[str, np.ndarray]) -> None:
        self.centres, self.widths, self.weights = (weights[k] for k in self.weight_fields)

    # ---------------------------------------------------------------- fitting
    def _fit_scaled(self, inputs: np.ndarray, targets: np.ndarray, groups: np.ndarray) -> None:
        rng = np.random.default_rng(self.seed)
        n_rows = len(inputs)
        count = self.n_kernels or int(np.clip(n_rows // self.rows_per_kernel, 8,
                                              self.max_kernels))
        count = min(count, n_rows)
        centres = _kmeans_pp(inputs, count, rng)
        if self.lloyd_iterations > 0:
            with warnings.catch_warnings():  # an emptied cluster keeps its seed: harmless here
                warnings.simplefilter("ignore")
                centres, _ = kmeans2(inputs, centres, iter=self.lloyd_iterations,
                                     minit="matrix", missing="warn")
        self.centres, self.widths = centres, self.width_scale * _spacing(centres)

        held_out = _held_out_rows(groups)
        gram_fit, cross_fit = self._normal_equations(inputs[~held_out], targets[~held_out])
        gram_val, cross_val = self._normal_equations(inputs[held_out], targets[held_out])
        target_energy = float(np.sum(targets[held_out] ** 2))
        n_affine = 1 + inputs.shape[1]
        prefixes = sorted({max(8, count // 4), max(8, count // 2), count} & set(
            range(1, count + 1)))
        ridges = (self.ridge,) if self.ridge is not None else _RIDGE_GRID
        trials = []
        for k in prefixes:
            p = n_affine + k
            for ridge in ridges:
                w = _ridge_solve(gram_fit[:p, :p], cross_fit[:p], ridge, n_affine)
                error = (np.sum(w * (gram_val[:p, :p] @ w)) - 2 * np.sum(w * cross_val[:p])
                         + target_energy)
                trials.append((error, k, ridge))
        _, best_k, best_ridge = min(trials)
        p = n_affine + best_k
        self.centres, self.widths = self.centres[:best_k], self.widths[:best_k]
        self.weights = _ridge_solve((gram_fit + gram_val)[:p, :p],
                                    (cross_fit + cross_val)[:p], best_ridge, n_affine)
        n_held = int(held_out.sum())
        self.fit_info.update({
            "n_kernels": best_k, "ridge": best_ridge, "kernels_seeded": count,
            "held_out_rows": n_held,
            "validation": [{"n_kernels": k, "ridge": r, "rms_scaled": float(
                np.sqrt(max(e, 0.0) / max(n_held * targets.shape[1], 1)))}
                for e, k, r in trials]})

    def _normal_equations(self, inputs: np.ndarray, targets: np.ndarray):
        p = 1 + inputs.shape[1] + len(self.centres)
        gram, cross = np.zeros((p, p)), np.zeros((p, targets.shape[1]))
        for start in range(0, len(inputs), self.chunk_size):
            block = self._design(inputs[start:start + self.chunk_size])
            gram += block.T @ block
            cross += block.T @ targets[start:start + self.chunk_size]
        return gram, cross

    def _design(self, inputs: np.ndarray) -> np.ndarray:
        """(c, D) scaled inputs → (c, 1 + D + K) design rows [1, α, kernels]."""
        squared = (np.sum(inputs**2, axis=1)[:, None] - 2 * inputs @ self.centres.T
                   + np.sum(self.centres**2, axis=1)[None, :])
        kernels = np.exp(-np.maximum(squared, 0.0) / (2 * self.widths**2))
        return np.hstack([np.ones((len(inputs), 1)), inputs, kernels])

    # ---------------------------------------------------------------- prediction
    def _predict_scaled(self, inputs: np.ndarray) -> np.ndarray:
        return np.vstack([self._design(inputs[s:s + self.chunk_size]) @ self.weights
                          for s in range(0, len(inputs), self.chunk_size)]
                         or [np.empty((0, self.weights.shape[1]))])

    def _conditioned(self, shared: np.ndarray):
        d0 = len(shared)
        inverse = 1.0 / (2 * self.widths**2)
        n_affine = 1 + self.centres.shape[1]
        kernel_weights = self.weights[n_affine:]
        # A kernel's value is at most exp(−‖shared − μ_shared‖² / 2σ²) whatever the candidate:
        # drop the kernels whose bounds sum to less than the tolerance (a guaranteed error bound).
        shared_sq = np.sum((self.centres[:, :d0] - shared) ** 2, axis=1)
        bound = np.exp(-shared_sq * inverse) * np.abs(kernel_weights).max(axis=1)
        order = np.argsort(bound)
        active = np.sort(order[np.searchsorted(np.cumsum(bound[order]), self.truncation):])
        centres_new = self.centres[active, d0:]
        base = (shared_sq[active] + np.sum(centres_new**2, axis=1)) * inverse[active]
        scaled_centres = 2 * centres_new.T * inverse[active]
        inverse, kernel_weights = inverse[active], kernel_weights[active]
        affine_shared = self.weights[0] + shared @ self.weights[1:1 + d0]
        affine_new = self.weights[1 + d0:n_affine]

        def predict(new: np.ndarray) -> np.ndarray:
            out = []
            for s in range(0, len(new), self.chunk_size):
                block = new[s:s + self.chunk_size]
                exponent = block @ scaled_centres
                exponent -= base
                exponent -= np.sum(block**2, axis=1)[:, None] * inverse
                np.minimum(exponent, 0.0, out=exponent)
                np.exp(exponent, out=exponent)
                out.append(exponent @ kernel_weights + affine_shared + block @ affine_new)
            return np.vstack(out) if out else np.empty((0, self.weights.shape[1]))

        return predict


def _kmeans_pp(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding (D² sampling) keeping the running nearest-centre distance: O(K N D)."""
    chosen = [int(rng.integers(len(points)))]
    nearest = np.sum((points - points[chosen[0]]) ** 2, axis=1)
    for _ in range(count - 1):
        total = nearest.sum()
        if total <= 0:  # fewer distinct rows than kernels: repeat a point, widths stay finite
            index = int(rng.integers(len(points)))
        else:
            index = int(np.searchsorted(np.cumsum(nearest), rng.uniform() * total))
            index = min(index, len(points) - 1)
        chosen.append(index)
        np.minimum(nearest, np.sum((points - points[index]) ** 2, axis=1), out=nearest)
    return points[chosen].copy()


def _spacing(centres: np.ndarray) -> np.ndarray:
    """(K,) distance from each centre to its nearest earlier centre (the first takes the
    largest), floored at a quarter of the median so no kernel collapses to a spike."""
    count = len(centres)
    spacing = np.empty(count)
    nearest = np.full(count, np.inf)
    for k in range(1, count):
        np.minimum(nearest[k:], np.sqrt(np.sum((centres[k:] - centres[k - 1]) ** 2, axis=1)),
                   out=nearest[k:])
    spacing[1:] = nearest[1:]
    spacing[0] = spacing[1:].max() if count > 1 else 1.0
    floor = 0.25 * np.median(spacing) if count > 1 else 1.0
    return np.maximum(spacing, max(floor, 1e-6))


def _held_out_rows(groups: np.ndarray) -> np.ndarray:
    """(N,) mask: the last episode if there are several, else the last 20 % of the rows."""
    if groups.max() > 0:
        return groups == groups.max()
    mask = np.zeros(len(groups), dtype=bool)
    mask[int(0.8 * len(groups)):] = True
    return mask


def _ridge_solve(gram: np.ndarray, cross: np.ndarray, ridge: float, n_affine: int) -> np.ndarray:
    """Solve (G + λ·mean(diag G)·R) w = b, R = 1 on kernel weights and 1e-6 on the affine part."""
    scale = np.trace(gram) / len(gram)
    penalty = np.full(len(gram), ridge * scale)
    penalty[:n_affine] = 1e-6 * scale
    system = gram + np.diag(penalty)
    try:
        return cho_solve(cho_factor(system), cross)
    except LinAlgError:
        return solve(system, cross, assume_a="sym")
