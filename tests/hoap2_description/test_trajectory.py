import csv

import numpy as np
import pytest

from hoap2_description.exceptions import FileFormatError, InvalidTrajectoryError
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.trajectory import ROOT_COLUMNS, JointTrajectory

LEGS = ("left_knee", "right_knee", "left_hip_pitch")


def _base_poses(n):
    """(n, 7) poses rising in z, turning about z: unit quaternions (qx, qy, qz, qw)."""
    angle = np.linspace(0, 0.5, n)
    return np.column_stack([np.zeros(n), np.zeros(n), np.linspace(0.2, 0.3, n),
                            np.zeros(n), np.zeros(n), np.sin(angle / 2), np.cos(angle / 2)])


@pytest.fixture
def trajectory():
    n = 6
    return JointTrajectory(LEGS, 50.0, np.linspace(0, 1, n * 3).reshape(n, 3),
                           base_pose=_base_poses(n), marker_names=("LKNE", "RKNE"),
                           marker_residuals=np.full((n, 2), 0.01), metadata={"source": "test"})


def test_time_and_duration_follow_the_rate(trajectory):
    np.testing.assert_allclose(trajectory.time, np.arange(6) / 50.0)
    assert trajectory.duration == pytest.approx(5 / 50.0)
    assert trajectory.n_frames == 6


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"q": np.zeros((4, 2))}, r"q has shape \(4, 2\), expected \(T, 3\)"),
    ({"joint_names": ("left_knee", "left_knee", "right_knee")}, "duplicates"),
    ({"joint_names": ("left_knee", "nose", "right_knee")}, "unknown HOAP-2 joint.*nose"),
    ({"rate": 0.0}, "rate is 0.0"),
    ({"rate": np.nan}, "rate is nan"),
    ({"q": np.where(np.eye(4, 3) > 0, np.nan, 0.0)}, "q is not finite at frame 0, joint "
                                                      "'left_knee'"),
    ({"base_pose": np.zeros((3, 7))}, r"base_pose has shape \(3, 7\), expected \(4, 7\)"),
    ({"marker_residuals": np.zeros((4, 1))}, r"marker_residuals has shape \(4, 1\)"),
])
def test_inconsistent_arrays_are_refused(kwargs, message):
    arguments = {"joint_names": LEGS, "rate": 100.0, "q": np.zeros((4, 3)),
                 "marker_names": ("LKNE", "RKNE"), **kwargs}
    with pytest.raises(InvalidTrajectoryError, match=message):
        JointTrajectory(**arguments)


def test_base_poses_must_be_finite_with_unit_quaternions():
    q = np.zeros((5, 3))
    poses = _base_poses(5)
    poses[3, 0] = np.inf
    with pytest.raises(InvalidTrajectoryError, match="base_pose is not finite at frame 3"):
        JointTrajectory(LEGS, 100.0, q, base_pose=poses)
    poses = _base_poses(5)
    poses[2, 3:] = [0.0, 0.0, 0.0, 2.0]  # a scaled quaternion, e.g. columns in the wrong units
    with pytest.raises(InvalidTrajectoryError, match=r"quaternion .* at frame 2 .* norm 2\b"):
        JointTrajectory(LEGS, 100.0, q, base_pose=poses)
    poses = _base_poses(5)
    poses[4, 3:] = [0.0, 0.0, 0.0, 1.0 + 1e-5]  # beyond the documented 1e-6
    with pytest.raises(InvalidTrajectoryError, match="at frame 4"):
        JointTrajectory(LEGS, 100.0, q, base_pose=poses)
    poses[4, 3:] = [0.0, 0.0, 0.0, 1.0 + 1e-7]
    JointTrajectory(LEGS, 100.0, q, base_pose=poses)


def test_save_and_load_round_trip_with_every_optional_array(trajectory, tmp_path):
    loaded = JointTrajectory.load(trajectory.save(tmp_path / "walk.npz"))
    assert loaded.joint_names == trajectory.joint_names and loaded.rate == trajectory.rate
    np.testing.assert_array_equal(loaded.q, trajectory.q)
    np.testing.assert_array_equal(loaded.base_pose, trajectory.base_pose)
    assert loaded.marker_names == ("LKNE", "RKNE")
    np.testing.assert_array_equal(loaded.marker_residuals, trajectory.marker_residuals)
    assert loaded.metadata == {"source": "test"}


def test_save_and_load_round_trip_without_optional_arrays(tmp_path):
    bare = JointTrajectory(LEGS, 100.0, np.zeros((3, 3)))
    loaded = JointTrajectory.load(bare.save(tmp_path / "bare.npz"))
    assert loaded.base_pose is None and loaded.marker_residuals is None
    assert loaded.marker_names == ()


def test_load_names_the_file_of_a_bad_trajectory(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, __kind__=np.array("JointTrajectory"), __format_version__=np.array(1),
             __metadata__=np.array("{}"), joint_names=np.array(LEGS), rate=np.array(100.0),
             q=np.zeros((2, 3)), base_pose=np.zeros((2, 7)))
    with pytest.raises(InvalidTrajectoryError, match=r"bad\.npz: base_pose quaternion"):
        JointTrajectory.load(path)
    np.savez(path, __kind__=np.array("JointTrajectory"), __format_version__=np.array(1),
             __metadata__=np.array("{}"), joint_names=np.array(LEGS), q=np.zeros((2, 3)))
    with pytest.raises(FileFormatError, match=r"bad\.npz: missing field 'rate'"):
        JointTrajectory.load(path)


