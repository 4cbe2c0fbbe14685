"""HOAP-2's description: joint space, generated URDF, model loaders, poses, ``JointTrajectory``,
and what the robot senses (``SensorFrame``, ``SensorLog``, the foot-sensor layout)."""

from hoap2_description.configuration import (
    EFFORT_LIMITS,
    LOWER_LIMITS,
    UPPER_LIMITS,
    VELOCITY_LIMITS,
    from_mujoco_qpos,
    from_pinocchio_q,
    mujoco_qpos_indices,
    pinocchio_q_indices,
    to_mujoco_qpos,
    to_pinocchio_q,
)
from hoap2_description.joints import (
    JOINT_NAMES,
    JOINTS,
    LEG_JOINTS,
    NATIVE_IDS,
    WALKING_JOINTS,
    JointSpec,
    index_of,
)
from hoap2_description.models import (
    MUJOCO_FREE_JOINT,
    ROOT_LINK,
    URDF_PATH,
    load_humanoid_robot,
    load_mujoco_model,
    load_mujoco_spec,
    load_pinocchio_model,
    load_placo_robot,
)
from hoap2_description.poses import (
    SOLE_FRAMES,
    base_pose_on_floor,
    home_pose,
    sole_poses_in_trunk,
)
from hoap2_description.sensors import (
    FOOT_SENSOR_NAMES,
    FOOT_SENSOR_POSITIONS,
    SensorFrame,
    SensorLog,
)
from hoap2_description.trajectory import JointTrajectory

__all__ = [
    "EFFORT_LIMITS",
    "FOOT_SENSOR_NAMES",
    "FOOT_SENSOR_POSITIONS",
    "JOINTS",
    "JOINT_NAMES",
    "LEG_JOINTS",
    "LOWER_LIMITS",
    "MUJOCO_FREE_JOINT",
    "NATIVE_IDS",
    "ROOT_LINK",
    "SOLE_FRAMES",
    "UPPER_LIMITS",
    "URDF_PATH",
    "VELOCITY_LIMITS",
    "WALKING_JOINTS",
    "JointSpec",
    "JointTrajectory",
    "SensorFrame",
    "SensorLog",
    "base_pose_on_floor",
    "from_mujoco_qpos",
    "from_pinocchio_q",
    "home_pose",
    "index_of",
    "load_humanoid_robot",
    "load_mujoco_model",
    "load_mujoco_spec",
    "load_pinocchio_model",
    "load_placo_robot",
    "mujoco_qpos_indices",
    "pinocchio_q_indices",
    "sole_poses_in_trunk",
    "to_mujoco_qpos",
    "to_pinocchio_q",
]
