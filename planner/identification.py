"""Identification: the ``PhysicsParameters`` under which the predictor's model best replays a
robot's logged runs.

Each log is cut into short windows (``IdentificationOptions.window`` commands) from its cycle
part; each window is replayed on the model from the state estimated at its start
(``PhysicsModel.estimate_state``: the robot's report alone) with the commands that were sent,
and compared with what the robot reported: the gyro (rad/s), the two soles' force totals
(scaled by ``force_scale`` N per rad/s) and the encoders (``encoder_scale`` rad per rad/s:
they are exact on the HOAP-2 and show the servos' stiffness and the delay most directly; with
the gyro and the forces alone the delay was not found). Short windows keep the replay from
drifting apart from the robot for reasons no parameter explains (a walk is unstable open
loop); the state estimate restarts each.

The whole body's centre-of-mass offset is measured first, not searched: standing still, the
robot's centre of pressure (from its foot forces) is over its centre of mass, so the offset is
the mean of ``PhysicsModel.centre_of_pressure_offset`` over the logs' opening stance
(``planner.physics_model.stance_rows``). On ``sim-gap:0`` the robot's is (1.5, −2.6) mm and this
gives (1.2, −2.6); replayed from the simulator's own state, the model with it errs on the pitch
rate by 0.29 of its RMS against 0.49 with none (docs/experiments/2026-12-17-predictor-pitch.md).

The continuous parameters (friction, servo stiffness and damping factors, mass factor) are
searched within ``BOUNDS`` for each command delay of ``delays`` (a small discrete search; the
fit of least cost wins) by batched sampling: a scrambled Sobol sample of parameter sets
(``scipy.stats.qmc``), then ``rounds`` − 1 more, each in a box around the best of the last.
Every round replays all windows under all its sets in one ``mujoco.rollout``. Sampling, not
``scipy.optimize.least_squares``: a walk replayed from an estimated state is sensitive enough
that finite-difference Jacobians were noise, and the trust region did not move (measured on
the test's perturbed robot: stiffness fitted 0.99 for a true 0.6), while the cost itself has its
least near the truth. The cost is bounded: at most ``max_windows`` windows and
``samples × rounds`` sets per delay.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.stats import qmc

from hoap2_description.sensors import SensorLog
from planner.exceptions import LearningError
from planner.physics_model import STANCE_LEAST_ROWS, PhysicsModel, PhysicsParameters, stance_rows

BOUNDS = (np.array([0.2, 0.3, 0.3, 0.7]), np.array([1.5, 1.5, 1.5, 1.3]))
"""Bounds of friction, stiffness, damping and mass factor: wider than what ``sim-gap`` draws
(friction 0.6–1.0, servo factors 0.6–1.0, masses 0.9–1.1), so that the fit is not told."""
FRICTION_REFIT = 0.1
"""How far the fitted friction may lie from the one the state estimate used before the windows
are estimated again under the fit (a pad sinks 0.0276 mm/N at friction 1.0, 0.0157 at 0.8)."""


@dataclass(frozen=True)
class IdentificationOptions:
    """window: commands per replayed window.  max_windows: windows used, spread evenly over
    the logs' cycle parts.  delays: the command delays searched, periods.
    samples: parameter sets per round (a scrambled Sobol sample, seeded by ``seed`` and
    the delay).  rounds: rounds per delay, each sampling a box around the best eighth of the
    last.  shrink: the box's least half-width, a share of the bounds.  force_scale: N of sole
    force, encoder_scale: rad of joint angle, each weighted as 1 rad/s of gyro."""

    window: int = 40
    max_windows: int = 12
    delays: tuple[int, ...] = (0, 1, 2)
    samples: int = 16
    rounds: int = 3
    shrink: float = 0.05
    force_scale: float = 20.0
    encoder_scale: float = 0.05
    seed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Identification:
    """parameters: the fit.  cost: its RMS weighted residual.  cost_by_delay: the same per
    delay searched.  nominal_cost: the nominal parameters' (delay 0).  evaluations: rollout
    batches run.  windows: windows replayed per evaluation.  seconds: wall time."""

    parameters: PhysicsParameters
    cost: float
    cost_by_delay: dict[int, float]
    nominal_cost: float
    evaluations: int
    windows: int
    seconds: float
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"parameters": self.parameters.to_dict(), "cost": self.cost,
                "cost_by_delay": {str(k): v for k, v in self.cost_by_delay.items()},
                "nominal_cost": self.nominal_cost, "evaluations": self.evaluations,
                "windows": self.windows, "seconds": self.seconds, "options": self.options}


def centre_of_mass_offset(model: PhysicsModel, logs: Sequence[SensorLog]) -> np.ndarray:
    """(2,) m, forward and left in the trunk's frame: the mean centre-of-pressure offset
    (``PhysicsModel.centre_of_pressure_offset``) over the opening stance of every log that has
    ``STANCE_LEAST_ROWS`` rows of it; (0, 0) when none has."""
    offsets = [model.centre_of_pressure_offset(log, int(row)) for log in logs
               if len(rows := stance_rows(log)) >= STANCE_LEAST_ROWS for row in rows]
    return np.mean(offsets, axis=0) if offsets else np.zeros(2)


def windows_of(logs: Sequence[SensorLog], options: IdentificationOptions
               ) -> list[tuple[SensorLog, int]]:
    """(log, start row) of the windows replayed: spread evenly over every log's rows from its
    ``cycle_start`` (metadata; 1 when absent) to its end, a window's length before it, at
    most ``max_windows`` in all."""
    starts = []
    for log in logs:
        first = max(int(log.metadata.get("cycle_start", 1)), 1)
        last = len(log) - options.window - 1
        starts += [(log, row) for row in range(first, last + 1, options.window)]
    if not starts:
        raise LearningError(f"no log has {options.window + 2} rows to identify from")
    keep = np.unique(np.linspace(0, len(starts) - 1, min(options.max_windows, len(starts)))
                     .round().astype(int))
    return [starts[k] for k in keep]


class Identifier:
    """Fits a ``PhysicsModel``'s parameters to logs (module docstring)."""

    def __init__(self, model: PhysicsModel, options: IdentificationOptions | None = None
                 ) -> None:
        self.model = model
        self.options = options or IdentificationOptions()
        self._starts: dict[tuple[int, int, int], tuple[SensorLog, np.ndarray, np.ndarray]] = {}

    def residuals(self, windows: list[tuple[SensorLog, int]],
                  candidates: list[PhysicsParameters]) -> np.ndarray:
        """(P, R) weighted model-minus-log residuals of every candidate over ``windows``."""
        model, options = self.model, self.options
        width = options.window
        states, controls, models, measured = [], [], [], []
        for candidate in candidates:
            mj_model = model.with_parameters(candidate)
            for log, start in windows:
                initial, ctrl = self._window_start(log, start, candidate.delay_periods)
                states.append(initial)
                controls.append(ctrl)
                models.append(mj_model)
        gyro, feet = model.rollout(np.array(states), np.array(controls), models)
        encoders = model.last_encoders
        for log, start in windows:
            rows = slice(start + 1, start + 1 + width)
            measured.append((log.gyro[rows] - model.gyro_bias(log), log.foot_force_totals[rows],
                             log.q[rows]))
        count = len(windows)
        out = []
        for p in range(len(candidates)):
            parts = []
            for w, (gyro_log, feet_log, q_log) in enumerate(measured):
                k = p * count + w
                totals = feet[k].reshape(width, 2, 4).sum(axis=2)
                parts += [(gyro[k] - gyro_log).ravel(),
                          ((totals - feet_log) / options.force_scale).ravel(),
                          ((encoders[k] - q_log) / options.encoder_scale).ravel()]
            out.append(np.concatenate(parts))
        return np.array(out)

    def _window_start(self, log: SensorLog, start: int, delay: int
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The window's initial state and (window, 25) ctrl under ``delay``, kept: they do not
        depend on the continuous parameters."""
        key = (id(log), start, delay)
        if key not in self._starts or self._starts[key][0] is not log:
            model = self.model
            state = model.estimate_state(log, start, delay)
            commands = log.q_cmd[start + 1:start + 1 + self.options.window]
            ctrl, _ = model.setpoint_ramp(model.delayed(state.pending, commands), state.act)
            self._starts[key] = (log, model.initial_state(state, model.nominal), ctrl)
        return self._starts[key][1], self._starts[key][2]

    def identify(self, logs: Sequence[SensorLog]) -> Identification:
        """The parameters of least cost over the delays searched; the model keeps them. The
        state estimate's pad depths depend on the friction (``physics_model.pad_depths``): when
        the fit's friction is ``FRICTION_REFIT`` or more off the one the estimate used, the
        windows are estimated again under the fit and searched once more."""
        started = time.perf_counter()
        used = self.model.parameters.friction
        result = self._search(logs, started)
        if abs(result.parameters.friction - used) >= FRICTION_REFIT:
            self._starts.clear()
            again = self._search(logs, started)
            result = dataclasses.replace(again, evaluations=result.evaluations
                                         + again.evaluations)
        return result

    def _search(self, logs: Sequence[SensorLog], started: float) -> Identification:
        """One search (module docstring) from the state estimated under the model's current
        parameters; the model keeps its fit."""
        options = self.options
        windows = windows_of(logs, options)
        nominal_cost = _rms(self.residuals(windows, [PhysicsParameters()]))[0]
        evaluations = 1
        fits: dict[int, tuple[float, PhysicsParameters]] = {}
        low, high = BOUNDS
        offset = centre_of_mass_offset(self.model, logs)
        for delay in options.delays:
            base = PhysicsParameters(delay_periods=delay, com_offset_x=float(offset[0]),
                                     com_offset_y=float(offset[1]))
            sampler = qmc.Sobol(len(low), seed=options.seed + delay)
            points = np.vstack([base.continuous, qmc.scale(sampler.random(options.samples),
                                                           low, high)])
            best_cost, best = np.inf, base.continuous
            for _ in range(options.rounds):
                costs = _rms(self.residuals(windows, [base.with_continuous(p) for p in points]))
                evaluations += len(points)
                keep = np.argsort(costs)[:max(2, len(points) // 8)]
                if costs[keep[0]] < best_cost:
                    best_cost, best = float(costs[keep[0]]), points[keep[0]]
                # the next round samples around the best few, in a box a third as wide
                span = np.ptp(points[keep], axis=0) / 2 + (high - low) * options.shrink
                low_box = np.maximum(best - span, low)
                high_box = np.minimum(best + span, high)
                points = qmc.scale(sampler.random(options.samples), low_box, high_box)
            fits[delay] = (best_cost, base.with_continuous(best))
        delay = min(fits, key=lambda d: fits[d][0])
        cost, parameters = fits[delay]
        self.model.set_parameters(parameters)
        return Identification(parameters, cost, {d: c for d, (c, _) in fits.items()},
                              nominal_cost, evaluations, len(windows),
                              time.perf_counter() - started, options.to_dict())


def _rms(residuals: np.ndarray) -> np.ndarray:
    """(P,) RMS of each row of (P, R) residuals."""
    return np.sqrt(np.mean(residuals**2, axis=1))
