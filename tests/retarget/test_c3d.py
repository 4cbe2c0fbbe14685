import numpy as np
import pytest

from retarget.c3d import read_c3d
from retarget.exceptions import MocapFormatError


def test_pig_reads_markers_in_metres_and_leaves_model_outputs_out(mocap):
    traj = read_c3d(mocap / "vicon_pig_fullbody_walk.c3d")
    assert traj.positions.shape == (315, 113, 3) and traj.rate == 100.0
    assert "LKneeAngles" not in traj.names and "LASI" in traj.names and "LFEO" in traj.names
    assert any("left out 80 non-position" in issue for issue in traj.issues)
    assert traj.units_in_file == "mm"
    pelvis, seen = traj.marker("PELO")
    assert seen.all() and 0.75 < np.median(pelvis[:, 2]) < 1.1
    assert pelvis[-1, 0] - pelvis[0, 0] == pytest.approx(3.6, abs=0.15)  # walks 3.6 m along +x


def test_pig_keeps_a_model_output_when_asked(mocap):
    traj = read_c3d(mocap / "vicon_pig_fullbody_walk.c3d", keep=("LKneeAngles",))
    assert "LKneeAngles" in traj.names


def test_negative_residuals_are_gaps(mocap):
    traj = read_c3d(mocap / "vicon_pig_fullbody_walk.c3d")
    _, seen = traj.marker("LFHD")  # residual -1 in the first 30 frames
    assert not seen[:30].any() and seen[30:].all()
    assert any(i.startswith("LFHD: 1 gap(s) left invalid") for i in traj.issues)


def test_opensim_long_gaps_stay_invalid(mocap):
    traj = read_c3d(mocap / "opensim_walking2.c3d")
    assert traj.positions.shape == (1249, 44, 3) and traj.rate == 250.0
    _, seen = traj.marker("LHJC")
    assert seen.sum() == 414 and not seen[:423].any() and not seen[837:].any()
    assert 0.2 < traj.valid.mean() < 0.7
    assert all(np.isnan(traj.positions[~traj.valid]).ravel())


def test_truncated_c3d_raises(mocap, tmp_path):
    data = (mocap / "vicon_pig_fullbody_walk.c3d").read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(MocapFormatError, match=r"cut\.c3d: truncated: header announces 315"):
        read_c3d(cut)


def test_non_c3d_file_raises(tmp_path):
    fake = tmp_path / "fake.c3d"
    fake.write_text("Frame,Time,LASI\n1,0,0\n")
    with pytest.raises(MocapFormatError, match=r"fake\.c3d: not a C3D file"):
        read_c3d(fake)


def test_opensim_walks_along_plus_x(mocap):
    traj = read_c3d(mocap / "opensim_walking2.c3d")
    pelvis, seen = traj.marker("LHJC")
    frames = np.flatnonzero(seen)
    travel = pelvis[frames[-1]] - pelvis[frames[0]]
    assert travel[0] > 1.0 and abs(travel[1]) < 0.1 * travel[0]


def test_units_override_is_reported_and_implausible_size_flagged(mocap):
    traj = read_c3d(mocap / "vicon_pig_fullbody_walk.c3d", units="m")
    assert any("overridden by the caller to 'm'" in i for i in traj.issues)
    assert any("outside 0.5-2.5 m; check the units" in i for i in traj.issues)
