"""Generate HOAP-2's URDF from ``joints.py`` (names, limits) and the tables of ``hoap2.md``.

The committed ``hoap2.urdf`` is this module's output; a test checks that they are equal.
Regenerate it with ``python -m hoap2_description.build_urdf`` (``--check`` only compares).
Which figure comes from which source ([V6], [W], [T]) is listed in ``README.md``.

Link frames sit on their joint axes, x forward, y left, z up; zero pose: legs straight,
arms pointing forward along +x. Tables are written for the left side; the right side mirrors y.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.geometry import ANKLE_TO_SOLE, SOLE_AHEAD_OF_ANKLE, SOLE_SIZE
from hoap2_description.inertia import Inertial, box_inertia, combine
from hoap2_description.joints import JOINTS
from hoap2_description.models import URDF_PATH

# Kinematics, m ([V6] and [W] agree unless noted).
HIP_HALF_SPACING = 0.039  # hip-yaw axes at y = ±0.039 from the pelvis centre
THIGH_LENGTH = 0.100
SHANK_LENGTH = 0.100
FORCE_PLATE_THICKNESS = 0.0035  # ANKLE_TO_SOLE - [V6]'s 0.037
FORCE_PLATE_MASS = 0.02  # [W]
WAIST_IN_PELVIS = (0.034, 0.0, 0.055)
SHOULDER_IN_TORSO = (-0.034, 0.0995, 0.090)
UPPER_ARM_LENGTH = 0.101
FOREARM_LENGTH = 0.100  # elbow to the gripper axis [W]
HAND_LENGTH = 0.040  # gripper axis to fingertips: our estimate, no source gives it
NECK_IN_TORSO = (-0.034, 0.0, 0.171)  # [V6]; [W] sums to the same point
HEAD_IN_NECK = (0.008, 0.0, 0.0)
TORSO_CENTRE = (-0.034, 0.0, 0.085)  # centre of the torso box, where [T] puts the gyroscope
HEAD_CENTRE = (0.005, 0.0, 0.005)
CAMERA_IN_HEAD = (0.04, 0.0, 0.01)  # front of the visor, x looking forward

# [V6] torso is 1.59374 kg without the battery pack; [W]'s 2.37622 kg includes it. We keep [V6]'s
# centre of mass and radii of gyration, so its tensor scales with the mass.
V6_TORSO_MASS = 1.59374
W_TORSO_MASS = 2.37622

MATERIALS = {
    "white": (0.92, 0.92, 0.92, 1.0),
    "blue": (0.16, 0.32, 0.75, 1.0),
    "grey": (0.35, 0.35, 0.38, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
}


@dataclass(frozen=True)
class Shape:
    """A primitive in a link frame.

    kind: "box" (size = x, y, z edges, m), "cylinder" (size = radius, length, m; along
    the axis ``rpy`` turns z onto) or "sphere" (size = (radius,), m).
    xyz: centre, m. rpy: roll, pitch, yaw, rad. material: key of ``MATERIALS``.
    """

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    material: str = "white"


@dataclass(frozen=True)
class Link:
    """A URDF link: mass properties (``None`` for a massless frame) and its shapes."""

    name: str
    inertial: Inertial | None = None
    visuals: tuple[Shape, ...] = ()
    collisions: tuple[Shape, ...] = ()


@dataclass(frozen=True)
class Joint:
    """A URDF joint; ``axis`` ``None`` makes it fixed. ``xyz``: child origin in parent, m."""

    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float] | None = None


@dataclass
class Tree:
    links: list[Link] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)

    def add(self, joint: Joint, link: Link) -> None:
        self.joints.append(joint)
        self.links.append(link)


X_AXIS, Y_AXIS, Z_AXIS = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
ALONG_Y = (np.pi / 2, 0.0, 0.0)  # rpy turning a cylinder's z axis onto y
ALONG_X = (0.0, np.pi / 2, 0.0)


def _motor_link(name: str, mass: float, com: Sequence[float], size: tuple[float, float, float],
                centre: tuple[float, float, float], material: str = "grey") -> Link:
    """A short link between two coincident axes: a box whose uniform-box inertia stands in for
    the missing tensor. No collision shape: it sits inside its neighbours' shapes, and a box
    there would touch both neighbours in the zero pose."""
    shape = Shape("box", size, centre, material=material)
    return Link(name, Inertial(mass, com, box_inertia(mass, size)), (shape,))


def _mirror(side: int, xyz: Sequence[float]) -> tuple[float, float, float]:
    return (float(xyz[0]), side * float(xyz[1]), float(xyz[2]))


def _leg(tree: Tree, name: str, side: int) -> None:
    s = name
    thigh_mass = 0.43854 if side > 0 else 0.43858  # [V6] left / right, same in [W]
    tree.add(
        Joint(f"{s}_hip_yaw", "trunk", f"{s}_hip_yaw_link", (0.0, side * HIP_HALF_SPACING, 0.0),
              Z_AXIS),
        _motor_link(f"{s}_hip_yaw_link", 0.039388, (0.00384, 0.0, 0.02192), (0.035, 0.03, 0.02),
                  (0.0, 0.0, 0.012)),
    )
    tree.add(
        Joint(f"{s}_hip_roll", f"{s}_hip_yaw_link", f"{s}_hip_roll_link", (0.0, 0.0, 0.0),
              X_AXIS),
        _motor_link(f"{s}_hip_roll_link", 0.172696, _mirror(side, (0.00347, 0.0005, -0.00329)),
                  (0.043, 0.054, 0.03), (0.0, 0.0, 0.0)),
    )
    thigh_box = Shape("box", (0.05, 0.065, 0.075), (0.008, 0.0, -0.05))
    tree.add(
        Joint(f"{s}_hip_pitch", f"{s}_hip_roll_link", f"{s}_thigh", (0.0, 0.0, 0.0), Y_AXIS),
        Link(f"{s}_thigh",
             Inertial(thigh_mass, _mirror(side, (0.00758, -0.0014, -0.0719)),
                      np.diag([4.73e-4, 4.36e-4, 2.32e-4])),
             (thigh_box,), (thigh_box,)),
    )
    shank_box = Shape("box", (0.05, 0.065, 0.075), (0.008, 0.0, -0.05))
    knee = Shape("cylinder", (0.02, 0.066), (0.0, 0.0, 0.0), ALONG_Y, "blue")
    tree.add(
        Joint(f"{s}_knee", f"{s}_thigh", f"{s}_shank", (0.0, 0.0, -THIGH_LENGTH), Y_AXIS),
        Link(f"{s}_shank",
             Inertial(0.285827, _mirror(side, (0.01172, -0.0029, -0.0429)),
                      np.diag([2.95e-4, 2.26e-4, 1.84e-4])),
             (shank_box, knee), (shank_box,)),
    )
    tree.add(
        Joint(f"{s}_ankle_pitch", f"{s}_shank", f"{s}_ankle_link", (0.0, 0.0, -SHANK_LENGTH),
              Y_AXIS),
        _motor_link(f"{s}_ankle_link", 0.171128, _mirror(side, (0.00465, -0.0008, 0.00324)),
                  (0.045, 0.05, 0.03), (0.0, 0.0, 0.0)),
    )
    plate_centre = (SOLE_AHEAD_OF_ANKLE, 0.0, -ANKLE_TO_SOLE + FORCE_PLATE_THICKNESS / 2)
    plate_size = (*SOLE_SIZE, FORCE_PLATE_THICKNESS)
    foot_inertial = combine([
        Inertial(0.136753, (0.00382, -0.00008, -0.02487), np.diag([5.98e-5, 1.40e-4, 1.55e-4])),
        Inertial(FORCE_PLATE_MASS, plate_centre, box_inertia(FORCE_PLATE_MASS, plate_size)),
    ])
    # The sole box: its bottom face is the sole, so the foot frame below lies on it.
    sole_box = Shape("box", (*SOLE_SIZE, 0.012),
                     (SOLE_AHEAD_OF_ANKLE, 0.0, -ANKLE_TO_SOLE + 0.006), material="black")
    bracket = Shape("box", (0.05, 0.05, 0.03), (0.004, 0.0, -0.02), material="blue")
    tree.add(
        Joint(f"{s}_ankle_roll", f"{s}_ankle_link", f"{s}_foot_link", (0.0, 0.0, 0.0), X_AXIS),
        Link(f"{s}_foot_link", foot_inertial, (bracket, sole_box), (sole_box,)),
    )
    tree.add(
        Joint(f"{s}_foot_joint", f"{s}_foot_link", f"{s}_foot",
              (SOLE_AHEAD_OF_ANKLE, 0.0, -ANKLE_TO_SOLE)),
        Link(f"{s}_foot"),
    )


def _arm(tree: Tree, name: str, side: int) -> None:
    s = name
    upper_arm_mass = 0.21829 if side > 0 else 0.22065  # [V6] left / right, same in [W]
    tree.add(
        Joint(f"{s}_shoulder_pitch", "torso", f"{s}_shoulder_pitch_link",
              _mirror(side, SHOULDER_IN_TORSO), Y_AXIS),
        _motor_link(f"{s}_shoulder_pitch_link", 0.199031,
                  _mirror(side, (0.00006, -0.0110, -0.0359)), (0.04, 0.03, 0.06),
                  (0.0, 0.0, -0.025), "blue"),
    )
    tree.add(
        Joint(f"{s}_shoulder_roll", f"{s}_shoulder_pitch_link", f"{s}_shoulder_roll_link",
              (0.0, 0.0, 0.0), Z_AXIS),
        _motor_link(f"{s}_shoulder_roll_link", 0.201439, (0.00991, 0.0, -0.00228),
                  (0.04, 0.035, 0.04), (0.01, 0.0, 0.0)),
    )
    upper_box = Shape("box", (0.07, 0.035, 0.04), (0.055, 0.0, 0.0))
    tree.add(
        Joint(f"{s}_arm_yaw", f"{s}_shoulder_roll_link", f"{s}_upper_arm", (0.0, 0.0, 0.0),
              X_AXIS),
        Link(f"{s}_upper_arm",
             Inertial(upper_arm_mass, _mirror(side, (0.0685, -0.0030, 0.0)),
                      np.diag([5.66e-5, 1.10e-4, 1.22e-4])),
             (upper_box,), (upper_box,)),
    )
    forearm_box = Shape("box", (0.08, 0.035, 0.035), (0.05, 0.0, 0.0))
    elbow = Shape("cylinder", (0.017, 0.036), (0.0, 0.0, 0.0), ALONG_Y, "blue")
    tree.add(
        Joint(f"{s}_elbow", f"{s}_upper_arm", f"{s}_forearm", (UPPER_ARM_LENGTH, 0.0, 0.0),
              Y_AXIS),
        Link(f"{s}_forearm",
             Inertial(0.16757, _mirror(side, (0.0462, -0.0051, -0.0053)),
                      np.diag([3.41e-5, 2.71e-4, 2.81e-4])),
             (forearm_box, elbow), (forearm_box,)),
    )
    tree.add(
        Joint(f"{s}_gripper", f"{s}_forearm", f"{s}_hand_link", (FOREARM_LENGTH, 0.0, 0.0),
              X_AXIS),
        _motor_link(f"{s}_hand_link", 0.0472, (HAND_LENGTH / 2, 0.0, 0.0),
                  (HAND_LENGTH, 0.02, 0.03), (HAND_LENGTH / 2, 0.0, 0.0)),
    )
    tree.add(
        Joint(f"{s}_hand_joint", f"{s}_hand_link", f"{s}_hand", (HAND_LENGTH, 0.0, 0.0)),
        Link(f"{s}_hand"),
    )


def _trunk_torso_head(tree: Tree) -> None:
    # Pelvis: [V6]'s tensor is implausible (see README); a uniform box of the pelvis's size.
    pelvis_size = (0.04, 0.134, 0.08)
    pelvis = Link(
        "trunk",
        Inertial(0.49768, (0.00826, 0.00036, 0.06056), box_inertia(0.49768, pelvis_size)),
        (Shape("box", (0.037, 0.1335, 0.0465), (0.0, 0.0, 0.055), material="blue"),
         Shape("box", (0.035, 0.025, 0.08), (0.0, HIP_HALF_SPACING, 0.0315), material="grey"),
         Shape("box", (0.035, 0.025, 0.08), (0.0, -HIP_HALF_SPACING, 0.0315), material="grey")),
        # Collision box kept below the chest box so the two do not touch in the zero pose.
        (Shape("box", (0.037, 0.1335, 0.04), (0.0, 0.0, 0.05)),),
    )
    tree.links.append(pelvis)
    chest = Shape("box", (0.07, 0.15, 0.13), TORSO_CENTRE)
    backpack = Shape("box", (0.05, 0.13, 0.11), (-0.094, 0.0, 0.08), material="blue")
    v6_torso = np.diag([4.77e-3, 5.34e-3, 5.52e-3])
    tree.add(
        Joint("waist_pitch", "trunk", "torso", WAIST_IN_PELVIS, Y_AXIS),
        Link("torso",
             Inertial(W_TORSO_MASS, (-0.08264, 0.00001, 0.08605),
                      v6_torso * (W_TORSO_MASS / V6_TORSO_MASS)),
             (chest, backpack), (chest, backpack)),
    )
    tree.add(Joint("imu_joint", "torso", "imu", TORSO_CENTRE), Link("imu"))
    tree.add(
        Joint("head_yaw", "torso", "neck", NECK_IN_TORSO, Z_AXIS),
        _motor_link("neck", 0.0208892, (0.00207, 0.0006, -0.0242), (0.02, 0.02, 0.04),
                  (0.002, 0.0, -0.02)),
    )
    tree.add(Joint("head_base_joint", "torso", "head_base", NECK_IN_TORSO), Link("head_base"))
    head_size = (0.06, 0.07, 0.05)
    head_box = Shape("box", head_size, HEAD_CENTRE)
    visor = Shape("box", (0.01, 0.05, 0.02), (0.035, 0.0, 0.01), material="black")
    tree.add(
        Joint("head_pitch", "neck", "head_link", HEAD_IN_NECK, Y_AXIS),
        Link("head_link",
             Inertial(0.0669886, (0.00053, -0.00024, 0.00394), box_inertia(0.0669886, head_size)),
             (head_box, visor), (head_box,)),
    )
    tree.add(Joint("head_joint", "head_link", "head", HEAD_CENTRE), Link("head"))
    tree.add(Joint("camera_joint", "head_link", "camera", CAMERA_IN_HEAD), Link("camera"))


def robot_tree() -> Tree:
    """HOAP-2's links and joints, root first; every actuated joint is named as in joints.py."""
    tree = Tree()
    _trunk_torso_head(tree)
    for name, side in (("right", -1), ("left", 1)):
        _leg(tree, name, side)
    for name, side in (("right", -1), ("left", 1)):
        _arm(tree, name, side)
    return tree


