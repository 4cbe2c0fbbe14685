"""retarget.calibration: foot targets follow the subject's own flat-foot geometry, the waist
target its pelvis's tilt."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.calibration import calibrate_feet, calibrate_waist
from retarget.conventions import yaw
from retarget.markers import MarkerTrajectory
from retarget.presets import preset
from retarget.reader import read_motion
from retarget.scaling import RobotTargets
from retarget.stance import detect_stance


@pytest.mark.parametrize("name, markerset", [("vicon_pig_fullbody_walk.c3d", "vicon_pig"),
                                              ("cmu_07_01_walk_iclone.bvh", "iclone_cc")])
def test_a_flat_robot_foot_sees_the_stance_elevations(mocap, name, markerset):
    traj = read_motion(mocap / name)
    calibrated, report = calibrate_feet(traj, preset(markerset))
    assert {"left_toe", "right_toe"} <= set(report)
    targets = RobotTargets.from_markers(traj, calibrated)
    for target, fit in report.items():
        k = targets.names.index(target)
        p = targets.names.index(targets.parents[k])
        assert fit["offset_after"][:2] == fit["offset_before"][:2]  # only the height moves
        rest = targets.rest_positions[k] - targets.rest_positions[p]  # flat foot, zero pose
        elevation = np.degrees(np.arctan2(-rest[2], np.linalg.norm(rest[:2])))
        assert elevation == pytest.approx(fit["elevation_deg"], abs=0.5)


def test_calibration_lowers_the_stance_foot_error(mocap):
    traj = read_motion(mocap / "vicon_pig_fullbody_walk.c3d")
    before = RobotTargets.from_markers(traj, preset("vicon_pig"))
    after = RobotTargets.from_markers(traj, calibrate_feet(traj, preset("vicon_pig"))[0])

    def toe_height_spread(targets: RobotTargets) -> float:
        """How far the toe target sits from its flat-foot rest height in stance, m."""
        k = targets.names.index("left_toe")
        chain = [targets.names.index(n) for n in ("left_ankle", "left_toe", "left_heel")]
        stance = detect_stance(targets.positions[:, chain], targets.valid[:, chain],
                               targets.rate)
        return float(np.median(np.abs(targets.positions[stance, k, 2]
                                      - targets.rest_positions[k, 2])))

    assert toe_height_spread(after) < 0.5 * toe_height_spread(before)


def test_waist_point_takes_the_pelvis_tilt_in_the_pelvis_frame(mocap):
    traj = read_motion(mocap / "cmu_07_01_walk_iclone.bvh")
    markerset, report = calibrate_waist(traj, preset("iclone_cc"))
    waist = next(t for t in markerset.targets if t.name == "waist")
    tilt = np.radians(report["pelvis_tilt_deg"])
    assert 5.0 < report["pelvis_tilt_deg"] < 25.0  # the lumbar joint sits ahead of the hips
    assert np.isclose(np.arctan2(waist.offset[0], waist.offset[2]), tilt)
    turned = MarkerTrajectory(traj.names, traj.positions @ yaw(1.0).T, traj.rate, traj.valid)
    _, report_turned = calibrate_waist(turned, preset("iclone_cc"))
    assert report_turned["pelvis_tilt_deg"] == pytest.approx(report["pelvis_tilt_deg"], abs=1e-6)
    assert calibrate_waist(traj, preset("vicon_pig")) == (preset("vicon_pig"), {})
