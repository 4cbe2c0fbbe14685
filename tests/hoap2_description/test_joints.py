from math import radians

import pytest

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.joints import (
    JOINT_NAMES,
    JOINTS,
    LEG_JOINTS,
    NATIVE_IDS,
    WALKING_JOINTS,
    index_of,
)

NATIVE_ORDER = ([f"RLEG{i}" for i in range(1, 7)] + [f"LLEG{i}" for i in range(1, 7)]
                + [f"RARM{i}" for i in range(1, 5)] + [f"LARM{i}" for i in range(1, 5)]
                + ["TORSO", "HEAD1", "HEAD2", "RHAND", "LHAND"])


def test_25_joints_in_the_native_order():
    assert len(JOINT_NAMES) == len(set(JOINT_NAMES)) == 25
    assert [NATIVE_IDS[n] for n in JOINT_NAMES] == NATIVE_ORDER
    assert len(set(NATIVE_IDS.values())) == 25
    assert JOINT_NAMES[:6] == ("right_hip_yaw", "right_hip_roll", "right_hip_pitch",
                               "right_knee", "right_ankle_pitch", "right_ankle_roll")
    assert NATIVE_IDS["left_knee"] == "LLEG4" and NATIVE_IDS["left_elbow"] == "LARM4"


def test_walking_joints_are_all_but_waist_head_and_hands():
    assert len(WALKING_JOINTS) == 20
    assert set(JOINT_NAMES) - set(WALKING_JOINTS) == {
        "waist_pitch", "head_yaw", "head_pitch", "right_gripper", "left_gripper"}
    assert list(WALKING_JOINTS) == [n for n in JOINT_NAMES if n in WALKING_JOINTS]
    assert len(LEG_JOINTS) == 12 and set(LEG_JOINTS) <= set(WALKING_JOINTS)


def test_index_of_maps_names_and_names_the_unknown():
    assert index_of(["left_knee", "right_hip_yaw"]) == [9, 0]
    with pytest.raises(KeyError, match="nose"):
        index_of(["left_knee", "nose"])


def _mirrored(name):
    return name.replace("left_", "@").replace("right_", "left_").replace("@", "right_")


@pytest.mark.parametrize("name", [n for n in JOINT_NAMES if n.startswith("left_")])
def test_limits_mirror_between_left_and_right(name):
    left, right = JOINTS[JOINT_NAMES.index(name)], JOINTS[JOINT_NAMES.index(_mirrored(name))]
    if any(axis in name for axis in ("_yaw", "_roll")):  # sign flips across the sagittal plane
        assert (right.lower, right.upper) == pytest.approx((-left.upper, -left.lower))
    else:
        assert (right.lower, right.upper) == pytest.approx((left.lower, left.upper))
    assert (right.velocity, right.effort) == (left.velocity, left.effort)


def test_limit_arrays_follow_the_canonical_order():
    assert LOWER_LIMITS.tolist() == [j.lower for j in JOINTS]
    assert UPPER_LIMITS.tolist() == [j.upper for j in JOINTS]
    assert VELOCITY_LIMITS.tolist() == [5.0] * 25
    knee = JOINTS[JOINT_NAMES.index("left_knee")]
    assert (knee.lower, knee.upper) == pytest.approx((radians(-1), radians(130)))
    assert all(j.lower < j.upper for j in JOINTS)
