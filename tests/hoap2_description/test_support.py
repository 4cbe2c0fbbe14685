"""hoap2_description.support: contact runs, the support path and the inverted-pendulum CoM path."""

from __future__ import annotations

import numpy as np
import pytest

from hoap2_description.support import GRAVITY, com_path, drop_short_runs, runs, support_path

RATE = 100.0


def test_runs_and_short_runs():
    mask = np.array([1, 1, 0, 1, 0, 0, 0, 1], dtype=bool)
    assert runs(mask) == [(0, 2, True), (2, 3, False), (3, 4, True), (4, 7, False), (7, 8, True)]
    np.testing.assert_array_equal(drop_short_runs(mask, value=False, min_run=2),
                                  [1, 1, 1, 1, 0, 0, 0, 1])
    # a short stance blip is dropped, a short gap at the clip's end is not a swing to fill
    np.testing.assert_array_equal(drop_short_runs(np.array([0, 1, 0, 0, 0], dtype=bool),
                                                  value=True, min_run=2), [0, 0, 0, 0, 0])
    np.testing.assert_array_equal(drop_short_runs(np.array([1, 1, 1, 0], dtype=bool),
                                                  value=False, min_run=2), [1, 1, 1, 0])


def test_support_path_follows_the_stance_soles_and_com_path_shrinks_the_sway():
    frames = 200
    soles = np.zeros((frames, 2, 3))
    soles[:, 0, 1], soles[:, 1, 1] = 0.04, -0.04
    stance = np.ones((frames, 2), bool)
    stance[50:100, 1] = False  # left alone: support over the left sole
    stance[120:130] = False    # neither: interpolated
    raw = support_path(soles, stance, RATE, smoothing=1e-9)
    np.testing.assert_allclose(raw[60:90, 1], 0.04)
    np.testing.assert_allclose(raw[:40, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(raw[120:130], 0.0, atol=1e-12)
    smooth = support_path(soles, stance, RATE, smoothing=0.1)
    assert 0.0 < smooth[45, 1] < 0.02  # moves toward the stance foot before the other lifts
    np.testing.assert_allclose(com_path(np.full((50, 2), 0.3), RATE, 0.25), 0.3)
    t = np.arange(2000) / RATE
    omega = 2 * np.pi
    zmp = np.column_stack([0.04 * np.sin(omega * t), np.zeros_like(t)])
    com = com_path(zmp, RATE, 0.25)
    expected = 0.04 / (1 + omega**2 * 0.25 / 9.81)  # c − (h/g) c̈ = zmp for a sinusoid
    assert np.max(np.abs(com[500:1500, 0])) == pytest.approx(expected, rel=0.01)


def test_com_path_satisfies_the_pendulum_equation_by_finite_differences():
    rng = np.random.default_rng(0)
    zmp = np.cumsum(rng.normal(0.0, 0.002, (300, 2)), axis=0)
    height = 0.25
    com = com_path(zmp, RATE, height)
    acceleration = (com[2:] - 2 * com[1:-1] + com[:-2]) * RATE**2
    np.testing.assert_allclose(com[1:-1] - height / GRAVITY * acceleration, zmp[1:-1],
                               atol=1e-12)
    np.testing.assert_allclose(com[[0, -1]], zmp[[0, -1]], atol=1e-15)  # c̈ = 0 at the ends


def test_support_path_without_any_stance_is_the_soles_midpoint():
    soles = np.zeros((20, 2, 3))
    soles[:, 0, :2], soles[:, 1, :2] = [0.01, 0.04], [0.03, -0.04]
    path = support_path(soles, np.zeros((20, 2), bool), RATE, smoothing=0.05)
    np.testing.assert_allclose(path, np.tile([0.02, 0.0], (20, 1)), atol=1e-12)
