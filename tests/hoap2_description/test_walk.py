"""The walk analysis and the fall rule on logs whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description.exceptions import InvalidLogError
from hoap2_description.walk import FALL_HEIGHT, FALL_TILT, analyse_walk, first_fall, trunk_down


def test_counts_steps_and_measures_distance_and_drift(synthetic_walk):
    forces, base = synthetic_walk.walk(6, yaw_end=np.radians(4))
    gyro = np.tile([0.3, -0.4, 0.0], (len(forces), 1))
    report = analyse_walk(synthetic_walk.log(forces, base, gyro))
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


def test_a_trunk_on_the_floor_is_a_fall(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    base[150:, 2] = 0.05
    report = analyse_walk(synthetic_walk.log(forces, base))
    assert report.fell
    assert report.fall_time == pytest.approx(1.5)


def test_unknown_base_pose_gives_nan_distance_but_counts_steps(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    report = analyse_walk(synthetic_walk.log(forces, np.full_like(base, np.nan)))
    assert np.isnan(report.distance) and np.isnan(report.speed)
    assert report.steps == 2 and not report.fell


def test_a_one_frame_log_is_refused(synthetic_walk):
    forces, base = synthetic_walk.walk(1)
    with pytest.raises(InvalidLogError, match="1 frames"):
        analyse_walk(synthetic_walk.log(forces[:1], base[:1]))


def test_a_bounce_at_touch_down_is_not_a_step(synthetic_walk):
    forces, base = synthetic_walk.walk(4)
    landing = 100 + 50  # the left sole lands at the end of the first single support
    forces[landing + 2:landing + 4, :4] = 0.0  # 20 ms in the air again
    assert analyse_walk(synthetic_walk.log(forces, base)).steps == 4


def test_trunk_down_below_the_fall_height_or_tilted_past_the_fall_tilt():
    upright = np.array([0.0, 0.0, 0.22, 0.0, 0.0, 0.0, 1.0])
    assert not trunk_down(upright)
    assert trunk_down(np.r_[upright[:2], FALL_HEIGHT - 1e-3, upright[3:]])
    for tilt, down in ((FALL_TILT - 0.01, False), (FALL_TILT + 0.01, True)):
        pose = np.r_[upright[:3], Rotation.from_euler("y", tilt).as_quat()]
        assert trunk_down(pose) == down


def test_first_fall_skips_frames_whose_trunk_pose_is_unknown(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    base[150:, 2] = 0.05
    base[150:160, 3:] = np.nan  # height known, orientation not: not evidence of a fall
    assert first_fall(synthetic_walk.log(forces, base)) == 160
    assert first_fall(synthetic_walk.log(forces, np.full_like(base, np.nan))) is None
