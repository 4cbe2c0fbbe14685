import numpy as np
import pinocchio
import pytest

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, to_pinocchio_q
from hoap2_description.exceptions import InvalidConfigurationError
from hoap2_description.geometry import SOLE_SIZE
from hoap2_description.joints import JOINT_NAMES, index_of
from hoap2_description.models import load_pinocchio_model
from hoap2_description.poses import base_pose_on_floor, home_pose


@pytest.fixture(scope="module")
def model():
    return load_pinocchio_model()


def _world(model, q, base):
    data = model.createData()
    q_pin = to_pinocchio_q(model, q, base)
    pinocchio.framesForwardKinematics(model, data, q_pin)
    frames = {name: data.oMf[model.getFrameId(name)] for name in
              ("left_foot", "right_foot", "left_hand", "right_hand", "left_shoulder_pitch",
               "right_shoulder_pitch")}
    return frames, pinocchio.centerOfMass(model, data, q_pin)


def test_home_pose_is_a_bent_knee_stance_within_limits():
    q = home_pose()
    assert q.shape == (len(JOINT_NAMES),)
    assert np.all((LOWER_LIMITS <= q) & (q <= UPPER_LIMITS))
    knees = q[index_of(["left_knee", "right_knee"])]
    assert np.all(knees > 0.3)


def test_home_pose_stands_flat_on_the_floor_with_the_com_over_the_feet(model):
    q = home_pose()
    frames, com = _world(model, q, base_pose_on_floor(q))
    for side in ("left_foot", "right_foot"):
        np.testing.assert_allclose(frames[side].rotation, np.eye(3), atol=1e-9)
        assert frames[side].translation[2] == pytest.approx(0.0, abs=1e-9)
    # Support polygon: the hull of the two sole rectangles (soles are level, parallel, at x = 0).
    length, width = SOLE_SIZE
    left_y, right_y = frames["left_foot"].translation[1], frames["right_foot"].translation[1]
    assert abs(com[0] - frames["left_foot"].translation[0]) < length / 2
    assert right_y - width / 2 < com[1] < left_y + width / 2
    assert abs(com[0]) < 0.01, "CoM should be near the sole centres, not just inside"


def test_home_pose_arms_hang_at_the_sides(model):
    q = home_pose()
    frames, _ = _world(model, q, base_pose_on_floor(q))
    for side, sign in (("left", 1), ("right", -1)):
        hand = frames[f"{side}_hand"].translation
        shoulder = frames[f"{side}_shoulder_pitch"].translation
        assert hand[2] < shoulder[2] - 0.15
        assert sign * hand[1] > 0.09  # outside the torso, beside the hips


def test_single_support_grounds_the_chosen_sole(model):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        for side in ("left", "right"):
            frames, _ = _world(model, q, base_pose_on_floor(q, support=side))
            sole = frames[f"{side}_foot"]
            np.testing.assert_allclose(sole.rotation, np.eye(3), atol=1e-9)
            np.testing.assert_allclose(sole.translation, 0.0, atol=1e-9)


def test_double_support_puts_the_sole_midpoint_at_the_origin(model):
    q = home_pose()
    q[index_of(["left_hip_roll"])] = 0.1  # soles no longer coplanar
    frames, _ = _world(model, q, base_pose_on_floor(q))
    midpoint = (frames["left_foot"].translation + frames["right_foot"].translation) / 2
    np.testing.assert_allclose(midpoint, 0.0, atol=1e-9)


def test_unknown_support_is_rejected():
    with pytest.raises(InvalidConfigurationError, match="support is 'middle'"):
        base_pose_on_floor(home_pose(), support="middle")
