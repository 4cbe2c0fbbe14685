"""NARX predictor (thesis §6.3, eq 6.11): a one-hidden-layer feed-forward network
ω_{t+1} = f(ω_t, a_t, ω_{t−1}, a_{t−1}) (thesis: 12-5-3, tanh hidden units, linear outputs).

Trained series-parallel (open loop: the recorded states are the inputs) by L-BFGS
(``scipy.optimize.minimize``) on the mean squared error plus weight decay, with the analytic
gradient of ``loss_and_gradient``. Evaluated closed-loop with ``Predictor.rollout``, which feeds
its own predictions back. The thesis found it less accurate than the RBF network but more
robust out of range (§7.6): tanh units saturate instead of vanishing.

With ``parallel_horizon`` > 0 (beyond the thesis) the series-parallel fit is then refined
parallel (closed loop): on windows of that many steps, each started from recorded states, the
network's own predictions are fed back and the error of the predicted states is minimised, by
L-BFGS with the gradient through time of ``closed_loop_loss_and_gradient``. The planner uses
the network closed loop over a whole cycle, where a series-parallel fit can drift far off.
"""

from __future__ import annotations

from dataclasses import dataclass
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
                 max_iterations: int = 1000, restarts: int = 1, parallel_horizon: int = 0,
                 parallel_iterations: int = 200, **base: Any) -> None:
        super().__init__(order, **base)
        self.hidden = int(hidden)
        self.weight_decay = float(weight_decay)
        self.max_iterations = int(max_iterations)
        self.restarts = int(restarts)
        self.parallel_horizon = int(parallel_horizon)
        self.parallel_iterations = int(parallel_iterations)
        self.hidden_weights = np.empty((0, 0))  # (H, D)
        self.hidden_bias = np.empty(0)          # (H,)
        self.output_weights = np.empty((0, 0))  # (S, H)
        self.output_bias = np.empty(0)          # (S,)

    def _parameters(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "weight_decay": self.weight_decay,
                "max_iterations": self.max_iterations, "restarts": self.restarts,
                "parallel_horizon": self.parallel_horizon,
                "parallel_iterations": self.parallel_iterations}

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

    def closed_loop_loss_and_gradient(self, theta: np.ndarray, windows: ClosedLoopWindows
                                      ) -> tuple[float, np.ndarray]:
        """Parallel training loss, 0.5·mean over windows and steps of ‖(ŝ − s) / σ‖² plus the
        weight decay, and its gradient through time. ŝ: the states the network predicts from
        its own predictions, each window started from recorded states; σ: the states' std.
        theta: flat parameters (``_unpack`` layout)."""
        n, size = self.order, windows.state_dim
        mean, std = self.scaling["input_mean"], self.scaling["input_std"]
        step_scale = self.scaling["target_std"]
        fixed = windows.fixed  # (B, H, D − n·S) scaled action features
        n_windows, horizon = fixed.shape[:2]
        w1, b1, w2, b2 = self._unpack(theta, n * size + fixed.shape[2], size)
        states = [windows.initial[:, n - 1 - i] for i in range(n)]  # oldest first
        inputs, hiddens = [], []
        for k in range(horizon):
            recent = [states[-1 - i] for i in range(n)]  # s_t, s_{t−1}, …
            z = np.hstack([(s - mean[i * size:(i + 1) * size]) / std[i * size:(i + 1) * size]
                           for i, s in enumerate(recent)] + [fixed[:, k]])
            hidden = np.tanh(z @ w1.T + b1)
            states.append(recent[0] + (hidden @ w2.T + b2) * step_scale)
            inputs.append(z)
            hiddens.append(hidden)
        predicted = np.stack(states[n:], axis=1)  # (B, H, S)
        error = (predicted - windows.targets) / windows.state_std
        count = n_windows * horizon
        loss = (0.5 * np.sum(error**2) / count
                + 0.5 * self.weight_decay * (np.sum(w1**2) + np.sum(w2**2)))
        # adjoints of the predicted states, newest first; the recorded ones need none
        adjoint = [np.zeros((n_windows, size)) for _ in range(horizon + n)]
        grads = [self.weight_decay * w1, np.zeros_like(b1), self.weight_decay * w2,
                 np.zeros_like(b2)]
        for k in range(horizon - 1, -1, -1):
            after = n + k  # index of s_{t+1} in ``states``
            adjoint[after] += error[:, k] / windows.state_std / count
            through = adjoint[after] * step_scale  # ∂L/∂(network output)
            adjoint[after - 1] += adjoint[after]  # s_{t+1} = s_t + …
            grads[2] += through.T @ hiddens[k]
            grads[3] += through.sum(axis=0)
            back = (through @ w2) * (1 - hiddens[k] ** 2)
            grads[0] += back.T @ inputs[k]
            grads[1] += back.sum(axis=0)
            into = back @ w1
            for i in range(n):
                if after - 1 - i >= n:  # a predicted state
                    adjoint[after - 1 - i] += (into[:, i * size:(i + 1) * size]
                                               / std[i * size:(i + 1) * size])
        return float(loss), np.concatenate([g.ravel() for g in grads])

    def initial_parameters(self, n_inputs: int, n_outputs: int,
                           rng: np.random.Generator) -> np.ndarray:
        """Seeded flat parameters: weights ~ N(0, 1/fan_in), biases 0."""
        return np.concatenate([
            rng.normal(0, 1 / np.sqrt(n_inputs), self.hidden * n_inputs), np.zeros(self.hidden),
            rng.normal(0, 1 / np.sqrt(self.hidden), n_outputs * self.hidden),
            np.zeros(n_outputs)])

    def _fit_scaled(self, inputs: np.ndarray, targets: np.ndarray, groups: np.ndarray) -> None:
        rng = np.random.default_rng(self.seed)
        best = None
        for _ in range(max(self.restarts, 1)):
            result = minimize(self.loss_and_gradient,
                              self.initial_parameters(inputs.shape[1], targets.shape[1], rng),
                              args=(inputs, targets), jac=True, method="L-BFGS-B",
                              options={"maxiter": self.max_iterations})
            if best is None or result.fun < best.fun:
                best = result
        theta = best.x
        self.fit_info.update({"training_loss": float(best.fun), "iterations": int(best.nit),
                              "converged": bool(best.success)})
        windows = ClosedLoopWindows.of(self, inputs, targets, groups)
        if windows is not None:
            before = self.closed_loop_loss_and_gradient(theta, windows)[0]
            refined = minimize(self.closed_loop_loss_and_gradient, theta, args=(windows,),
                               jac=True, method="L-BFGS-B",
                               options={"maxiter": self.parallel_iterations})
            theta = refined.x
            self.fit_info.update({"closed_loop_loss_before": before,
                                  "closed_loop_loss": float(refined.fun),
                                  "closed_loop_windows": len(windows.fixed)})
        self._set_weights(dict(zip(self.weight_fields,
                                   self._unpack(theta, inputs.shape[1], targets.shape[1]),
                                   strict=True)))

    def _predict_scaled(self, inputs: np.ndarray) -> np.ndarray:
        return (np.tanh(inputs @ self.hidden_weights.T + self.hidden_bias)
                @ self.output_weights.T + self.output_bias)

    def _unpack(self, theta: np.ndarray, n_inputs: int, n_outputs: int):
        h = self.hidden
        sizes = np.cumsum([h * n_inputs, h, n_outputs * h])
        w1, b1, w2, b2 = np.split(theta, sizes)
        return w1.reshape(h, n_inputs), b1, w2.reshape(n_outputs, h), b2


