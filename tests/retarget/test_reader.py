import subprocess
import sys

import numpy as np
import pytest

from hoap2_description.exceptions import Hoap2Error
from retarget.exceptions import MocapFormatError, NoValidDataError
from retarget.reader import read_motion

from .conftest import RECORDINGS


def test_every_recording_is_found():
    assert len(RECORDINGS) == 6


@pytest.mark.parametrize("name", RECORDINGS)
def test_every_recording_reads_as_a_plausible_human(mocap, name):
    traj = read_motion(mocap / name)
    assert traj.positions.shape == (traj.n_frames, len(traj.names), 3)
    assert traj.valid.shape == (traj.n_frames, len(traj.names)) and traj.valid.any()
    seen = traj.positions[traj.valid]
    height = np.ptp(seen[:, 2])
    assert 1.3 < height < 2.1  # metres, z up
    assert traj.units_applied and traj.axes_applied
    # z up: the top of the body is well above the floor for every frame with data
    rows = traj.valid.sum(axis=1) > 0.5 * traj.valid.shape[1]
    tops = np.nanmax(traj.positions[rows, :, 2], axis=1)
    assert np.all(tops - np.nanmin(seen[:, 2]) > 1.2)


def test_content_sniffing_for_an_unknown_extension(mocap, tmp_path):
    copy = tmp_path / "walk.data"
    copy.write_bytes((mocap / "opensim_walking2_markers.trc").read_bytes())
    assert read_motion(copy).rate == 25.0
    bvh = tmp_path / "walk.motion"
    bvh.write_bytes((mocap / "cmu_07_01_walk_iclone.bvh").read_bytes())
    assert read_motion(bvh).rate == 60.0


def test_a_file_imports_its_own_reader_only(mocap):
    script = ("import sys\nfrom retarget.reader import read_motion\n"
              f"read_motion({str(mocap / 'cmu_07_01_walk_iclone.bvh')!r})\n"
              "print(' '.join(m for m in sys.modules if m.startswith('retarget.')))")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True)
    loaded = set(result.stdout.split())
    assert "retarget.bvh" in loaded and not loaded & {"retarget.c3d", "retarget.trc"}


def test_time_window_and_rate_override(mocap):
    traj = read_motion(mocap / "vicon_pig_fullbody_walk.c3d", start=1.0, end=2.0)
    assert traj.n_frames == 101
    slow = read_motion(mocap / "vicon_pig_fullbody_walk.c3d", rate=50.0)
    assert slow.rate == 50.0 and any("overridden by the caller" in i for i in slow.issues)


def test_unknown_format_raises(tmp_path):
    junk = tmp_path / "junk.xyz"
    junk.write_text("nothing here")
    with pytest.raises(MocapFormatError, match=r"junk\.xyz: unknown motion format") as info:
        read_motion(junk)
    assert isinstance(info.value, Hoap2Error)


def test_all_gap_clip_raises(mocap, tmp_path):
    lines = (mocap / "opensim_walking2_markers.trc").read_text().splitlines()
    gaps = tmp_path / "all_gaps.trc"
    gaps.write_text("\n".join(lines[:8]))  # the first three frames are all NaN
    with pytest.raises(NoValidDataError, match=r"all_gaps\.trc: no valid sample"):
        read_motion(gaps)
