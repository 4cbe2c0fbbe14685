import re

import numpy as np
import pytest

from retarget.bvh import (
    POSITION_CHANNELS,
    axis_rotations,
    forward_kinematics,
    parse_bvh,
    read_bvh,
    read_bvh_raw,
)
from retarget.conventions import CMU_UNIT
from retarget.exceptions import MocapFormatError, UnitsError
from retarget.presets import detect_markerset

SYNTHETIC = """HIERARCHY
ROOT Hips
{
    OFFSET 0 0 0
    CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
    JOINT Knee
    {
        OFFSET 0 -40 0
        CHANNELS 5 Xrotation Zrotation Yrotation Yposition Zposition
        End Site
        {
            OFFSET 0 0 10
        }
    }
}
MOTION
Frames: 2
Frame Time: 0.1
1 2 3 90 0 0 0 0 0 -40 0
0 90 0 0 90 0 90 0 0 -50 5
"""


def _rot(axis: str, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_non_default_channel_order_matches_hand_computed_fk(tmp_path):
    path = tmp_path / "synthetic.bvh"
    path.write_text(SYNTHETIC)
    joints, motion, frame_time = parse_bvh(path)
    assert [j.name for j in joints] == ["Hips", "Knee", "Knee_End"] and frame_time == 0.1
    points = forward_kinematics(joints, motion)
    # Frame 0: root at (1, 2, 3) turned 90 deg about y; knee translation (0, -40, 0).
    root = _rot("Y", 90)
    assert np.allclose(points[0, 0], [1, 2, 3])
    assert np.allclose(points[0, 1], [1, -38, 3])
    assert np.allclose(points[0, 2], [1, 2, 3] + root @ [0, -40, 0] + root @ [0, 0, 10])
    # Frame 1: root Y=0 X=90 Z=0 -> R = Ry Rx Rz; knee X=90 Z=0 Y=0 -> Rx; position channels
    # replace the offset's y and z: translation (0, -50, 5).
    root = _rot("Y", 0) @ _rot("X", 90) @ _rot("Z", 0)
    knee = root @ _rot("X", 90) @ _rot("Z", 0) @ _rot("Y", 0)
    knee_at = np.array([0, 90, 0]) + root @ [0, -50, 5]
    assert np.allclose(points[1, 1], knee_at)
    assert np.allclose(points[1, 2], knee_at + knee @ [0, 0, 10])


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_channel_rotations_compose_like_intrinsic_euler_angles(order):
    from scipy.spatial.transform import Rotation

    angles = np.random.default_rng(7).uniform(-180, 180, (20, 3))
    composed = np.broadcast_to(np.eye(3), (20, 3, 3))
    for k, axis in enumerate(order):
        composed = composed @ axis_rotations(axis, angles[:, k])
    expected = Rotation.from_euler(order, angles, degrees=True).as_matrix()  # upper case: intrinsic
    assert np.allclose(composed, expected, atol=1e-12)


def test_unknown_channel_raises(tmp_path):
    path = tmp_path / "odd.bvh"
    path.write_text(SYNTHETIC.replace("Zrotation Yrotation Yposition", "Wrotation Yrotation "
                                      "Yposition"))
    with pytest.raises(MocapFormatError, match=r"odd\.bvh: joint 'Knee' has unknown channel "
                                                "'Wrotation'"):
        parse_bvh(path)


def test_truncated_motion_raises(tmp_path):
    path = tmp_path / "short.bvh"
    path.write_text(SYNTHETIC[:-20])
    with pytest.raises(MocapFormatError, match=r"short\.bvh: truncated"):
        parse_bvh(path)


@pytest.mark.parametrize("name", ["cmu_07_01_walk_iclone.bvh", "cmu_07_02_walk_iclone.bvh"])
def test_cmu_walks_are_metres_z_up_and_go_along_x(mocap, name):
    traj = read_bvh(mocap / name)
    assert traj.rate == 60.0 and traj.units_applied.startswith("cm")
    assert traj.axes_in_file.startswith("+y up")
    pelvis, _ = traj.marker("CC_Base_Pelvis")
    head, _ = traj.marker("CC_Base_Head")
    floor = np.min(traj.positions[:, :, 2])
    assert 0.8 < np.median(pelvis[:, 2]) - floor < 1.1
    assert np.all(head[:, 2] > pelvis[:, 2] + 0.4)
    travel = pelvis[-1] - pelvis[0]
    assert travel[0] > 3.5 and abs(travel[1]) < 0.3 * travel[0]


def test_sideways_shuffle_goes_to_the_subjects_left(mocap):
    traj = read_bvh(mocap / "cmu_06_09_sideways_iclone.bvh")
    pelvis, _ = traj.marker("CC_Base_Pelvis")
    travel = pelvis[-1] - pelvis[0]
    assert travel[1] > 3.5 and abs(travel[0]) < 0.5  # faces +x, so its left is +y


def test_prepended_tpose_is_detected_and_dropped(mocap, tmp_path):
    # The shared iClone files carry no T-pose frame (checked: frame 0 moves like any other),
    # so prepend one: every rotation zero is the rig's rest (T-)pose.
    text = (mocap / "cmu_07_01_walk_iclone.bvh").read_text()
    head, motion = text.split("Frame Time:")
    frame_time, first, rest = motion.split("\n", 2)
    rest_pose = " ".join(["0"] * len(first.split()))
    frames = int(head.rsplit("Frames:", 1)[1])
    head = head.rsplit("Frames:", 1)[0] + f"Frames: {frames + 1}\n"
    path = tmp_path / "tpose.bvh"
    path.write_text(f"{head}Frame Time:{frame_time}\n{rest_pose}\n{first}\n{rest}")
    plain = read_bvh(mocap / "cmu_07_01_walk_iclone.bvh")
    traj = read_bvh(path, up="y")
    assert traj.n_frames == plain.n_frames
    assert any("dropped frame 0" in i for i in traj.issues)
    assert not any("dropped frame 0" in i for i in plain.issues)
    assert np.allclose(traj.positions, plain.positions, equal_nan=True)


def _rescaled(mocap, path, factor):
    """The iClone walk with every length (OFFSETs and position channels) times ``factor``."""
    joints, motion, _ = parse_bvh(mocap / "cmu_07_01_walk_iclone.bvh")
    lengths = [j.first_column + k for j in joints for k, c in enumerate(j.channels)
               if c in POSITION_CHANNELS]
    motion[:, lengths] *= factor
    head, _ = (mocap / "cmu_07_01_walk_iclone.bvh").read_text().split("Frame Time:")
    head = re.sub(r"OFFSET\s+(\S+)\s+(\S+)\s+(\S+)", lambda m: "OFFSET " + " ".join(
        f"{float(v) * factor:.9g}" for v in m.groups()), head)
    rows = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in motion)
    path.write_text(f"{head}Frame Time: 0.016667\n{rows}\n")
    return path


