import numpy as np
import pytest

from eigenpose.exceptions import JointMismatchError
from eigenpose.stickfigure import bones, full_pose
from hoap2_description.joints import JOINT_NAMES, index_of
from hoap2_description.poses import home_pose


def test_full_pose_fills_other_joints_with_home():
    q = full_pose([[0.1, 0.2]], ("left_knee", "right_knee"))
    expected = home_pose()
    expected[index_of(["left_knee", "right_knee"])] = [0.1, 0.2]
    np.testing.assert_array_equal(q[0], expected)
    with pytest.raises(JointMismatchError):
        full_pose([[0.1]], ("nose",))


def test_bones_follow_forward_kinematics():
    straight = bones(np.zeros(len(JOINT_NAMES)))
    assert straight.shape[1:] == (2, 3) and np.all(np.isfinite(straight))
    lowest = straight[:, :, 2].min()
    assert -0.30 < lowest < -0.15  # feet about a leg length below the hips (m)
    bent = np.zeros(len(JOINT_NAMES))
    bent[index_of(["left_knee", "right_knee"])] = 1.0
    # Bending the knees raises the feet: the lowest point moves up.
    assert bones(bent)[:, :, 2].min() > lowest + 0.01
    with pytest.raises(JointMismatchError):
        bones(np.zeros(20))
