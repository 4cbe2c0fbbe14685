import numpy as np
import pytest

from hoap2_description.joints import JOINT_NAMES
from hw.exceptions import CommandShapeError, NonFiniteCommandError
from hw.limits import JointLimits

LIMITS = JointLimits.for_joints(JOINT_NAMES)


def test_limits_come_from_the_joint_table():
    knee = JOINT_NAMES.index("right_knee")
    assert LIMITS.upper[knee] == pytest.approx(np.radians(130))
    assert np.all(LIMITS.velocity == 5.0)
    with pytest.raises(KeyError, match="nose"):
        JointLimits.for_joints(("nose",))


def test_inconsistent_limits_are_refused():
    with pytest.raises(ValueError, match="velocity"):
        JointLimits(("a",), [0.0], [1.0], [0.0])
    with pytest.raises(ValueError, match="lower"):
        JointLimits(("a", "b"), [0.0], [1.0, 1.0], [1.0, 1.0])


def test_validate_names_the_bad_joint():
    q = np.zeros(len(JOINT_NAMES))
    q[-1] = np.nan
    with pytest.raises(NonFiniteCommandError, match="left_gripper"):
        LIMITS.validate(q)
    with pytest.raises(CommandShapeError):
        LIMITS.validate(q[:-1])


def test_limited_targets_stay_in_range_and_within_speed():
    rng = np.random.default_rng(0)
    dt = 0.01
    q = LIMITS.clip(np.zeros(len(JOINT_NAMES)))
    for _ in range(500):
        target = rng.uniform(-4, 4, len(JOINT_NAMES))
        result = LIMITS.limit(target, q, dt)
        assert np.all(result.q >= LIMITS.lower) and np.all(result.q <= LIMITS.upper)
        assert np.all(np.abs(result.q - q) <= LIMITS.velocity * dt + 1e-15)
        q = result.q
    reachable = LIMITS.clip(q + 0.01)
    assert np.array_equal(LIMITS.limit(reachable, q, dt).q, reachable)
