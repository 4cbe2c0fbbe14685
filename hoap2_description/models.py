"""Load HOAP-2 into Pinocchio, MuJoCo and placo, all from the one generated URDF.

The heavy libraries are imported on first use, so importing ``hoap2_description`` stays cheap.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import mujoco
    import pinocchio
    import placo

URDF_PATH = Path(__file__).with_name("hoap2.urdf")
"""The generated URDF (see ``build_urdf``)."""

ROOT_LINK = "trunk"
"""The floating-base link (the pelvis; placo requires this name)."""

MUJOCO_FREE_JOINT = "root"
"""Name of the free joint ``load_mujoco_model`` adds to ``trunk``."""


def load_pinocchio_model(floating_base: bool = True) -> pinocchio.Model:
    """Pinocchio model; with ``floating_base`` the root joint is a free flyer (nq = 32, nv = 31),
    whose configuration is x, y, z, qx, qy, qz, qw."""
    import pinocchio

    if floating_base:
        return pinocchio.buildModelFromUrdf(str(URDF_PATH), pinocchio.JointModelFreeFlyer())
    return pinocchio.buildModelFromUrdf(str(URDF_PATH))


def load_mujoco_spec(floating_base: bool = True) -> mujoco.MjSpec:
    """MuJoCo spec of the robot alone (no floor, no actuators), for others to extend.

    MuJoCo's URDF import welds the root to the world; ``floating_base`` adds a free joint named
    ``MUJOCO_FREE_JOINT`` to ``trunk`` (qpos x, y, z, qw, qx, qy, qz). Massless frame links
    (``left_foot``, ``right_foot``, ``left_hand``, ``right_hand``, ``imu``, ``head``) stay bodies.
    """
    import mujoco

    spec = mujoco.MjSpec.from_file(str(URDF_PATH))
    if floating_base:
        spec.body(ROOT_LINK).add_freejoint(name=MUJOCO_FREE_JOINT)
    return spec


def load_mujoco_model(floating_base: bool = True) -> mujoco.MjModel:
    """Compiled plain MuJoCo model of ``load_mujoco_spec``."""
    return load_mujoco_spec(floating_base).compile()


def load_placo_robot() -> placo.RobotWrapper:
    """placo ``RobotWrapper`` (free-flyer base ``trunk``)."""
    import placo

    return placo.RobotWrapper(str(URDF_PATH))


def load_humanoid_robot() -> placo.HumanoidRobot:
    """placo ``HumanoidRobot``: soles ``left_foot``/``right_foot``, ready for the walk generator."""
    import placo

    return placo.HumanoidRobot(str(URDF_PATH))
