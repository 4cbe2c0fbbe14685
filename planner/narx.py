"""NARX predictor (thesis §6.3, eq 6.11): a one-hidden-layer feed-forward network
ω_{t+1} = f(ω_t, a_t, ω_{t−1}, a_{t−1}) (thesis: 12-5-3, tanh hidden units, linear outputs).

Trained series-parallel (open loop: the recorded states are the inputs) by L-BFGS
(``scipy.optimize.minimize``) on the mean squared error plus weight decay, with the analytic
gradient of ``loss_and_gradient``. Evaluated closed-loop with ``Predictor.rollout``, which feeds
its own predictions back. The thesis found it less accurate than the RBF network but more
robust out of range (§7.6): tanh units saturate instead of vanishing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize

from planner.predictor import Predictor


class NARX(Predictor):
    """hidden: hidden units (thesis: 5).  weight_decay: α of 0.5·α·‖W‖².
    max_iterations: L-BFGS iterations.  restarts: independent seeded initialisations, the best
    training loss kept.
    """

    kind = "NARX"
    weight_fields = ("hidden_weights", "hidden_bias", "output_weights", "output_bias")

    def __init__(self, order: int = 2, *, hidden: int = 5, weight_decay: float = 1e-4,
                 max_iterations: int = 1000, restarts: int = 1, **base: Any) -> None:
        super().__init__(order, **base)
        self.hidden = int(hidden)
        self.weight_decay = float(weight_decay)
        self.max_iterations = int(max_iterations)
        self.restarts = int(restarts)
        self.hidden_weights = np.empty((0, 0))  # (H, D)
        self.hidden_bias = np.empty(0)          # (H,)
        self.output_weights = np.empty((0, 0))  # (S, H)
        self.output_bias = np.empty(0)          # (S,)

    def _parameters(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "weight_decay": self.weight_decay,
                "max_iterations": self.max_iterations, "restarts": self.restarts}

    def _weights(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.weight_fields}

    def _set_weights(self, weights: dict[str, np.ndarray]) -> None:
        for k in self.weight_fields:
            setattr(self, k, weights[k])

    def loss_and_gradient(self, theta: np.ndarray, inputs: np.ndarray,
                          targets: np.ndarray) -> tuple[float, np.ndarray]:
        """Training loss 0.5·mean_rows ‖y − t‖² + 0.5·α·(‖W1‖² + ‖W2‖²) and its gradient.

        theta: flat parameters (``_unpack`` layout); inputs (N, D), targets (N, S), scaled.
        """
        w1, b1, w2, b2 = self._unpack(theta, inputs.shape[1], targets.shape[1])
        hidden = np.tanh(inputs @ w1.T + b1)
        error = (hidden @ w2.T + b2 - targets) / len(inputs)
        loss = (0.5 * len(inputs) * np.sum(error**2)
                + 0.5 * self.weight_decay * (np.sum(w1**2) + np.sum(w2**2)))
        back = (error @ w2) * (1 - hidden**2)
        gradient = np.concatenate([(back.T @ inputs + self.weight_decay * w1).ravel(),
                                   back.sum(axis=0),
                                   (error.T @ hidden + self.weight_decay * w2).ravel(),
                                   error.sum(axis=0)])
        return float(loss), gradient

    def initial_parameters(self, n_inputs: int, n_outputs: int,
                           rng: np.random.Generator) -> np.ndarray:
        """Seeded flat parameters: weights ~ N(0, 1/fan_in), biases 0."""
        return np.concatenate([
            rng.normal(0, 1 / np.sqrt(n_inputs), self.hidden * n_inputs), np.zeros(self.hidden),
            rng.normal(0, 1 / np.sqrt(self.hidden), n_outputs * self.hidden),
            np.zeros(n_outputs)])

    def _fit_scaled(self, inputs: np.ndarray, targets: np.ndarray, groups: np.ndarray) -> None:
        del groups
        rng = np.random.default_rng(self.seed)
        best = None
        for _ in range(max(self.restarts, 1)):
            result = minimize(self.loss_and_gradient,
                              self.initial_parameters(inputs.shape[1], targets.shape[1], rng),
                              args=(inputs, targets), jac=True, method="L-BFGS-B",
                              options={"maxiter": self.max_iterations})
            if best is None or result.fun < best.fun:
                best = result
        self._set_weights(dict(zip(self.weight_fields,
                                   self._unpack(best.x, inputs.shape[1], targets.shape[1]),
                                   strict=True)))
        self.fit_info.update({"training_loss": float(best.fun), "iterations": int(best.nit),
                              "converged": bool(best.success)})

    def _predict_scaled(self, inputs: np.ndarray) -> np.ndarray:
        return (np.tanh(inputs @ self.hidden_weights.T + self.hidden_bias)
                @ self.output_weights.T + self.output_bias)

    def _unpack(self, theta: np.ndarray, n_inputs: int, n_outputs: int):
        h = self.hidden
        sizes = np.cumsum([h * n_inputs, h, n_outputs * h])
        w1, b1, w2, b2 = np.split(theta, sizes)
        return w1.reshape(h, n_inputs), b1, w2.reshape(n_outputs, h), b2
