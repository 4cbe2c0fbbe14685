"""The sensor noise model: what is added to the exact readings before anyone sees them.

A ``SensorNoise`` is the datasheet (standard deviations and bounds); ``NoisyReadings`` is one
run of it, started at each ``Simulation.reset`` from the run's generator: the gyro bias is drawn
then and stays constant until the next reset, the white noise is drawn anew every frame.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sim.exceptions import SimulationParameterError


@dataclass(frozen=True)
class SensorNoise:
    """Noise on the readings (all 0 = exact).

    gyro: σ of white Gaussian noise, rad/s.   gyro_bias: half-width b of a bias U(−b, b) per axis,
    rad/s, drawn at each reset.   accel: σ of white Gaussian noise, m/s².
    foot_force: σ of additive white Gaussian noise, N.   foot_force_relative: σ of
    multiplicative Gaussian noise, a fraction of the reading (0.02 = 2 %).
    Foot readings stay >= 0.
    """

    gyro: float = 0.0
    accel: float = 0.0
    foot_force: float = 0.0
    gyro_bias: float = 0.0
    foot_force_relative: float = 0.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (np.isfinite(value) and value >= 0):
                raise SimulationParameterError(
                    f"SensorNoise.{name} is {value}, expected a finite number >= 0")

    def start(self, rng: np.random.Generator) -> NoisyReadings:
        """One run of this noise, drawing from ``rng`` (its bias first, if any)."""
        bias = rng.uniform(-self.gyro_bias, self.gyro_bias, 3) if self.gyro_bias else np.zeros(3)
        return NoisyReadings(self, rng, bias)


NO_NOISE = SensorNoise()

GAP_NOISE = SensorNoise(gyro=0.01, gyro_bias=0.02, foot_force_relative=0.02)
"""The noise of a ``sim-gap`` robot (issue 14): gyro σ 0.01 rad/s plus a bias U(±0.02) rad/s
per axis, foot forces σ 2 % of the reading."""


class NoisyReadings:
    """``SensorNoise`` applied frame by frame within one run.

    bias: (3,) rad/s, the gyro bias of this run."""

    def __init__(self, noise: SensorNoise, rng: np.random.Generator, bias: np.ndarray) -> None:
        self.noise = noise
        self.bias = bias
        self._rng = rng

    def apply(self, gyro: np.ndarray, accel: np.ndarray, forces: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(3,) rad/s gyro, (3,) m/s² accel and (8,) N foot forces with this noise (new arrays
        where noise was added, the inputs themselves where none is configured)."""
        noise, rng = self.noise, self._rng
        if noise.gyro:
            gyro = gyro + rng.normal(0.0, noise.gyro, 3)
        if noise.gyro_bias:
            gyro = gyro + self.bias
        if noise.accel:
            accel = accel + rng.normal(0.0, noise.accel, 3)
        if noise.foot_force:
            forces = np.maximum(forces + rng.normal(0.0, noise.foot_force, 8), 0.0)
        if noise.foot_force_relative:
            forces = np.maximum(forces * (1.0 + rng.normal(0.0, noise.foot_force_relative, 8)),
                                0.0)
        return gyro, accel, forces
