import numpy as np
import pytest

from retarget.presets import detect_markerset
from retarget.reader import read_motion
from retarget.scaling import RobotTargets

from .conftest import RECORDINGS


@pytest.fixture(scope="module", params=RECORDINGS)
def targets(request, mocap):
    traj = read_motion(mocap / request.param)
    return RobotTargets.from_markers(traj, detect_markerset(traj))


def test_segments_take_the_robots_lengths(targets):
    for k, parent in enumerate(targets.parents):
        if not parent:
            continue
        p = targets.names.index(parent)
        both = targets.valid[:, k] & targets.valid[:, p]
        lengths = np.linalg.norm(targets.positions[both, k] - targets.positions[both, p], axis=1)
        robot = np.linalg.norm(targets.rest_positions[k] - targets.rest_positions[p])
        assert np.allclose(lengths, robot)


def test_robot_scale_pose_is_plausible(targets):
    pelvis = targets.positions[:, targets.names.index("pelvis")]
    assert 0.2 < np.nanmedian(pelvis[:, 2]) < 0.27  # robot trunk rests at 0.2405 m
    feet = [k for k, s in enumerate(targets.segments) if s in ("shank", "foot")]
    rows = targets.valid[:, feet].any(axis=1)
    lowest = np.nanmin(targets.positions[rows][:, feet, 2] - targets.rest_positions[feet, 2],
                       axis=1)
    assert np.percentile(lowest, 5) == pytest.approx(0.0, abs=1e-9)  # stance on the floor
    scales = targets.segment_scales()
    assert 3.0 < scales["thigh"] < 5.5 and 3.0 < scales["shank"] < 5.5  # human ~ 4x robot


def test_human_scale_turns_robot_lengths_back_into_human_ones(targets):
    for k, parent in enumerate(targets.parents):
        if parent:
            robot = np.linalg.norm(targets.rest_positions[k] -
                                   targets.rest_positions[targets.names.index(parent)])
            human = targets.metadata["human_lengths"][targets.names[k]]
            assert robot * targets.human_scale[k] == pytest.approx(human)


def test_robot_targets_round_trip(targets, tmp_path):
    back = RobotTargets.load(targets.save(tmp_path / "targets.npz"))
    assert back.names == targets.names and back.frames == targets.frames
    assert np.allclose(back.positions, targets.positions, equal_nan=True)
    assert back.metadata["markerset"] == targets.metadata["markerset"]


def test_walk_direction_is_plus_x_at_robot_scale(mocap):
    traj = read_motion(mocap / "vicon_pig_fullbody_walk.c3d")
    targets = RobotTargets.from_markers(traj, detect_markerset(traj))
    pelvis = targets.positions[:, 0]
    assert pelvis[-1, 0] - pelvis[0, 0] == pytest.approx(3.6 * targets.metadata["leg_ratio"],
                                                         rel=0.05)


def test_inconsistent_targets_raise(targets):
    from retarget.exceptions import InvalidMarkerTrajectoryError

    with pytest.raises(InvalidMarkerTrajectoryError, match="weights has shape"):
        RobotTargets(targets.names, targets.frames, targets.offsets, targets.weights[:-1],
                     targets.positions, targets.valid, targets.human_scale, targets.parents,
                     targets.segments, targets.rest_positions, targets.rate)