def test_select_picks_columns_by_name(trajectory):
    np.testing.assert_array_equal(trajectory.select(["left_hip_pitch", "left_knee"]),
                                  trajectory.q[:, [2, 0]])
    with pytest.raises(InvalidTrajectoryError, match=r"no joint.*head_yaw"):
        trajectory.select(["head_yaw"])


def test_full_places_columns_in_the_canonical_order(trajectory):
    fill = np.arange(25.0) / 100
    full = trajectory.full(fill)
    assert full.shape == (6, 25)
    for column, name in enumerate(LEGS):
        np.testing.assert_array_equal(full[:, JOINT_NAMES.index(name)], trajectory.q[:, column])
    others = [i for i, n in enumerate(JOINT_NAMES) if n not in LEGS]
    np.testing.assert_array_equal(full[:, others], np.tile(fill[others], (6, 1)))
    assert np.all(trajectory.full()[:, others] == 0)


def test_slice_cuts_every_per_frame_array(trajectory):
    part = trajectory.slice(2, 5)
    assert part.n_frames == 3 and part.rate == trajectory.rate
    np.testing.assert_array_equal(part.q, trajectory.q[2:5])
    np.testing.assert_array_equal(part.base_pose, trajectory.base_pose[2:5])
    np.testing.assert_array_equal(part.marker_residuals, trajectory.marker_residuals[2:5])
    part.metadata["changed"] = True
    assert "changed" not in trajectory.metadata


@pytest.mark.parametrize("degrees", [False, True])
def test_csv_has_a_header_and_the_chosen_angle_unit(trajectory, tmp_path, degrees):
    path = trajectory.to_csv(tmp_path / "walk.csv", degrees=degrees)
    with path.open() as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ["time", *ROOT_COLUMNS, *LEGS]
    assert ROOT_COLUMNS == ("root_x", "root_y", "root_z", "root_qx", "root_qy", "root_qz",
                            "root_qw")
    values = np.array(rows[1:], dtype=float)
    assert values.shape == (trajectory.n_frames, 1 + 7 + len(LEGS))  # one row per frame
    np.testing.assert_allclose(values[:, 0], trajectory.time, atol=1e-9)
    np.testing.assert_allclose(values[:, 1:8], trajectory.base_pose, atol=1e-10)
    expected = np.degrees(trajectory.q) if degrees else trajectory.q
    np.testing.assert_allclose(values[:, 8:], expected, rtol=1e-9)


@pytest.mark.parametrize("degrees", [False, True])
def test_csv_round_trips(trajectory, tmp_path, degrees):
    again = JointTrajectory.from_csv(trajectory.to_csv(tmp_path / "w.csv", degrees=degrees),
                                     degrees=degrees)
    assert again.joint_names == trajectory.joint_names
    assert again.rate == pytest.approx(trajectory.rate, rel=1e-9)
    np.testing.assert_allclose(again.q, trajectory.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(again.base_pose, trajectory.base_pose, atol=1e-10)


def test_csv_of_a_trajectory_without_base_pose_has_no_root_columns(trajectory, tmp_path):
    joints_only = JointTrajectory(trajectory.joint_names, 60.0, trajectory.q)
    path = joints_only.to_csv(tmp_path / "q.csv")
    assert path.read_text().split("\n")[0] == ",".join(["time", *LEGS])
    again = JointTrajectory.from_csv(path)
    assert again.base_pose is None and again.rate == pytest.approx(60.0, rel=1e-9)
    np.testing.assert_allclose(again.q, trajectory.q, rtol=1e-9)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda rows: [["t", *rows[0][1:]], *rows[1:]], "header starting with 'time'"),
    (lambda rows: [*rows[:3], rows[3][:-1], *rows[4:]], r"row 4 has 10 values, expected 11"),
    (lambda rows: [*rows[:2], [rows[2][0], "x", *rows[2][2:]], *rows[3:]],
     "row 3, column 'root_x' is 'x', expected a number"),
    (lambda rows: [rows[0], rows[2], rows[1], *rows[3:]], "not uniformly spaced"),
    (lambda rows: [rows[0], *[[r[0], *r[1:4], "0", "0", "0", "2", *r[8:]] for r in rows[1:]]],
     "unit quaternion"),
])
def test_a_bad_csv_names_the_file_and_the_problem(trajectory, tmp_path, edit, message):
    path = trajectory.to_csv(tmp_path / "w.csv")
    with path.open() as stream:
        rows = list(csv.reader(stream))
    with path.open("w", newline="") as stream:
        csv.writer(stream).writerows(edit(rows))
    with pytest.raises((FileFormatError, InvalidTrajectoryError), match=message) as error:
        JointTrajectory.from_csv(path)
    assert str(path) in str(error.value)
