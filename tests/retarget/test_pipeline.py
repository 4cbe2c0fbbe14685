"""retarget_file on every real recording in ../shared (each retargeted once per module).

The figures asked of the retargeting stage: lower-body marker RMS <= 30 mm (human scale), no
joint outside its limits, stance-foot sliding <= 10 mm/s and floor penetration <= 2 mm (robot
scale), peak knee flexion in swing within the human 40-70 degrees — or, where the file carries
the subject's own joint centres (OpenSim's LHJC/LKJC/LAJC), within a few degrees of the
subject's own knee flexion (the OpenSim subject bends to 73 degrees). Every recording passes the
plausibility gate; files edited to be implausible (read upside down, no leg marker) are refused
unless accepted.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hoap2_description import LOWER_LIMITS, UPPER_LIMITS, JointTrajectory
from hoap2_description.fileio import software_versions
from retarget import retarget_file
from retarget.exceptions import ImplausibleRetargetError, MissingMarkersError
from retarget.reader import read_motion

from .conftest import RECORDINGS

KNEE_TOLERANCE_DEG = 4.0


def subject_knee_peak_deg(path) -> float | None:
    """The subject's own largest knee flexion, degrees, from the file's hip, knee and ankle joint
    centres ({L,R}{H,K,A}JC), or None when the file has none."""
    motion = read_motion(path)
    names = list(motion.names)
    peaks = []
    for side in "LR":
        centres = [f"{side}{joint}JC" for joint in "HKA"]
        if not set(centres) <= set(names):
            return None
        columns = [names.index(c) for c in centres]
        valid = np.all(motion.valid[:, columns], axis=1)
        hip, knee, ankle = (motion.positions[valid, c] for c in columns)
        thigh, shank = knee - hip, ankle - knee
        cos = np.sum(thigh * shank, axis=1) / (np.linalg.norm(thigh, axis=1)
                                               * np.linalg.norm(shank, axis=1))
        peaks.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max())
    return float(max(peaks))


@pytest.fixture(scope="module")
def runs(mocap):
    return {name: retarget_file(mocap / name) for name in RECORDINGS}


@pytest.mark.parametrize("name", RECORDINGS)
def test_lower_body_marker_rms_at_most_30_mm(runs, name):
    assert runs[name][1].lower_body_rms_mm <= 30.0


@pytest.mark.parametrize("name", RECORDINGS)
def test_robot_constraints_hold(runs, name):
    trajectory, report = runs[name]
    q = trajectory.full()
    assert np.all(q >= LOWER_LIMITS - 1e-9) and np.all(q <= UPPER_LIMITS + 1e-9)
    assert report.max_sliding_mm_s <= 10.0
    assert report.floor_penetration_mm <= 2.0
    assert min(report.stance_share.values()) > 0.1  # stance was found on both feet


@pytest.mark.parametrize("name", RECORDINGS)
def test_knee_flexion_in_swing_is_human(runs, name, mocap):
    peaks = [p for side in runs[name][1].swing_knee_deg.values() for p in side]
    assert peaks, "no complete swing phase found"
    subject = subject_knee_peak_deg(mocap / name)
    if subject is None:
        assert 40.0 <= np.median(peaks) <= 70.0
    else:
        assert 40.0 <= np.median(peaks) <= subject + KNEE_TOLERANCE_DEG
        assert max(peaks) >= subject - KNEE_TOLERANCE_DEG


@pytest.mark.parametrize("name", RECORDINGS)
def test_output_records_its_provenance_and_round_trips(runs, name, tmp_path):
    trajectory, report = runs[name]
    assert trajectory.q.shape == (report.frames, 25)
    assert trajectory.marker_residuals.shape == (report.frames, len(report.markers))
    meta = trajectory.metadata
    assert meta["quality"]["lower_body_rms_mm"] == report.lower_body_rms_mm
    assert {"ik_options", "software", "reader", "scaling", "foot_calibration"} <= set(meta)
    assert meta["quality"]["software_versions"] == meta["software"] == software_versions()
    again = JointTrajectory.load(trajectory.save(tmp_path / "walk.npz"))
    assert np.array_equal(again.q, trajectory.q) and again.metadata["source"] == meta["source"]


def test_ik_options_are_passed_through_and_checked(mocap):
    trajectory, _ = retarget_file(mocap / "opensim_walking2_markers.trc", max_iterations=2)
    assert trajectory.metadata["ik_options"]["max_iterations"] == 2
    with pytest.raises(Exception, match="unknown IK option"):
        retarget_file(mocap / "opensim_walking2_markers.trc", max_iteration=2)


@pytest.mark.parametrize("name", RECORDINGS)
def test_every_recording_passes_the_gate(runs, name):
    trajectory, report = runs[name]
    assert report.verdict.plausible, report.verdict.summary()
    assert trajectory.metadata["quality"]["verdict"] == {"plausible": True, "reasons": []}
    assert trajectory.metadata["accept_implausible"] is False


def test_an_upside_down_file_is_refused_naming_the_rules_and_the_override(upside_down_c3d):
    with pytest.raises(ImplausibleRetargetError) as refused:
        retarget_file(upside_down_c3d)
    message = str(refused.value)
    assert message.startswith(f"{upside_down_c3d}: refused as implausible")
    assert "--accept-implausible" in message and "accept_implausible=True" in message
    reasons = refused.value.report.verdict.reasons
    assert len(reasons) == 3 and reasons[0].startswith("the pelvis is")
    assert reasons[1].startswith("lower-body RMS") and reasons[2].startswith("leg joint(s)")
    assert refused.value.report.pelvis_over_ankles_m < -0.1  # robot scale, m
    assert refused.value.report.lower_body_rms_mm > 60.0
    assert "ankle_roll" in reasons[2]
    again = pickle.loads(pickle.dumps(refused.value))  # crosses the CLI's process pool
    assert str(again) == message and again.report.source == refused.value.report.source


def test_a_file_without_leg_markers_matches_no_preset_and_is_refused_when_forced(legless_c3d):
    with pytest.raises(MissingMarkersError, match="a leg on each side"):
        retarget_file(legless_c3d)
    with pytest.raises(ImplausibleRetargetError, match="no leg target was tracked"):
        retarget_file(legless_c3d, markerset="vicon_pig")


def test_accept_implausible_returns_the_result_with_its_verdict(upside_down_c3d):
    trajectory, report = retarget_file(upside_down_c3d, accept_implausible=True)
    assert not report.verdict.plausible and trajectory.metadata["accept_implausible"] is True
    recorded = trajectory.metadata["quality"]["verdict"]
    assert recorded == {"plausible": False, "reasons": list(report.verdict.reasons)}
