import numpy as np
import pytest

from retarget.exceptions import MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.presets import PRESETS, detect_markerset
from retarget.reader import read_motion

EXPECTED = {"vicon_pig_fullbody_walk.c3d": ("vicon_pig", 19),
            "opensim_walking2.c3d": ("opensim_gait", 13),
            "opensim_walking2_markers.trc": ("opensim_gait", 13),
            "cmu_07_01_walk_iclone.bvh": ("iclone_cc", 17),
            "cmu_07_02_walk_iclone.bvh": ("iclone_cc", 17),
            "cmu_06_09_sideways_iclone.bvh": ("iclone_cc", 17)}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_preset_detected_for_every_recording(mocap, name):
    traj = read_motion(mocap / name)
    markerset = detect_markerset(traj)
    resolved, _ = markerset.resolve(traj)
    assert (markerset.name, len(resolved)) == EXPECTED[name]


def test_cmu_naming_is_detected():
    names = ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg",
             "RightLeg", "RightFoot", "Spine", "Neck", "Head", "LeftArm", "LeftForeArm",
             "LeftHand")
    traj = MarkerTrajectory(names, np.zeros((2, len(names), 3)), 120.0,
                            np.ones((2, len(names)), bool))
    markerset = detect_markerset(traj)
    assert markerset.name == "cmu_bvh"
    resolved, issues = markerset.resolve(traj)
    assert "left_wrist" in [t.name for t, _ in resolved]
    assert any(i.startswith("target right_toe: left out") for i in issues)


def test_joint_named_skeleton_is_detected():
    names = ("Hips", "LeftHip", "LeftKnee", "LeftAnkle", "LeftFoot", "RightHip", "RightKnee",
             "RightAnkle", "RightToe", "Spine", "Neck", "Head", "LeftShoulder", "LeftElbow")
    traj = MarkerTrajectory(names, np.zeros((2, len(names), 3)), 120.0,
                            np.ones((2, len(names)), bool))
    markerset = detect_markerset(traj)
    assert markerset.name == "joint_named"
    mapping = markerset.mapping(traj)
    assert mapping["left_toe"] == ["LeftFoot"] and mapping["right_toe"] == ["RightToe"]
    assert mapping["pelvis"] == ["LeftHip", "RightHip"] and mapping["torso"] == ["Neck"]


def test_trunk_only_match_is_no_match():
    # Hips, Spine, Neck, Head match the segment-named preset's trunk but no leg: not a match.
    names = ("Hips", "Spine", "Neck", "Head", "LeftHipJoint", "LeftKneeJoint")
    traj = MarkerTrajectory(names, np.zeros((2, len(names), 3)), 120.0,
                            np.ones((2, len(names)), bool), source="trunk.bvh")
    with pytest.raises(MissingMarkersError, match=r"trunk\.bvh: no marker-set preset matches"
                       r".*presets are vicon_pig, opensim_gait, cmu_bvh"):
        detect_markerset(traj)


def test_no_preset_matches_raises():
    traj = MarkerTrajectory(("foo", "bar"), np.zeros((2, 2, 3)), 1.0, np.ones((2, 2), bool),
                            source="odd.c3d")
    with pytest.raises(MissingMarkersError,
                       match=r"odd\.c3d: no marker-set preset matches.*presets are vicon_pig"):
        detect_markerset(traj)


def test_every_preset_has_a_pelvis():
    assert all("pelvis" in [t.name for t in build().targets] for build in PRESETS.values())
