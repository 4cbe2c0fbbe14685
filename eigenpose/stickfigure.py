"""Stick figures of HOAP-2 from forward kinematics of the robot description (fixed base).

Each bone joins a joint's origin to its parent joint's origin; feet, hands and head end at their
frames of the same name. Coordinates are in the ``trunk`` frame, m (x forward, y left, z up).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from eigenpose.exceptions import JointMismatchError
from hoap2_description.joints import JOINT_NAMES, index_of

END_FRAMES = ("left_foot", "right_foot", "left_hand", "right_hand", "head")


@cache
def _robot():
    from hoap2_description.models import load_pinocchio_model

    model = load_pinocchio_model(floating_base=False)
    ends = [(model.getFrameId(name), model.frames[model.getFrameId(name)].parentJoint)
            for name in END_FRAMES if model.existFrame(name)]
    return model, model.createData(), ends


def full_pose(q, joint_names, fill: np.ndarray | None = None) -> np.ndarray:
    """(N, 25) canonical joint vectors from (N, m) angles of ``joint_names`` (rad); the other
    joints take ``fill`` (25,) (the home pose when omitted)."""
    from hoap2_description.poses import home_pose

    q = np.atleast_2d(np.asarray(q, dtype=float))
    try:
        columns = index_of(list(joint_names))
    except KeyError as exc:
        raise JointMismatchError(str(exc.args[0])) from None
    out = np.tile(home_pose() if fill is None else np.asarray(fill, dtype=float), (len(q), 1))
    out[:, columns] = q
    return out


def bones(q25) -> np.ndarray:
    """(B, 2, 3) bone end points, m, of one (25,) canonical joint vector, rad."""
    import pinocchio

    from hoap2_description.configuration import to_pinocchio_q

    q25 = np.asarray(q25, dtype=float)
    if q25.shape != (len(JOINT_NAMES),):
        raise JointMismatchError(f"pose has shape {q25.shape}, expected ({len(JOINT_NAMES)},)")
    model, data, ends = _robot()
    pinocchio.framesForwardKinematics(model, data, to_pinocchio_q(model, q25))
    segments = [(data.oMi[model.parents[j]].translation, data.oMi[j].translation)
                for j in range(1, model.njoints)]
    segments += [(data.oMi[joint].translation, data.oMf[frame].translation)
                 for frame, joint in ends]
    return np.array([[a.copy(), b.copy()] for a, b in segments])
