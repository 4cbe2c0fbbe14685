import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hoap2_description import build_urdf
from hoap2_description.build_urdf import robot_tree
from hoap2_description.inertia import physical_violation
from hoap2_description.joints import JOINT_NAMES, JOINTS
from hoap2_description.models import URDF_PATH


@pytest.fixture(scope="module")
def urdf():
    return ET.parse(URDF_PATH).getroot()


def test_committed_urdf_is_the_generators_output():
    assert URDF_PATH.read_text() == build_urdf.build_urdf(), (
        "hoap2.urdf is stale: run python -m hoap2_description.build_urdf"
    )


def test_check_flag_reports_a_stale_file(tmp_path, capsys):
    stale = tmp_path / "hoap2.urdf"
    stale.write_text("<robot/>")
    assert build_urdf.main(["--check", "--output", str(stale)]) == 1
    assert build_urdf.main(["--output", str(stale)]) == 0
    assert build_urdf.main(["--check", "--output", str(stale)]) == 0


def test_25_revolute_joints_named_and_limited_as_in_joints_py(urdf):
    revolute = {j.get("name"): j for j in urdf.iter("joint") if j.get("type") == "revolute"}
    assert sorted(revolute) == sorted(JOINT_NAMES)
    assert all(j.get("type") in ("revolute", "fixed") for j in urdf.iter("joint"))
    for spec in JOINTS:
        limit = revolute[spec.name].find("limit")
        assert float(limit.get("lower")) == pytest.approx(spec.lower, abs=1e-9)
        assert float(limit.get("upper")) == pytest.approx(spec.upper, abs=1e-9)
        assert float(limit.get("effort")) == spec.effort
        assert float(limit.get("velocity")) == spec.velocity


@pytest.mark.parametrize("joint", [n for n in JOINT_NAMES if n.startswith("left_")])
def test_limits_are_mirrored(joint):
    specs = {j.name: j for j in JOINTS}
    left, right = specs[joint], specs[joint.replace("left_", "right_", 1)]
    axis = {j.name: j.axis for j in robot_tree().joints}[joint]
    # Mirroring in the sagittal plane flips rotations about x and z; those about y stay.
    if axis != (0.0, 1.0, 0.0):
        assert (right.lower, right.upper) == pytest.approx((-left.upper, -left.lower))
    else:
        assert (right.lower, right.upper) == pytest.approx((left.lower, left.upper))


def test_every_link_inertia_is_physical_and_plausible():
    for link in robot_tree().links:
        if link.inertial is None:
            continue
        assert physical_violation(link.inertial.inertia) is None, link.name
        # Radius of gyration below 0.1 m: nothing on a 0.5 m robot is bigger (this rejects
        # [V6]'s pelvis tensor, which would need 0.25 m).
        gyration = np.sqrt(np.linalg.eigvalsh(link.inertial.inertia).max() / link.inertial.mass)
        assert gyration < 0.1, link.name


def test_mujoco_compiler_keeps_frames_and_visuals(urdf):
    compiler = urdf.find("mujoco/compiler")
    assert compiler.get("fusestatic") == "false"
    assert compiler.get("discardvisual") == "false"


def test_foot_collision_is_the_sole_box_with_its_bottom_on_the_sole_frame():
    tree = robot_tree()
    links = {link.name: link for link in tree.links}
    joints = {j.child: j for j in tree.joints}
    for side in ("left", "right"):
        (sole_box,) = links[f"{side}_foot_link"].collisions
        assert sole_box.size[:2] == (0.094, 0.062)
        sole = joints[f"{side}_foot"].xyz
        assert sole_box.xyz[2] - sole_box.size[2] / 2 == pytest.approx(sole[2])
        assert sole_box.xyz[0] == pytest.approx(sole[0]) == pytest.approx(0.011)
