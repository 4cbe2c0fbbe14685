"""retarget.stance: a foot is in stance while its targets are low and slow."""

from __future__ import annotations

import numpy as np

from retarget.stance import StanceThresholds, detect_stance

RATE = 100.0


def _gait(frames: int = 300) -> np.ndarray:
    """(T, 2, 3) heel and toe of a foot stepping 0.1 m every second: 0.6 s stance, 0.4 s swing
    (robot scale), the toe marker 15 mm above the heel marker."""
    t = np.arange(frames) / RATE
    phase = t % 1.0
    swing = phase >= 0.6
    s = np.where(swing, (phase - 0.6) / 0.4, 0.0)
    x = 0.1 * (np.floor(t) + np.where(swing, s - np.sin(2 * np.pi * s) / (2 * np.pi), 0.0))
    z = np.where(swing, 0.03 * np.sin(np.pi * s), 0.0)
    heel = np.column_stack([x, np.zeros(frames), z + 0.01])
    toe = heel + np.array([0.09, 0.0, 0.015])
    return np.stack([heel, toe], axis=1)


def test_stance_is_the_low_and_slow_part_of_each_step():
    points = _gait()
    stance = detect_stance(points, np.ones(points.shape[:2], bool), RATE)
    phase = (np.arange(len(points)) / RATE) % 1.0
    assert stance[(phase > 0.05) & (phase < 0.55)].all()
    assert not stance[(phase > 0.7) & (phase < 0.9)].any()


def test_short_blips_and_gaps_are_cleaned_and_missing_frames_are_not_stance():
    points = _gait()
    valid = np.ones(points.shape[:2], bool)
    points[20, :, 2] += 0.05  # one frame of marker noise inside a stance
    valid[250:300] = False
    stance = detect_stance(points, valid, RATE, StanceThresholds(min_duration=0.05))
    assert stance[15:25].all()
    assert not stance[250:].any()


def test_a_foot_without_targets_never_stands():
    assert not detect_stance(np.zeros((10, 0, 3)), np.zeros((10, 0), bool), RATE).any()
