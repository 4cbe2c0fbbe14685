import numpy as np
import pytest

from retarget import conventions
from retarget.bvh import read_bvh_raw
from retarget.c3d import read_c3d_raw
from retarget.exceptions import UnitsError


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1, -1])
def test_up_to_z_is_a_proper_rotation_taking_up_to_plus_z(axis, sign):
    rotation = conventions.up_to_z(axis, sign)
    up = np.zeros(3)
    up[axis] = sign
    assert np.allclose(rotation @ up, [0, 0, 1])
    assert np.allclose(rotation @ rotation.T, np.eye(3)) and np.linalg.det(rotation) == 1


def test_bvh_up_axis_and_units_are_detected(mocap):
    raw = read_bvh_raw(mocap / "cmu_07_01_walk_iclone.bvh")
    assert conventions.detect_up(raw.names, raw.points) == (1, 1)  # +y up
    issues: list[str] = []
    factor, how = conventions.choose_units("", None, raw.points, raw.source, "BVH", issues)
    assert factor == 0.01 and how.startswith("cm") and "inferred 'cm'" in issues[0]


def test_left_right_pairs_cover_the_naming_schemes():
    names = ("LASI", "RASI", "LeftArm", "RightArm", "CC_Base_L_Hand", "CC_Base_R_Hand", "C7")
    assert sorted(conventions.left_right_pairs(names)) == [(0, 1), (2, 3), (4, 5)]


def test_snap_only_near_lab_axes():
    assert conventions.snapped(np.radians(88.0)) == pytest.approx(np.pi / 2)
    assert conventions.snapped(np.radians(30.0)) == pytest.approx(np.radians(30.0))


def test_bad_unit_and_up_strings_raise():
    with pytest.raises(UnitsError, match=r"clip\.c3d: POINT:UNITS is 'feet'"):
        conventions.unit_factor("feet", "clip.c3d", "POINT:UNITS")
    with pytest.raises(UnitsError, match=r"clip\.bvh: up axis 'w'"):
        conventions.parse_up("w", "clip.bvh")


LOWER_BODY = ("LASI", "RASI", "LPSI", "RPSI", "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
              "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE")


def lower_body_c3d(mocap, path, turn: bool) -> None:
    """The Plug-in Gait walk's pelvis and leg markers only, without an up hint; ``turn``: with
    the data rotated so that its up axis (+z) becomes -y."""
    import ezc3d

    source = ezc3d.c3d(str(mocap / "vicon_pig_fullbody_walk.c3d"))
    labels = source["parameters"]["POINT"]["LABELS"]["value"]
    points = source["data"]["points"][:, [labels.index(n) for n in LOWER_BODY], :].copy()
    if turn:
        points[:3] = np.stack([points[0], -points[2], points[1]])  # a proper rotation
    result = ezc3d.c3d()
    result["parameters"]["POINT"]["RATE"]["value"] = source["parameters"]["POINT"]["RATE"]["value"]
    result["parameters"]["POINT"]["LABELS"]["value"] = list(LOWER_BODY)
    result.add_parameter("POINT", "UNITS", "mm")
    result["data"]["points"] = points
    result.write(str(path))


def test_lower_body_c3d_without_up_hint_is_solved_upright(mocap, tmp_path):
    from retarget.pipeline import retarget_file

    lower_body_c3d(mocap, tmp_path / "upright.c3d", turn=False)
    lower_body_c3d(mocap, tmp_path / "turned.c3d", turn=True)
    _, reference = retarget_file(tmp_path / "upright.c3d", up="z")
    trajectory, report = retarget_file(tmp_path / "turned.c3d")
    assert trajectory.metadata["reader"]["axes_in_file"] == "-y up (detected from the body)"
    pelvis = trajectory.marker_names.index("pelvis")
    ankles = [trajectory.marker_names.index(f"{side}_ankle") for side in ("left", "right")]
    assert np.all(trajectory.base_pose[:, 2] > 0.1)  # the trunk stands above the floor
    assert pelvis == 0 and len(ankles) == 2
    assert abs(report.lower_body_rms_mm - reference.lower_body_rms_mm) <= (
        0.1 * reference.lower_body_rms_mm)


def test_up_without_body_part_names_from_the_floor_contact(mocap, tmp_path):
    lower_body_c3d(mocap, tmp_path / "turned.c3d", turn=True)
    raw = read_c3d_raw(tmp_path / "turned.c3d")
    names = tuple(f"P{k}" for k in range(len(raw.names)))  # no head, foot or pelvis names
    assert conventions.detect_up(names, raw.points) == (1, -1)
    assert conventions.detect_up(raw.names, raw.points) == (1, -1)