@dataclass(frozen=True)
class ClosedLoopWindows:
    """Training windows of the parallel fit, B windows of H consecutive steps of one episode.

    initial: (B, order, S) the recorded states the window starts from, newest first.
    fixed: (B, H, D − order·S) the scaled action features of each step (the network's inputs
        that do not depend on its predictions).
    targets: (B, H, S) the recorded states s_{t+1} of each step.  state_std: (S,) their std.
    """

    initial: np.ndarray
    fixed: np.ndarray
    targets: np.ndarray
    state_std: np.ndarray

    @property
    def state_dim(self) -> int:
        return self.targets.shape[2]

    @classmethod
    def of(cls, model: NARX, inputs: np.ndarray, targets: np.ndarray, groups: np.ndarray
           ) -> ClosedLoopWindows | None:
        """Windows of ``model.parallel_horizon`` steps, every half horizon, from the scaled
        training rows (``Predictor._fit_scaled``'s arguments); None when the horizon is 0 or
        no episode is that long."""
        horizon, n = model.parallel_horizon, model.order
        if horizon <= 0:
            return None
        size = targets.shape[1]
        mean, std = model.scaling["input_mean"], model.scaling["input_std"]
        recorded = [inputs[:, i * size:(i + 1) * size] * std[i * size:(i + 1) * size]
                    + mean[i * size:(i + 1) * size] for i in range(n)]  # s_t, s_{t−1}, …
        following = recorded[0] + targets * model.scaling["target_std"]
        initial, fixed, future = [], [], []
        for group in np.unique(groups):
            rows = np.flatnonzero(groups == group)
            for start in range(0, len(rows) - horizon + 1, max(horizon // 2, 1)):
                window = rows[start:start + horizon]
                initial.append(np.stack([r[window[0]] for r in recorded]))
                fixed.append(inputs[window, n * size:])
                future.append(following[window])
        if not initial:
            return None
        state_std = np.concatenate(future).std(axis=0)
        state_std[state_std < 1e-12] = 1.0
        return cls(np.array(initial), np.array(fixed), np.array(future), state_std)
