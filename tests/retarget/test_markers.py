import numpy as np
import pytest

from retarget.exceptions import InvalidMarkerTrajectoryError
from retarget.markers import MarkerTrajectory
from retarget.reader import read_motion


def test_save_load_round_trip(mocap, tmp_path):
    traj = read_motion(mocap / "opensim_walking2.c3d")
    back = MarkerTrajectory.load(traj.save(tmp_path / "walk.npz"))
    assert back.names == traj.names and back.rate == traj.rate
    assert np.array_equal(back.valid, traj.valid) and back.issues == traj.issues
    assert np.allclose(back.positions, traj.positions, equal_nan=True)
    assert back.units_applied == traj.units_applied


def test_invalid_shapes_raise():
    with pytest.raises(InvalidMarkerTrajectoryError, match=r"expected \(T, 2, 3\)"):
        MarkerTrajectory(("a", "b"), np.zeros((4, 3, 3)), 100.0, np.ones((4, 3), bool))
    with pytest.raises(InvalidMarkerTrajectoryError, match="rate is -1"):
        MarkerTrajectory(("a",), np.zeros((4, 1, 3)), -1, np.ones((4, 1), bool))


def test_nan_samples_are_never_valid():
    points = np.zeros((3, 1, 3))
    points[1, 0, 0] = np.nan
    traj = MarkerTrajectory(("a",), points, 10.0, np.ones((3, 1), bool))
    assert traj.valid[:, 0].tolist() == [True, False, True]


def test_repeated_names_are_named():
    with pytest.raises(InvalidMarkerTrajectoryError, match="must be unique; repeated: LASI"):
        MarkerTrajectory(("LASI", "RASI", "LASI"), np.zeros((2, 3, 3)), 100.0,
                         np.ones((2, 3), dtype=bool))
