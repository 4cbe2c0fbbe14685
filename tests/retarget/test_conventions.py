import numpy as np
import pytest

from retarget import conventions
from retarget.bvh import read_bvh_raw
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
