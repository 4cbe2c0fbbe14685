"""Kramer's NLPCA autoencoder and its circular-constrained variant CNLPCA (thesis §2.1).

NLPCA: input (D) → tanh encoding layer (H) → linear feature layer (P) → tanh decoding layer (H) →
linear output (D), trained so the output reproduces the input (eq 2.1). CNLPCA (Kirby & Miranda)
replaces the feature layer by a pair of nodes whose activations (p₀, q₀) are projected onto the
unit circle, p = p₀/r, q = q₀/r (eq 2.2–2.3); the pair acts as one angle θ = atan2(p, q) (eq 2.4),
so the decoder traces a closed curve as θ runs over [0, 2π).

Training: mean squared error plus a small weight decay, minimised by scipy's BFGS (L-BFGS-B for
large networks) with the gradient from back-propagation (checked against finite differences in
the tests). Inputs are centred and divided by one overall scale (the shape of the data is kept),
so the same settings suit data in any unit; ``mse`` is reported in the input's units². Seeded
initial weights.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from eigenpose.arrays import frames_matrix
from eigenpose.exceptions import InsufficientDataError, ModelFileError
from hoap2_description.fileio import require

DENSE_BFGS_LIMIT = 400  # weights
WEIGHT_COUNT = 8
"""Arrays in ``NLPCA.weights``: a weight matrix and a bias per layer, four layers."""


@dataclass(frozen=True)
class NLPCA:
    """A trained autoencoder. weights: [W1 (D,H), b1 (H,), W2 (H,P), b2 (P,), W3 (P,H), b3 (H,),
    W4 (H,D), b4 (D,)]. offset: (D,) input centre; scale: input scale (input units)."""

    weights: tuple[np.ndarray, ...]
    offset: np.ndarray
    scale: float
    decay: float = 1e-5

    bottleneck_inputs = None  # width of the layer feeding the decoder; None = feature width

    @classmethod
    def fit(cls, data, components: int = 3, hidden: int = 25, seed: int = 0,
            max_iter: int = 500, decay: float = 1e-5):
        """Train on (N, D) data. components: P feature nodes (2 for CNLPCA, fixed)."""
        x = frames_matrix(data, "training data", min_rows=2)
        offset = x.mean(axis=0)
        scale = float(np.sqrt(np.mean((x - offset) ** 2))) or 1.0
        features = cls.bottleneck_inputs or components
        rng = np.random.default_rng(seed)
        dims = x.shape[1]
        shapes = [(dims, hidden), (hidden, features), (features, hidden), (hidden, dims)]
        weights = []
        for fan_in, fan_out in shapes:
            weights += [rng.normal(0.0, 1.0 / np.sqrt(fan_in), (fan_in, fan_out)),
                        np.zeros(fan_out)]
        return cls(tuple(weights), offset, scale, decay).trained(x, max_iter)

    def trained(self, data, max_iter: int = 200):
        """Continue training from these weights on (N, D) data (same input normalisation)."""
        x = (frames_matrix(data, "training data", columns=len(self.offset), min_rows=1)
             - self.offset) / self.scale
        shapes = [w.shape for w in self.weights]
        sizes = np.cumsum([0] + [w.size for w in self.weights])

        def unpack(vector):
            return tuple(vector[a:b].reshape(s) for a, b, s in zip(sizes, sizes[1:], shapes,
                                                                   strict=False))

        def objective(vector):
            loss, grads = self._loss_and_gradient(unpack(vector), x)
            return loss, np.concatenate([g.ravel() for g in grads])

        start = np.concatenate([w.ravel() for w in self.weights])
        # Small networks (CNLPCA, tens of weights): dense BFGS, several times faster per
        # iteration than scipy's L-BFGS-B there; its O(k³) update rules it out for NLPCA's 10³.
        method = "BFGS" if len(start) <= DENSE_BFGS_LIMIT else "L-BFGS-B"
        result = minimize(objective, start, jac=True, method=method,
                          options={"maxiter": max_iter, "gtol": 1e-8})
        return replace(self, weights=unpack(result.x))

    # Forward and backward passes work on normalised inputs.
    def _encode(self, weights, x):
        w1, b1, w2, b2 = weights[:4]
        h1 = np.tanh(x @ w1 + b1)
        return h1, h1 @ w2 + b2

    def _bottleneck(self, z0):
        return z0

    def _bottleneck_gradient(self, z0, z, dz):
        return dz

    def _decode(self, weights, z):
        w3, b3, w4, b4 = weights[4:]
        h2 = np.tanh(z @ w3 + b3)
        return h2, h2 @ w4 + b4

    def _loss_and_gradient(self, weights, x):
        _, _, w2, _, w3, _, w4, _ = weights
        h1, z0 = self._encode(weights, x)
        z = self._bottleneck(z0)
        h2, y = self._decode(weights, z)
        residual = y - x
        loss = np.mean(residual**2) + self.decay * sum(np.sum(w**2) for w in weights[::2])
        dy = 2 * residual / residual.size
        da2 = (dy @ w4.T) * (1 - h2**2)
        dz0 = self._bottleneck_gradient(z0, z, da2 @ w3.T)
        da1 = (dz0 @ w2.T) * (1 - h1**2)
        grads = [x.T @ da1, da1.sum(0), h1.T @ dz0, dz0.sum(0), z.T @ da2, da2.sum(0),
                 h2.T @ dy, dy.sum(0)]
        for k in (0, 2, 4, 6):
            grads[k] = grads[k] + 2 * self.decay * weights[k]
        return loss, grads

    def _normalised(self, data) -> np.ndarray:
        return (frames_matrix(data, "data", columns=len(self.offset)) - self.offset) / self.scale

    def encode(self, data) -> np.ndarray:
        """(N, P) feature-layer values of (N, D) data."""
        return self._bottleneck(self._encode(self.weights, self._normalised(data))[1])

    def decode(self, features) -> np.ndarray:
        """(N, D) outputs for (N, P) feature-layer values."""
        return self._decode(self.weights, np.asarray(features, dtype=float))[1] * self.scale \
            + self.offset

    def reconstruct(self, data) -> np.ndarray:
        """(N, D) network output for (N, D) input."""
        return self.decode(self.encode(data))

    def mse(self, data) -> float:
        """Mean squared reconstruction error per coordinate, input units²."""
        x = frames_matrix(data, "data", columns=len(self.offset))
        return float(np.mean((self.reconstruct(x) - x) ** 2))

    def arrays(self) -> dict[str, np.ndarray]:
        """The network's fields as archive arrays (embedded in ``Segmentation`` files): ``weight_0``
        … ``weight_7`` in the order of ``weights``, ``offset``, ``scale`` and ``decay``."""
        return {**{f"weight_{i}": w for i, w in enumerate(self.weights)},
                "offset": self.offset, "scale": np.array(self.scale),
                "decay": np.array(self.decay)}

    @classmethod
    def from_arrays(cls, arrays: dict, path, prefix: str = ""):
        """The network stored under ``prefix`` + the ``arrays()`` names in an archive read from
        ``path``. A missing field raises ``FileFormatError``, inconsistent shapes
        ``ModelFileError``; both name the file and the field."""
        names = [f"{prefix}weight_{i}" for i in range(WEIGHT_COUNT)]
        require(arrays, path, *names, f"{prefix}offset", f"{prefix}scale", f"{prefix}decay")
        weights = tuple(np.asarray(arrays[name], dtype=float) for name in names)
        offset = np.asarray(arrays[f"{prefix}offset"], dtype=float)
        dims, hidden = weights[0].shape if weights[0].ndim == 2 else (0, 0)
        features = weights[2].shape[1] if weights[2].ndim == 2 else 0
        hidden_out = weights[4].shape[1] if weights[4].ndim == 2 else 0
        if cls.bottleneck_inputs is not None and features != cls.bottleneck_inputs:
            raise ModelFileError(f"{path}: field '{names[2]}' has {features} feature nodes, "
                                 f"expected {cls.bottleneck_inputs}")
        expected = [(dims, hidden), (hidden,), (hidden, features), (features,),
                    (features, hidden_out), (hidden_out,), (hidden_out, dims), (dims,)]
        for name, w, shape in zip(names, weights, expected, strict=True):
            if w.shape != shape or not np.all(np.isfinite(w)):
                raise ModelFileError(f"{path}: field '{name}' has shape {w.shape} or non-finite "
                                     f"values, expected finite {shape}")
        if offset.shape != (dims,) or not np.all(np.isfinite(offset)):
            raise ModelFileError(f"{path}: field '{prefix}offset' has shape {offset.shape} or "
                                 f"non-finite values, expected finite {(dims,)}")
        scale, decay = (np.asarray(arrays[f"{prefix}{key}"]) for key in ("scale", "decay"))
        for key, value in (("scale", scale), ("decay", decay)):
            if value.shape != () or value.dtype.kind != "f" or not np.isfinite(value):
                raise ModelFileError(f"{path}: field '{prefix}{key}' is {value!r}, expected a "
                                     "finite number")
        if scale <= 0:
            raise ModelFileError(f"{path}: field '{prefix}scale' is {float(scale)}, expected > 0")
        return cls(weights, offset, float(scale), float(decay))


class CNLPCA(NLPCA):
    """NLPCA whose feature layer is one angle: a node pair projected onto the unit circle."""

    bottleneck_inputs = 2

    @classmethod
    def fit(cls, data, hidden: int = 3, seed: int = 0, max_iter: int = 500,
            decay: float = 1e-5):
        """Train on (N, D) data; thesis sizes 3-3-2-3-3 for 3-D features (hidden = 3)."""
        if len(np.asarray(data)) < 3:
            raise InsufficientDataError("CNLPCA needs at least 3 points")
        return super().fit(data, 2, hidden, seed, max_iter, decay)

    def _bottleneck(self, z0):
        radius = np.linalg.norm(z0, axis=1, keepdims=True)
        return z0 / np.maximum(radius, 1e-12)

    def _bottleneck_gradient(self, z0, z, dz):
        radius = np.maximum(np.linalg.norm(z0, axis=1, keepdims=True), 1e-12)
        return (dz - z * np.sum(z * dz, axis=1, keepdims=True)) / radius

    def angle(self, data) -> np.ndarray:
        """(N,) angular parameter θ = atan2(p, q) ∈ [0, 2π) of (N, D) data (eq 2.4)."""
        p, q = self.encode(data).T
        return np.mod(np.arctan2(p, q), 2 * np.pi)

    def curve(self, samples: int = 200) -> np.ndarray:
        """(samples, D) the network's closed curve, θ over [0, 2π) at equal steps."""
        theta = np.arange(samples) * 2 * np.pi / samples
        return self.decode(np.column_stack([np.sin(theta), np.cos(theta)]))
