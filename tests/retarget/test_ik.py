"""retarget.ik on the real HOAP-2 model: targets made by forward kinematics of known motions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hoap2_description import (
    JOINT_NAMES,
    LOWER_LIMITS,
    UPPER_LIMITS,
    VELOCITY_LIMITS,
    home_pose,
    load_pinocchio_model,
    to_pinocchio_q,
)
from hoap2_description.poses import base_pose_on_floor
from retarget.exceptions import RetargetError
from retarget.ik import IKOptions, MarkerIK

FRAMES = ("trunk", "left_thigh", "left_shank", "left_foot_link", "left_foot", "left_foot",
          "right_thigh", "right_shank", "right_foot_link", "right_foot", "right_foot", "imu",
          "left_forearm", "right_forearm", "left_hand_link", "right_hand_link")
OFFSETS = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0.035, 0, 0.02],
                    [-0.04, 0, 0.02], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0.035, 0, 0.02],
                    [-0.04, 0, 0.02], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
                   dtype=float)
RATE = 100.0
NO_STANCE = {"stance_height": -1.0}


def _points(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(T, K, 3) world positions of the target points for canonical ``q`` (T, 25)."""
    model = load_pinocchio_model()
    data = model.createData()
    ids = [model.getFrameId(f) for f in FRAMES]
    out = np.empty((len(q), len(FRAMES), 3))
    for t in range(len(q)):
        pin.framesForwardKinematics(model, data, to_pinocchio_q(model, q[t], base[t]))
        out[t] = [data.oMf[i].act(o) for i, o in zip(ids, OFFSETS, strict=True)]
    return out


def _swinging_legs(frames: int = 150) -> tuple[np.ndarray, np.ndarray]:
    """A base-fixed leg and arm swing, well inside limits and speeds (canonical q, base)."""
    t = np.arange(frames) / RATE
    q = np.tile(home_pose(), (frames, 1))
    wave = np.sin(2 * np.pi * 0.8 * t)
    for name, amplitude in (("left_hip_pitch", 0.3), ("right_hip_pitch", -0.3),
                            ("left_knee", 0.25), ("right_knee", -0.25),
                            ("left_shoulder_pitch", 0.3), ("right_shoulder_pitch", -0.3)):
        q[:, JOINT_NAMES.index(name)] += amplitude * wave
    base = np.tile(base_pose_on_floor(home_pose()), (frames, 1))
    base[:, 2] += 0.03  # lifted: the feet never reach the floor
    return q, base


def _solve(points: np.ndarray, **options) -> object:
    ik = MarkerIK(FRAMES, OFFSETS, np.ones(len(FRAMES)), IKOptions(**options))
    return ik.solve(points, np.ones(points.shape[:2], bool), RATE, home_pose())


def test_recovers_a_known_motion():
    q, base = _swinging_legs()
    solution = _solve(_points(q, base), **NO_STANCE)
    assert np.nanmax(solution.residuals) < 1e-3  # m, robot scale
    moving = [JOINT_NAMES.index(n) for n in ("left_hip_pitch", "left_knee", "right_knee")]
    assert np.max(np.abs(solution.q[:, moving] - q[:, moving])) < np.radians(1.0)
    assert np.allclose(solution.base_pose[:, :3], base[:, :3], atol=2e-3)


def test_joint_limits_hold_and_unreachable_targets_stay_visible():
    q, base = _swinging_legs(60)
    points = _points(q, base)
    shank = FRAMES.index("left_shank")
    points[:, shank, 0] -= 0.05  # knee far behind the leg: would need a hyper-extended knee
    solution = _solve(points, **NO_STANCE)
    assert np.all(solution.q >= LOWER_LIMITS - 1e-6)
    assert np.all(solution.q <= UPPER_LIMITS + 1e-6)
    assert np.nanmedian(solution.residuals[:, shank]) > 0.01  # reported, not hidden


def test_joint_speed_limits_hold_between_frames():
    q, base = _swinging_legs(40)
    points = _points(q, base)
    points[20:, FRAMES.index("left_foot_link"), 0] += 0.08  # the ankle target jumps forward
    solution = _solve(points, **NO_STANCE)
    step = np.abs(np.diff(solution.q, axis=0))
    assert np.all(step <= VELOCITY_LIMITS / RATE + 1e-6)
    without = _solve(points, velocity_limits=False, **NO_STANCE)
    assert np.max(np.abs(np.diff(without.q, axis=0))) > np.max(VELOCITY_LIMITS) / RATE


def test_a_clip_starts_clean_after_another():
    """Speed bounds, stance locks, floor weights and the posture target of one clip do not
    carry over to the next."""
    q, base = _swinging_legs(40)
    points = _points(q, base)
    valid = np.ones(points.shape[:2], bool)
    ik = MarkerIK(FRAMES, OFFSETS, np.ones(len(FRAMES)))
    first = ik.solve(points, valid, RATE, home_pose())
    ik.solve(points[::-1] + np.array([0.05, 0.0, -0.02]), valid, RATE, home_pose())
    again = ik.solve(points, valid, RATE, home_pose())
    assert np.array_equal(again.q, first.q) and np.array_equal(again.base_pose, first.base_pose)


def test_feet_never_go_below_the_floor():
    q, base = _swinging_legs(60)
    base[:, 2] -= 0.05  # targets put the soles 2 cm below the floor
    solution = _solve(_points(q, base), **NO_STANCE)
    assert solution.corner_heights.min() > -1e-3


