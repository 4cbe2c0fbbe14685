"""HOAP-2's joint space: canonical joint order, native ids, limits.

The canonical order follows HOAP-2's native numbering (RLEG1-6, LLEG1-6, RARM1-4, LARM1-4,
TORSO, HEAD1-2, then the two grippers). Every array over joints in this toolkit uses this
order unless it carries its own list of joint names; Pinocchio and MuJoCo order joints
differently, so always map by name (see ``index_of``).

Limits are in radians, from the Webots model [W] of ``../shared/reference/hoap2.md``
(the only source that covers all 25 joints), mirrored exactly between left and right.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import radians


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint.

    name: URDF joint name (placo humanoid conventions).
    native_id: HOAP-2's own id for the servo (as in the vendor's motion files).
    lower, upper: position limits, rad.
    velocity: speed limit, rad/s.
    effort: torque limit, N·m.
    """

    name: str
    native_id: str
    lower: float
    upper: float
    velocity: float
    effort: float


# No public servo datasheet exists (hoap2.md): the Webots defaults, 5 rad/s and 9 N·m, are used
# for every joint and documented as a choice in hoap2_description/README.md.
SERVO_VELOCITY_LIMIT = 5.0  # rad/s
SERVO_TORQUE_LIMIT = 9.0  # N·m


def _joint(name: str, native_id: str, lower_deg: float, upper_deg: float) -> JointSpec:
    return JointSpec(
        name, native_id, radians(lower_deg), radians(upper_deg),
        SERVO_VELOCITY_LIMIT, SERVO_TORQUE_LIMIT,
    )


def _leg(side: str, native: str) -> list[JointSpec]:
    # Limits are given for the left leg; the right leg mirrors yaw and roll (sign flip and swap).
    mirror = side == "right"

    def sided(lower: float, upper: float) -> tuple[float, float]:
        return (-upper, -lower) if mirror else (lower, upper)

    return [
        _joint(f"{side}_hip_yaw", f"{native}1", *sided(-31, 91)),
        _joint(f"{side}_hip_roll", f"{native}2", *sided(-21, 31)),
        _joint(f"{side}_hip_pitch", f"{native}3", -82, 71),
        _joint(f"{side}_knee", f"{native}4", -1, 130),
        _joint(f"{side}_ankle_pitch", f"{native}5", -61, 61),
        _joint(f"{side}_ankle_roll", f"{native}6", -25, 25),
    ]


def _arm(side: str, native: str) -> list[JointSpec]:
    mirror = side == "right"
    roll = (-96.0, 1.0) if mirror else (-1.0, 96.0)
    return [
        _joint(f"{side}_shoulder_pitch", f"{native}1", -91, 151),
        _joint(f"{side}_shoulder_roll", f"{native}2", *roll),
        _joint(f"{side}_arm_yaw", f"{native}3", -91, 91),
        _joint(f"{side}_elbow", f"{native}4", -115, 1),
    ]


JOINTS: tuple[JointSpec, ...] = (
    *_leg("right", "RLEG"),
    *_leg("left", "LLEG"),
    *_arm("right", "RARM"),
    *_arm("left", "LARM"),
    _joint("waist_pitch", "TORSO", -1, 90),
    _joint("head_yaw", "HEAD1", -60, 60),
    _joint("head_pitch", "HEAD2", -15, 60),
    _joint("right_gripper", "RHAND", -60, 60),
    _joint("left_gripper", "LHAND", -60, 60),
)

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
"""The canonical order of HOAP-2's 25 actuated joints."""

NATIVE_IDS: dict[str, str] = {j.name: j.native_id for j in JOINTS}
"""URDF joint name -> HOAP-2 native servo id."""

STILL_IN_WALKING: frozenset[str] = frozenset(
    {"waist_pitch", "head_yaw", "head_pitch", "right_gripper", "left_gripper"}
)
WALKING_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n not in STILL_IN_WALKING)
"""The 20 joints that move in walking (thesis: all but neck, hands and waist), canonical order."""

LEG_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if "_hip_" in n or "_knee" in n
                                    or "_ankle_" in n)


def index_of(names: tuple[str, ...] | list[str]) -> list[int]:
    """Indices of ``names`` in the canonical order; raises KeyError naming an unknown joint."""
    position = {n: i for i, n in enumerate(JOINT_NAMES)}
    missing = [n for n in names if n not in position]
    if missing:
        raise KeyError(f"unknown HOAP-2 joint(s): {', '.join(missing)}")
    return [position[n] for n in names]

