"""Reference configurations: the standing home pose, and the base pose that grounds the soles."""

from __future__ import annotations

from functools import cache
from typing import Literal

import numpy as np

from hoap2_description.configuration import to_pinocchio_q
from hoap2_description.exceptions import InvalidConfigurationError
from hoap2_description.joints import JOINT_NAMES, index_of

SIDES = ("left", "right")
"""The robot's sides, the order of every per-sole array (left first)."""
SOLE_FRAMES = {"left": "left_foot", "right": "right_foot"}

# Knees bent so the legs have reach left for the walk. hip + knee + ankle pitch = -0.1 rad leans
# the pelvis 0.1 rad forward with the soles flat: [V6]'s torso centre of mass lies 5 cm behind
# the hips, and upright (-0.3, 0.6, -0.3) puts the whole-body CoM 21 mm behind the sole centre;
# leaning brings it to 6 mm. Arms hang (shoulder pitch +90°), slightly out, elbows a little bent.
HOME_ANGLES: dict[str, float] = {
    "right_hip_pitch": -0.4, "right_knee": 0.7, "right_ankle_pitch": -0.4,
    "left_hip_pitch": -0.4, "left_knee": 0.7, "left_ankle_pitch": -0.4,
    "right_shoulder_pitch": np.pi / 2, "right_shoulder_roll": -0.1, "right_elbow": -0.3,
    "left_shoulder_pitch": np.pi / 2, "left_shoulder_roll": 0.1, "left_elbow": -0.3,
}
"""Non-zero joints of ``home_pose``, rad; every other joint is 0."""


def home_pose() -> np.ndarray:
    """(25,) standing home pose, canonical order, rad."""
    q = np.zeros(len(JOINT_NAMES))
    q[index_of(list(HOME_ANGLES))] = list(HOME_ANGLES.values())
    return q


@cache
def _fixed_base_model():
    from hoap2_description.models import load_pinocchio_model

    model = load_pinocchio_model(floating_base=False)
    frames = {side: model.getFrameId(name) for side, name in SOLE_FRAMES.items()}
    return model, model.createData(), frames


def sole_poses_in_trunk(q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{"left"/"right": (rotation (3, 3), position (3,) m)} of each sole in ``trunk``'s frame."""
    import pinocchio

    model, data, frames = _fixed_base_model()
    pinocchio.framesForwardKinematics(model, data, to_pinocchio_q(model, q))
    return {side: (data.oMf[f].rotation.copy(), data.oMf[f].translation.copy())
            for side, f in frames.items()}


def base_pose_on_floor(q: np.ndarray,
                       support: Literal["both", "left", "right"] = "both") -> np.ndarray:
    """(7,) pose of ``trunk`` (x, y, z m; qx, qy, qz, qw) that grounds the soles for joints ``q``.

    "both": the soles' mean orientation is level and yaw-free, their midpoint sits at the world
    origin (both soles are flat at z = 0 when ``q`` makes them coplanar, as ``home_pose`` does).
    "left"/"right": that sole is level at the origin, the other follows the joints.
    """
    from scipy.spatial.transform import Rotation  # slow to import; few callers need it

    soles = sole_poses_in_trunk(q)
    if support == "both":
        rotations = Rotation.from_matrix([soles["left"][0], soles["right"][0]])
        sole_rotation = rotations.mean()
        sole_position = (soles["left"][1] + soles["right"][1]) / 2
    elif support in SOLE_FRAMES:
        sole_rotation = Rotation.from_matrix(soles[support][0])
        sole_position = soles[support][1]
    else:
        raise InvalidConfigurationError(
            f"support is '{support}', expected 'both', 'left' or 'right'"
        )
    # World = sole frame: trunk orientation is the inverse of the sole's orientation in trunk.
    base_rotation = sole_rotation.inv()
    base_position = -base_rotation.apply(sole_position)
    return np.concatenate([base_position, base_rotation.as_quat()])
