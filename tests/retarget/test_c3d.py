import re

import ezc3d
import numpy as np
import pytest

from retarget import conventions
from retarget.c3d import read_c3d, read_header
from retarget.exceptions import MocapFormatError, UnitsError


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


# Quirky files, made from the shared recordings with ezc3d. ezc3d writes only consistent files
# (one label per point, a POINT:UNITS always), so a parameter it would fix is written under a
# placeholder name and renamed in the bytes.

PIG = "vicon_pig_fullbody_walk.c3d"


def _edited(mocap, path, edit=None, renames=()):
    """Write the PiG walk through ezc3d after ``edit(c3d)``, then rename POINT parameters
    (old, new: same length) in the file's bytes."""
    c3d = ezc3d.c3d(str(mocap / PIG))
    if edit is not None:
        edit(c3d)
    c3d.write(str(path))
    data = path.read_bytes()
    group = re.search(rb"[\x05\xfb]([\x80-\xff])POINT", data).group(1)
    point_id = bytes([256 - group[0]])
    for old, new in renames:
        found = list(re.finditer(rb"[\x00-\x7f\x80-\xff]" + re.escape(point_id + old.encode()),
                                 data))
        assert len(found) == 1, (old, found)
        at = found[0].start() + 2
        data = data[:at] + new.encode() + data[at + len(old):]
    path.write_bytes(data)
    return path


def _labels(c3d) -> list[str]:
    return list(c3d["parameters"]["POINT"]["LABELS"]["value"])


def _with_labels(labels):
    def edit(c3d):
        c3d.add_parameter("POINT", "LABELX", labels(_labels(c3d)))
    return edit


def test_empty_point_units_are_taken_as_mm_when_the_body_says_so(mocap, tmp_path):
    def empty(c3d):
        c3d["parameters"]["POINT"]["UNITS"]["value"] = [""]
    traj = read_c3d(_edited(mocap, tmp_path / "empty_units.c3d", empty))
    assert traj.units_in_file == "" and traj.units_applied.startswith("mm")
    assert any("none declared in POINT:UNITS (empty or missing); inferred 'mm'" in i
               for i in traj.issues)
    pelvis, _ = traj.marker("PELO")
    assert 0.75 < np.median(pelvis[:, 2]) < 1.1


def test_missing_point_units_in_metres_are_refused_naming_field_and_option(mocap, tmp_path):
    def metres(c3d):
        c3d["data"]["points"][:3] /= 1000.0
    path = _edited(mocap, tmp_path / "no_units.c3d", metres, [("UNITS", "UNITZ")])
    assert "UNITZ" in ezc3d.c3d(str(path))["parameters"]["POINT"]
    with pytest.raises(UnitsError, match=r"no_units\.c3d: no length unit declared in "
                       r"POINT:UNITS \(empty or missing\).*in mm; give the unit with "
                       r"units \(--units\), one of m, cm, mm, dm, in, cmu"):
        read_c3d(path)
    assert read_c3d(path, units="m").units_applied.startswith("m (given")


def test_more_labels_than_points_are_cut_and_reported(mocap, tmp_path):
    path = _edited(mocap, tmp_path / "more_labels.c3d",
                   _with_labels(lambda labels: [*labels, "EXTRA1", "EXTRA2"]),
                   [("LABELS", "LABELZ"), ("LABELX", "LABELS")])
    traj = read_c3d(path)
    assert traj.positions.shape == (315, 113, 3) and "EXTRA1" not in traj.names
    assert any("POINT:LABELS lists 195 names for 193 points (POINT:USED 193); used the first "
               "193, ignored EXTRA1, EXTRA2" in i for i in traj.issues)


def test_fewer_labels_than_points_leave_the_rest_unlabelled(mocap, tmp_path):
    def fewer(labels):  # drop the label of a marker, not of a trailing model output
        return [n for n in labels if n != "LASI"]
    path = _edited(mocap, tmp_path / "fewer_labels.c3d", _with_labels(fewer),
                   [("LABELS", "LABELZ"), ("LABELX", "LABELS")])
    traj = read_c3d(path)
    assert "LASI" not in traj.names and traj.positions.shape[1] == 112
    assert any("POINT:LABELS lists 192 names for 193 points" in i for i in traj.issues)
    assert any("left out 1 unlabelled point(s)" in i and "(point 193)" in i
               for i in traj.issues)


