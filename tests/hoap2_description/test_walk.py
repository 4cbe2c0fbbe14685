"""The walk analysis and the fall rule on logs whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description import JOINT_NAMES
from hoap2_description.exceptions import InvalidLogError
from hoap2_description.sensors import SensorLog
from hoap2_description.walk import FALL_HEIGHT, FALL_TILT, analyse_walk, first_fall, trunk_down

PERIOD = 0.01


def _log(foot_forces: np.ndarray, base_pose: np.ndarray, gyro: np.ndarray | None = None):
    n = len(foot_forces)
    joints = np.zeros((n, len(JOINT_NAMES)))
    return SensorLog(JOINT_NAMES, np.arange(n) * PERIOD, joints, joints,
                     np.zeros((n, 3)) if gyro is None else gyro, np.zeros((n, 3)),
                     foot_forces, base_pose, {"command_period": PERIOD})


def _walk(n_steps: int, yaw_end: float = 0.0):
    """Both feet 35 N for 1 s, then ``n_steps`` alternate 0.5 s single supports (70 N on one
    sole), then both again; the trunk moves 0.1 m forward per step and turns to ``yaw_end``."""
    phases = [np.tile([35.0, 35.0], (100, 1))]
    for step in range(n_steps):
        single = np.zeros((50, 2))
        single[:, 1 - step % 2] = 70.0  # the left foot swings first: right support
        phases += [single, np.tile([35.0, 35.0], (20, 1))]
    phases.append(np.tile([35.0, 35.0], (100, 1)))
    totals = np.vstack(phases)
    forces = np.repeat(totals / 4, 4, axis=1)  # four equal corner sensors per sole
    n = len(totals)
    progress = np.linspace(0.0, 1.0, n)
    base = np.zeros((n, 7))
    base[:, 0] = 0.1 * n_steps * progress
    base[:, 2] = 0.22
    base[:, 3:] = Rotation.from_euler("z", (yaw_end * progress)[:, None]).as_quat()
    return forces, base


def test_counts_steps_and_measures_distance_and_drift():
    forces, base = _walk(6, yaw_end=np.radians(4))
    gyro = np.tile([0.3, -0.4, 0.0], (len(forces), 1))
    report = analyse_walk(_log(forces, base, gyro))
    assert (report.steps, report.left_steps, report.right_steps) == (6, 3, 3)
    assert not report.fell
    assert report.distance == pytest.approx(0.6)
    assert report.yaw_drift_deg == pytest.approx(4.0)
    assert report.max_yaw_deg == pytest.approx(4.0)
    # First lift-off at 1.0 s; the last touch-down ends the sixth single support at 5.0 s.
    assert report.walking_time == pytest.approx(4.0)
    assert report.speed == pytest.approx(0.6 / 4.0)
    np.testing.assert_allclose(report.gyro_rms, [0.3, 0.4, 0.0])
    assert report.single_support_fraction == pytest.approx(300 / len(forces))
    assert report.peak_foot_force == (70.0, 70.0)


def test_a_trunk_on_the_floor_is_a_fall():
    forces, base = _walk(2)
    base[150:, 2] = 0.05
    report = analyse_walk(_log(forces, base))
    assert report.fell
    assert report.fall_time == pytest.approx(1.5)


def test_unknown_base_pose_gives_nan_distance_but_counts_steps():
    forces, base = _walk(2)
    report = analyse_walk(_log(forces, np.full_like(base, np.nan)))
    assert np.isnan(report.distance) and np.isnan(report.speed)
    assert report.steps == 2 and not report.fell


def test_a_one_frame_log_is_refused():
    forces, base = _walk(1)
    with pytest.raises(InvalidLogError, match="1 frames"):
        analyse_walk(_log(forces[:1], base[:1]))


def test_a_bounce_at_touch_down_is_not_a_step():
    forces, base = _walk(4)
    landing = 100 + 50  # the left sole lands at the end of the first single support
    forces[landing + 2:landing + 4, :4] = 0.0  # 20 ms in the air again
    assert analyse_walk(_log(forces, base)).steps == 4


def test_trunk_down_below_the_fall_height_or_tilted_past_the_fall_tilt():
    upright = np.array([0.0, 0.0, 0.22, 0.0, 0.0, 0.0, 1.0])
    assert not trunk_down(upright)
    assert trunk_down(np.r_[upright[:2], FALL_HEIGHT - 1e-3, upright[3:]])
    for tilt, down in ((FALL_TILT - 0.01, False), (FALL_TILT + 0.01, True)):
        pose = np.r_[upright[:3], Rotation.from_euler("y", tilt).as_quat()]
        assert trunk_down(pose) == down


def test_first_fall_skips_frames_whose_trunk_pose_is_unknown():
    forces, base = _walk(2)
    base[150:, 2] = 0.05
    base[150:160, 3:] = np.nan  # height known, orientation not: not evidence of a fall
    assert first_fall(_log(forces, base)) == 160
    assert first_fall(_log(forces, np.full_like(base, np.nan))) is None
