import numpy as np
import pytest

from retarget.c3d import read_c3d
from retarget.exceptions import MocapFormatError, UnitsError
from retarget.trc import read_trc


def test_header_rate_mismatch_is_reported_and_resolved(mocap):
    traj = read_trc(mocap / "opensim_walking2_markers.trc")
    assert traj.rate == 25.0
    assert any("header DataRate says 250 Hz" in i for i in traj.issues)
    assert any("dropped 1 frame(s) off the uniform time grid" in i for i in traj.issues)
    assert traj.n_frames == 125


def test_trc_matches_the_c3d_of_the_same_trial(mocap):
    trc = read_trc(mocap / "opensim_walking2_markers.trc")
    c3d = read_c3d(mocap / "opensim_walking2.c3d")
    a, seen_a = trc.marker("LHJC")
    b, seen_b = c3d.marker("LHJC")
    both = seen_a & seen_b[::10][:125]
    assert both.sum() > 30
    assert np.max(np.abs(a[both] - b[::10][:125][both])) < 0.002


def test_truncated_trc_raises(mocap, tmp_path):
    lines = (mocap / "opensim_walking2_markers.trc").read_text().splitlines()
    cut = tmp_path / "cut.trc"
    cut.write_text("\n".join([*lines[:60], lines[60][:300]]))
    with pytest.raises(MocapFormatError, match=r"cut\.trc: line 61 has"):
        read_trc(cut)


def test_wrong_units_value_raises(mocap, tmp_path):
    text = (mocap / "opensim_walking2_markers.trc").read_text().replace("\tmm\t", "\tfurlong\t")
    bad = tmp_path / "bad_units.trc"
    bad.write_text(text)
    with pytest.raises(UnitsError, match=r"bad_units\.trc: TRC header Units is 'furlong'"):
        read_trc(bad)
    with pytest.raises(UnitsError, match="units argument is 'parsec'"):
        read_trc(mocap / "opensim_walking2_markers.trc", units="parsec")