def test_unlabelled_points_far_from_the_body_count_in_no_body_measure(mocap, tmp_path):
    def stray(c3d):
        points = c3d["data"]["points"]
        far = points[:, :3].copy()
        far[:3] += np.array([2400.0, -1800.0, 2400.0])[:, None, None]  # up to 2.4 m away
        c3d["data"]["points"] = np.concatenate([points, far], axis=1)
        residuals = c3d["data"]["meta_points"]["residuals"]
        del c3d["data"]["meta_points"]
        c3d["data"]["meta_points"] = {"residuals": np.concatenate([residuals,
                                                                   residuals[:, :3]], axis=1)}
        c3d["parameters"]["POINT"]["LABELS"]["value"] = [*_labels(c3d), "*1", "*2", ""]
        del c3d["parameters"]["POINT"]["DESCRIPTIONS"]
    traj = read_c3d(_edited(mocap, tmp_path / "stray.c3d", stray))
    assert not {"*1", "*2", ""} & set(traj.names)
    assert any("left out 3 unlabelled point(s), not used for the body's size or scaling: *1, "
               "*2, '' (point 196)" in i for i in traj.issues)
    assert not any("check the units" in i for i in traj.issues)
    assert 1.3 < conventions.body_extent(traj.positions) < 2.1


def test_duplicate_labels_keep_one_point_and_are_named(mocap, tmp_path):
    def duplicate(c3d):
        labels = _labels(c3d)
        labels[labels.index("LTOE")] = "LASI"
        c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    traj = read_c3d(_edited(mocap, tmp_path / "duplicates.c3d", duplicate))
    assert traj.names.count("LASI") == 1 and "LTOE" not in traj.names
    original = read_c3d(mocap / PIG)
    assert np.allclose(traj.marker("LASI")[0], original.marker("LASI")[0], equal_nan=True)
    assert any("duplicate labels" in i and "LASI (points " in i for i in traj.issues)
    assert list(traj.metadata["duplicates"]) == ["LASI"]


@pytest.mark.parametrize("length", [10, 600, 3000, 20000, 1468928 // 3, 1468928 - 1])
def test_truncation_is_found_in_the_header_before_any_data_is_read(mocap, tmp_path, length):
    data = (mocap / PIG).read_bytes()
    assert len(data) == 1468928
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[:length])
    least = 512 if length < 24 else len(data)
    with pytest.raises(MocapFormatError,
                       match=rf"cut\.c3d: truncated: {length} bytes, header says >= {least}"):
        read_header(cut)
    with pytest.raises(MocapFormatError, match=r"cut\.c3d: truncated"):
        read_c3d(cut)


def test_header_of_a_whole_file(mocap):
    header = read_header(mocap / PIG)
    assert (header.processor, header.points, header.analogs, header.frames) == (
        "Intel", 193, 380, 315)
    assert header.float_data and header.least_size == (mocap / PIG).stat().st_size


def test_empty_and_non_c3d_files_raise(tmp_path):
    empty = tmp_path / "empty.c3d"
    empty.write_bytes(b"")
    with pytest.raises(MocapFormatError, match=r"empty\.c3d: empty file \(0 bytes\)"):
        read_c3d(empty)
    fake = tmp_path / "fake.c3d"
    fake.write_text("Frame,Time,LASI\n1,0,0\n")
    with pytest.raises(MocapFormatError, match=r"fake\.c3d: not a C3D file"):
        read_c3d(fake)
    block = tmp_path / "block.c3d"
    block.write_bytes(b"\x00\x50" + bytes(600))
    with pytest.raises(MocapFormatError, match=r"block\.c3d: not a C3D file \(byte 1 puts"):
        read_c3d(block)