def _numbers(values: Sequence[float]) -> str:
    # Rounded, with negative zeros folded, so the output is byte-stable across platforms.
    return " ".join(f"{float(v) + 0.0:.12g}" if abs(v) > 1e-15 else "0" for v in values)


def _shape_element(parent: ET.Element, tag: str, shape: Shape) -> None:
    element = ET.SubElement(parent, tag)
    ET.SubElement(element, "origin", xyz=_numbers(shape.xyz), rpy=_numbers(shape.rpy))
    geometry = ET.SubElement(element, "geometry")
    if shape.kind == "box":
        ET.SubElement(geometry, "box", size=_numbers(shape.size))
    elif shape.kind == "cylinder":
        ET.SubElement(geometry, "cylinder", radius=_numbers(shape.size[:1]),
                      length=_numbers(shape.size[1:]))
    else:
        ET.SubElement(geometry, "sphere", radius=_numbers(shape.size))
    if tag == "visual":
        ET.SubElement(element, "material", name=shape.material)


def _link_element(robot: ET.Element, link: Link) -> None:
    element = ET.SubElement(robot, "link", name=link.name)
    if link.inertial is not None:
        inertial = ET.SubElement(element, "inertial")
        ET.SubElement(inertial, "origin", xyz=_numbers(link.inertial.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_numbers([link.inertial.mass]))
        i = link.inertial.inertia
        ET.SubElement(inertial, "inertia", ixx=_numbers([i[0, 0]]), ixy=_numbers([i[0, 1]]),
                      ixz=_numbers([i[0, 2]]), iyy=_numbers([i[1, 1]]),
                      iyz=_numbers([i[1, 2]]), izz=_numbers([i[2, 2]]))
    for shape in link.visuals:
        _shape_element(element, "visual", shape)
    for shape in link.collisions:
        _shape_element(element, "collision", shape)


def _joint_element(robot: ET.Element, joint: Joint, specs: dict) -> None:
    kind = "fixed" if joint.axis is None else "revolute"
    element = ET.SubElement(robot, "joint", name=joint.name, type=kind)
    ET.SubElement(element, "origin", xyz=_numbers(joint.xyz), rpy="0 0 0")
    ET.SubElement(element, "parent", link=joint.parent)
    ET.SubElement(element, "child", link=joint.child)
    if joint.axis is not None:
        spec = specs[joint.name]
        ET.SubElement(element, "axis", xyz=_numbers(joint.axis))
        ET.SubElement(element, "limit", lower=_numbers([spec.lower]),
                      upper=_numbers([spec.upper]), effort=_numbers([spec.effort]),
                      velocity=_numbers([spec.velocity]))


def build_urdf() -> str:
    """The URDF document of HOAP-2, as text."""
    tree = robot_tree()
    specs = {j.name: j for j in JOINTS}
    actuated = {j.name for j in tree.joints if j.axis is not None}
    if actuated != set(specs):
        raise AssertionError(f"tree and joints.py disagree: {sorted(actuated ^ set(specs))}")
    robot = ET.Element("robot", name="hoap2")
    robot.append(ET.Comment(" Generated by hoap2_description/build_urdf.py; do not edit. "))
    mujoco = ET.SubElement(robot, "mujoco")
    # Keep the massless frame links (soles, hands, imu, head) as bodies, and the visuals.
    ET.SubElement(mujoco, "compiler", fusestatic="false", discardvisual="false")
    for name, rgba in MATERIALS.items():
        material = ET.SubElement(robot, "material", name=name)
        ET.SubElement(material, "color", rgba=_numbers(rgba))
    for link in tree.links:
        _link_element(robot, link)
    for joint in tree.joints:
        _joint_element(robot, joint, specs)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write (or check) hoap2_description/hoap2.urdf.")
    parser.add_argument("--check", action="store_true",
                        help="only compare; exit 1 if the committed URDF is out of date")
    parser.add_argument("--output", type=Path, default=URDF_PATH)
    args = parser.parse_args(argv)
    text = build_urdf()
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is out of date; run python -m hoap2_description.build_urdf",
                  file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    atomic_write_bytes(args.output, text.encode())
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
