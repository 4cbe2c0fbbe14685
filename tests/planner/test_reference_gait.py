"""The reference gait: valid trajectory, soles planted in stance (checked with Pinocchio's forward
kinematics, independent of placo), the parameter guards, and a short walk in MuJoCo."""

from __future__ import annotations

import numpy as np
import pinocchio
import pytest

from hoap2_description import (
    JOINT_NAMES,
    LOWER_LIMITS,
    SOLE_FRAMES,
    UPPER_LIMITS,
    URDF_PATH,
    VELOCITY_LIMITS,
    home_pose,
    load_pinocchio_model,
    to_pinocchio_q,
)
from planner.exceptions import GaitError
from planner.gait_cli import walk
from planner.reference_gait import GaitParameters, generate_reference_gait

SHORT = GaitParameters(n_steps=4)
CONTACT_HEIGHT = 1e-4  # m: a sole this close to the floor is standing on it


@pytest.fixture(scope="module")
def gait():
    return generate_reference_gait()


@pytest.fixture(scope="module")
def sole_poses(gait):
    """{side: ((T, 3) positions m, (T, 3) z axes)} of each sole, by Pinocchio FK."""
    model = load_pinocchio_model()
    data = model.createData()
    frames = {side: model.getFrameId(name) for side, name in SOLE_FRAMES.items()}
    out = {side: (np.empty((gait.n_frames, 3)), np.empty((gait.n_frames, 3))) for side in frames}
    for k in range(gait.n_frames):
        pinocchio.framesForwardKinematics(model, data,
                                          to_pinocchio_q(model, gait.q[k], gait.base_pose[k]))
        for side, frame in frames.items():
            out[side][0][k] = data.oMf[frame].translation
            out[side][1][k] = data.oMf[frame].rotation[:, 2]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2], strict=True))


def test_sole_frames_sit_at_the_centre_of_the_sole_plates():
    """placo centres the ZMP support polygon on the sole frame: that must be the plate centre
    (11 mm ahead of the ankle), on the plate's bottom face."""
    model = pinocchio.buildModelFromUrdf(str(URDF_PATH))
    collisions = pinocchio.buildGeomFromUrdf(model, str(URDF_PATH),
                                             pinocchio.GeometryType.COLLISION)
    data = model.createData()
    pinocchio.framesForwardKinematics(model, data, pinocchio.neutral(model))
    for frame in SOLE_FRAMES.values():
        sole = data.oMf[model.getFrameId(frame)]
        plate = next(g for g in collisions.geometryObjects
                     if model.frames[g.parentFrame].name == f"{frame}_link")
        centre = data.oMf[plate.parentFrame] * plate.placement
        np.testing.assert_allclose(sole.translation[:2], centre.translation[:2], atol=1e-9)
        bottom = centre.translation[2] - plate.geometry.halfSide[2]
        assert sole.translation[2] == pytest.approx(bottom, abs=1e-9)


def test_trajectory_is_complete_and_within_joint_limits(gait):
    assert gait.joint_names == JOINT_NAMES
    assert gait.rate == 100.0
    assert np.all(gait.q >= LOWER_LIMITS - 1e-9) and np.all(gait.q <= UPPER_LIMITS + 1e-9)
    speed = np.abs(np.diff(gait.q, axis=0)) * gait.rate
    assert np.all(speed < VELOCITY_LIMITS)
    assert gait.metadata["peak_joint_speed"] == pytest.approx(speed.max())


def test_starts_and_ends_standing_in_the_home_pose(gait):
    np.testing.assert_allclose(gait.q[0], home_pose())
    np.testing.assert_allclose(gait.q[-1], home_pose())
    still = [JOINT_NAMES.index(n) for n in ("waist_pitch", "head_yaw", "left_shoulder_pitch")]
    np.testing.assert_allclose(gait.q[:, still], np.tile(home_pose()[still], (gait.n_frames, 1)))


def test_metadata_records_parameters_and_versions(gait):
    assert gait.metadata["parameters"]["n_steps"] == 20
    assert gait.metadata["software_versions"]["placo"] == "0.10.2"
    assert gait.metadata["forward_steps"] == 19
    assert gait.metadata["planned_distance"] == pytest.approx(0.76)


def test_soles_stay_planted_in_stance_and_lift_in_swing(gait, sole_poses):
    stance = {side: pos[:, 2] < CONTACT_HEIGHT for side, (pos, _) in sole_poses.items()}
    assert np.all(stance["left"] | stance["right"]), "a frame with both soles in the air"
    for side, (position, z_axis) in sole_poses.items():
        assert position[:, 2].min() > -CONTACT_HEIGHT, f"{side} sole below the floor"
        runs = _runs(stance[side])
        # 20 steps alternate from the left: each sole lifts 10 times, so 11 stance phases.
        assert len(runs) == 11, side
        for start, stop in runs:
            drift = np.ptp(position[start:stop, :2], axis=0)
            assert drift.max() < 2e-4, f"{side} sole slides {drift} m in stance at {start}"
            assert np.all(z_axis[start:stop, 2] > np.cos(1e-3)), f"{side} sole not flat"
        swing_peaks = [position[a:b, 2].max() for a, b in _runs(~stance[side])]
        np.testing.assert_allclose(swing_peaks, 0.02, atol=2e-3)
    forward = sole_poses["left"][0][-1, 0] - sole_poses["left"][0][0, 0]
    assert forward == pytest.approx(0.76, abs=1e-3)
    assert sole_poses["left"][0][0, 1] - sole_poses["right"][0][0, 1] == pytest.approx(0.078)


def test_foot_width_must_leave_the_planners_margin():
    with pytest.raises(GaitError, match="foot_width"):
        GaitParameters(foot_width=0.062)


@pytest.mark.parametrize("field, value", [("n_steps", 1), ("com_height", -0.2),
                                          ("single_support_duration", float("nan"))])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(GaitError, match=field):
        GaitParameters(**{field: value})


def test_a_gait_the_ik_must_clip_raises():
    with pytest.raises(GaitError, match="speed limit"):
        generate_reference_gait(GaitParameters(n_steps=4, step_length=0.08))


def test_short_gait_walks_in_the_simulation():
    trajectory, log, report = walk(SHORT)
    assert not report.fell
    assert report.steps == 4
    assert report.distance == pytest.approx(trajectory.metadata["planned_distance"], rel=0.2)
    assert abs(report.yaw_drift_deg) < 5
    assert abs(report.lateral_drift) < 0.02
    assert len(log) == trajectory.n_frames
