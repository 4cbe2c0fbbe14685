import numpy as np

from retarget.gaps import fill_gaps, gap_runs


def test_gap_runs():
    valid = np.array([True, False, False, True, False])
    assert gap_runs(valid) == [(1, 3), (4, 5)]


def test_short_gap_filled_smoothly_long_gap_left_invalid():
    rate = 100.0
    t = np.arange(200) / rate
    truth = np.stack([np.sin(2 * t), np.cos(3 * t), t], axis=1)[:, None, :]
    points = truth.copy()
    valid = np.ones((200, 1), bool)
    valid[50:58] = False  # 0.08 s: filled
    valid[100:130] = False  # 0.30 s: left invalid
    valid[:5] = False  # at the start: nothing to interpolate from
    points[~valid] = np.nan
    filled_points, filled_valid, filled, issues = fill_gaps(("m",), points, valid, rate)
    assert filled[50:58, 0].all() and filled.sum() == 8
    assert np.max(np.abs(filled_points[50:58] - truth[50:58])) < 1e-4
    assert not filled_valid[100:130].any() and not filled_valid[:5].any()
    assert issues == ["m: 1 gap(s) <= 0.1 s filled (8 frames); 2 gap(s) left invalid "
                      "(35 frames, longest 0.30 s)"]


def test_real_opensim_clip_reports_gaps(mocap):
    from retarget.reader import read_motion

    traj = read_motion(mocap / "opensim_walking2.c3d")
    gap_lines = [i for i in traj.issues if "gap(s)" in i]
    assert len(gap_lines) == 44 and all("left invalid" in i for i in gap_lines)