def test_stance_foot_is_locked_flat_and_does_not_slide():
    frames = 80
    q, base = _swinging_legs(frames)
    left_leg = [i for i, n in enumerate(JOINT_NAMES) if n.startswith("left_") and (
        "hip" in n or "knee" in n or "ankle" in n)]
    q[:, left_leg] = home_pose()[left_leg]  # the left foot stands still on the floor
    base[:, 2] -= 0.03
    points = _points(q, base)
    drift = np.linspace(0.0, 0.004, frames)  # the data's stance foot creeps 4 mm
    for name in ("left_foot", "left_foot_link"):
        for k in [i for i, f in enumerate(FRAMES) if f == name]:
            points[:, k, 0] += drift
    solution = _solve(points)
    left = solution.stance[:, 0]
    assert left.mean() > 0.5
    sole = solution.sole_positions[left, 0]
    assert np.ptp(sole[:, 0]) < 1e-3 and np.ptp(sole[:, 1]) < 1e-3  # locked, not creeping
    assert np.all(np.abs(solution.corner_heights[left, 0]) < 1e-3)  # flat on the floor


def test_missing_targets_are_dropped_and_all_missing_is_an_error():
    q, base = _swinging_legs(30)
    points = _points(q, base)
    valid = np.ones(points.shape[:2], bool)
    valid[10:20, FRAMES.index("left_shank")] = False
    points[~valid] = np.nan
    ik = MarkerIK(FRAMES, OFFSETS, np.ones(len(FRAMES)), IKOptions(**NO_STANCE))
    solution = ik.solve(points, valid, RATE, home_pose())
    assert np.isnan(solution.residuals[10:20, FRAMES.index("left_shank")]).all()
    assert np.nanmax(solution.residuals) < 2e-3
    with pytest.raises(RetargetError, match="no frame has any valid target"):
        ik.solve(points, np.zeros_like(valid), RATE, home_pose())


def test_waist_neck_and_grippers_stay_home_unless_driven():
    frames = ("trunk", "left_shank", "right_shank", "left_foot_link", "right_foot_link")
    ik = MarkerIK(frames, np.zeros((5, 3)), np.ones(5))
    assert not {"waist_pitch", "head_yaw", "head_pitch", "right_gripper",
                "left_gripper"} & set(ik.free_joints)
    ik = MarkerIK((*frames, "head"), np.zeros((6, 3)), np.ones(6))
    assert {"waist_pitch", "head_yaw", "head_pitch"} <= set(ik.free_joints)


def test_unknown_frames_and_options_are_named():
    with pytest.raises(RetargetError, match="'left_wing' is not a link"):
        MarkerIK(("trunk", "left_wing"), np.zeros((2, 3)), np.ones(2))
    with pytest.raises(RetargetError, match=r"unknown IK option.*max_iteratons"):
        IKOptions.from_kwargs(max_iteratons=3)


def _com_xy(solution) -> np.ndarray:
    model = load_pinocchio_model()
    data = model.createData()
    return np.array([pin.centerOfMass(model, data, to_pinocchio_q(model, q, b))[:2]
                     for q, b in zip(solution.q, solution.base_pose, strict=True)])


def test_balance_keeps_the_centre_of_mass_over_the_stance_foot():
    frames = 80
    q, base = _swinging_legs(frames)
    left_leg = [i for i, n in enumerate(JOINT_NAMES) if n.startswith("left_") and (
        "hip" in n or "knee" in n or "ankle" in n)]
    q[:, left_leg] = home_pose()[left_leg]
    base[:, 2] -= 0.03
    base[:, 0] -= 0.04  # the data's pelvis far behind the feet: the CoM off the soles
    points = _points(q, base)
    for k in [i for i, f in enumerate(FRAMES) if f in ("left_foot", "left_foot_link")]:
        points[:, k, 0] += 0.04
    plain, balanced = _solve(points), _solve(points, balance_weight=10.0)
    left = plain.stance[:, 0] & ~plain.stance[:, 1]
    assert left.mean() > 0.3

    def offset(solution):
        return np.linalg.norm(_com_xy(solution)[left] - solution.sole_positions[left, 0, :2],
                              axis=1).mean()

    assert offset(balanced) < 0.5 * offset(plain)


def test_pitch_level_keeps_the_soles_level_in_swing():
    q, base = _swinging_legs(60)
    for name in ("left_ankle_pitch", "right_ankle_pitch"):  # toes up and down with the swing
        q[:, JOINT_NAMES.index(name)] += 0.3 * np.sin(np.arange(60) / 10)
    points = _points(q, base)
    plain = _solve(points, **NO_STANCE)
    level = _solve(points, pitch_level_weight=1.0, **NO_STANCE)

    def tilt(solution):
        return np.ptp(solution.corner_heights, axis=2).max()

    assert tilt(plain) > 0.01 and tilt(level) < 0.3 * tilt(plain)


def test_yaw_weight_keeps_hip_and_arm_yaw_near_home():
    """Marker noise on the limbs turns the yaw joints, which the targets barely constrain."""
    q, base = _swinging_legs(60)
    points = _points(q, base)
    points[:, 1:] += np.random.default_rng(0).normal(0.0, 0.004, points[:, 1:].shape)
    yaws = [JOINT_NAMES.index(f"{side}_{joint}") for side in ("left", "right")
            for joint in ("hip_yaw", "arm_yaw")]
    plain = _solve(points, **NO_STANCE)
    held = _solve(points, yaw_weight=0.01, **NO_STANCE)

    def swing(solution):
        return np.ptp(solution.q[:, yaws], axis=0)

    assert np.all(swing(held) < 0.5 * swing(plain))
    assert np.nanmean(held.residuals) < 1.2 * np.nanmean(plain.residuals)