def test_cmu_asf_unit_is_detected_from_the_body_and_accepted_by_name(mocap, tmp_path):
    path = _rescaled(mocap, tmp_path / "cmu_units.bvh", 0.01 / CMU_UNIT)
    plain = read_bvh(mocap / "cmu_07_01_walk_iclone.bvh")
    detected = read_bvh(path)
    assert detected.units_applied == "cmu (inferred from body size)"
    assert any("inferred 'cmu' from a body extent of 30.41 file units (1.72 m)" in i
               for i in detected.issues)
    assert np.allclose(detected.positions, plain.positions, atol=1e-6, equal_nan=True)
    given = read_bvh(path, units="cmu")
    assert np.allclose(given.positions, plain.positions, atol=1e-6, equal_nan=True)


def test_a_body_no_unit_fits_is_refused_listing_the_units(mocap, tmp_path):
    path = _rescaled(mocap, tmp_path / "tiny.bvh", 1e-4)
    with pytest.raises(UnitsError, match=r"tiny\.bvh: no length unit declared in BVH.*give "
                       r"the unit with units \(--units\), one of m, cm, mm, dm, in, cmu"):
        read_bvh(path)


def test_namespace_prefixes_are_removed_so_presets_match(mocap, tmp_path):
    text = (mocap / "cmu_07_01_walk_iclone.bvh").read_text()
    path = tmp_path / "prefixed.bvh"
    path.write_text(re.sub(r"\b(ROOT|JOINT) (\S+)", r"\1 mixamorig:\2", text))
    traj = read_bvh(path)
    plain = read_bvh(mocap / "cmu_07_01_walk_iclone.bvh")
    assert traj.names == plain.names
    assert traj.metadata["joint_names_in_file"][0] == f"mixamorig:{plain.names[0]}"
    assert any(f"removed the namespace prefix mixamorig: from {len(plain.names)} joint names"
               in i for i in traj.issues)
    assert detect_markerset(traj).name == "iclone_cc"


def test_namespaces_that_would_merge_two_joints_are_kept(tmp_path):
    path = tmp_path / "two.bvh"
    path.write_text(SYNTHETIC.replace("ROOT Hips", "ROOT a:Knee").replace("JOINT Knee",
                                                                        "JOINT b:Knee"))
    raw = read_bvh_raw(path)
    assert raw.names[:2] == ("a:Knee", "b:Knee")
    assert any("kept the namespace prefixes a:, b:" in i for i in raw.issues)
