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
    with pytest.raises(UnitsError, match=r"bad_units\.trc: TRC header Units is 'furlong', "
                       r"expected one of .*give the unit with units \(--units\)"):
        read_trc(bad)
    with pytest.raises(UnitsError, match=r"units \(--units\) is 'parsec', expected one of "
                       r"m, cm, mm, dm, in, cmu"):
        read_trc(mocap / "opensim_walking2_markers.trc", units="parsec")


def _edited_trc(mocap, path, edit_line):
    """The OpenSim TRC with ``edit_line(number, line)`` applied to every line (1-based)."""
    lines = (mocap / "opensim_walking2_markers.trc").read_text().split("\n")
    path.write_text("\n".join(edit_line(n, line) for n, line in enumerate(lines, start=1)))
    return path


def test_repeated_tabs_in_the_header_are_read(mocap, tmp_path):
    def doubled(number, line):
        return line.replace("\t", "\t\t") if number in (2, 3) else line
    path = _edited_trc(mocap, tmp_path / "tabs.trc", doubled)
    assert "\t\t44\t\tmm" in path.read_text()
    traj = read_trc(path)
    original = read_trc(mocap / "opensim_walking2_markers.trc")
    assert traj.names == original.names and traj.rate == 25.0
    assert np.array_equal(traj.positions, original.positions, equal_nan=True)


def test_rows_missing_trailing_columns_read_as_gaps(mocap, tmp_path):
    def dropped(number, line):  # the last marker (RKJC) and its tabs gone from every row
        return "\t".join(line.split("\t")[:-3]) if number >= 7 and line else line
    traj = read_trc(_edited_trc(mocap, tmp_path / "short_rows.trc", dropped))
    original = read_trc(mocap / "opensim_walking2_markers.trc")
    assert not traj.marker("RKJC")[1].any()
    assert np.array_equal(traj.positions[:, :-1], original.positions[:, :-1], equal_nan=True)
    assert any("row(s) end before the last marker's columns (first: line 7); the missing "
               "cells are gaps" in i for i in traj.issues)


def test_header_fields_that_are_missing_or_not_numbers_are_named(mocap, tmp_path):
    def no_rate(number, line):
        return line.replace("DataRate", "Rate", 1) if number == 2 else line
    with pytest.raises(MocapFormatError, match=r"no_rate\.trc: header field 'DataRate' "
                       r"missing .*expected DataRate, NumMarkers and Units"):
        read_trc(_edited_trc(mocap, tmp_path / "no_rate.trc", no_rate))

    def bad_count(number, line):
        return line.replace("\t44\t", "\tmany\t") if number == 3 else line
    with pytest.raises(MocapFormatError, match=r"count\.trc: header NumMarkers is 'many', "
                       "expected an integer"):
        read_trc(_edited_trc(mocap, tmp_path / "count.trc", bad_count))
