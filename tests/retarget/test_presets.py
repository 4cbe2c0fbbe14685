import numpy as np
import pytest

from retarget.exceptions import MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.pipeline import retarget_motion
from retarget.presets import PRESETS, detect_markerset
from retarget.reader import read_motion

EXPECTED = {"vicon_pig_fullbody_walk.c3d": ("vicon_pig", 19),
            "opensim_walking2.c3d": ("opensim_gait", 13),
            "opensim_walking2_markers.trc": ("opensim_gait", 13),
            "cmu_07_01_walk_iclone.bvh": ("iclone_cc", 18),
            "cmu_07_02_walk_iclone.bvh": ("iclone_cc", 18),
            "cmu_06_09_sideways_iclone.bvh": ("iclone_cc", 18)}
# Lower-body RMS (mm) and largest stance-foot sliding (mm/s) of the CMU clips with the torso
# target on the robot's chest (imu), before the skeleton presets matched their neck and lumbar
# joints to the robot's neck base and waist.
BEFORE_WAIST_MATCH = {"cmu_07_01_walk_iclone.bvh": (24.9, 1.4),
                      "cmu_07_02_walk_iclone.bvh": (24.2, 1.4),
                      "cmu_06_09_sideways_iclone.bvh": (24.1, 4.2)}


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
    assert mapping["pelvis"] == ["LeftHip", "RightHip"] and mapping["waist"] == ["Spine"]


def test_trunk_only_match_is_no_match():
    # Hips, Spine, Neck, Head match the segment-named preset's trunk but no leg: not a match.
    names = ("Hips", "Spine", "Neck", "Head", "LeftHipJoint", "LeftKneeJoint")
    traj = MarkerTrajectory(names, np.zeros((2, len(names), 3)), 120.0,
                            np.ones((2, len(names)), bool), source="trunk.bvh")
    with pytest.raises(MissingMarkersError, match=r"trunk\.bvh: no marker-set preset matches"
                       r".*presets are vicon_pig, opensim_gait, cmu_bvh"):
        detect_markerset(traj)


@pytest.mark.parametrize("name", sorted(BEFORE_WAIST_MATCH))
def test_waist_follows_the_trunk_instead_of_its_limit(mocap, name):
    report = retarget_motion(mocap / name).report
    rms_before, sliding_before = BEFORE_WAIST_MATCH[name]
    assert report.joint_limit_contacts.get("waist_pitch", 0.0) <= 0.1  # it was 99-100 %
    assert report.lower_body_rms_mm <= rms_before
    assert report.max_sliding_mm_s <= sliding_before
    chest = retarget_motion(mocap / name, torso_landmark="chest").report
    assert chest.joint_limit_contacts["waist_pitch"] > 0.9  # the planner's mapping: on its limit


def test_no_preset_matches_raises():
    traj = MarkerTrajectory(("foo", "bar"), np.zeros((2, 2, 3)), 1.0, np.ones((2, 2), bool),
                            source="odd.c3d")
    with pytest.raises(MissingMarkersError,
                       match=r"odd\.c3d: no marker-set preset matches.*presets are vicon_pig"):
        detect_markerset(traj)


def test_every_preset_has_a_pelvis():
    assert all("pelvis" in [t.name for t in build().targets] for build in PRESETS.values())
