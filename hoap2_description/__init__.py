"""HOAP-2's description: joint space, URDF/MJCF, model loaders, and ``JointTrajectory``."""

from hoap2_description.joints import JOINT_NAMES, JOINTS, NATIVE_IDS, WALKING_JOINTS, JointSpec
from hoap2_description.trajectory import JointTrajectory

__all__ = ["JOINTS", "JOINT_NAMES", "NATIVE_IDS", "WALKING_JOINTS", "JointSpec",
           "JointTrajectory"]
