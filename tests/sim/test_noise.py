import numpy as np
import pytest

from sim.exceptions import SimulationParameterError
from sim.noise import GAP_NOISE, NO_NOISE, SensorNoise


def test_no_noise_returns_the_readings_themselves():
    readings = NO_NOISE.start(np.random.default_rng(0))
    gyro, accel, forces = np.ones(3), np.ones(3), np.ones(8)
    out = readings.apply(gyro, accel, forces)
    assert all(a is b for a, b in zip(out, (gyro, accel, forces), strict=True))


def test_gap_noise_has_its_bias_white_noise_and_relative_foot_noise():
    readings = GAP_NOISE.start(np.random.default_rng(4))
    assert np.all(np.abs(readings.bias) <= 0.02) and np.any(readings.bias != 0)
    samples = [readings.apply(np.zeros(3), np.zeros(3), np.full(8, 10.0)) for _ in range(20000)]
    gyro = np.array([s[0] for s in samples])
    forces = np.array([s[2] for s in samples])
    np.testing.assert_allclose(gyro.mean(axis=0), readings.bias, atol=0.0005)
    np.testing.assert_allclose(gyro.std(axis=0), 0.01, rtol=0.03)
    np.testing.assert_allclose(forces.std(axis=0) / 10.0, 0.02, rtol=0.03)
    assert np.array_equal(np.array([s[1] for s in samples]), np.zeros((20000, 3)))


def test_the_bias_is_drawn_anew_at_each_start():
    rng = np.random.default_rng(1)
    assert not np.array_equal(GAP_NOISE.start(rng).bias, GAP_NOISE.start(rng).bias)


def test_negative_noise_is_refused():
    with pytest.raises(SimulationParameterError, match="gyro_bias"):
        SensorNoise(gyro_bias=-0.1)
