"""retarget.ik_step on the real HOAP-2 model: the compiled step against Pinocchio and finite
differences."""

from __future__ import annotations

import os
import time

import numpy as np
import pinocchio as pin
import pytest

from hoap2_description import JOINT_NAMES, home_pose, load_pinocchio_model, to_pinocchio_q
from hoap2_description.models import URDF_PATH
from hoap2_description.poses import SIDES, SOLE_FRAMES, base_pose_on_floor
from retarget import ik_step
from retarget.ik_step import SOLE_CORNERS, IKStep

FRAMES = ("trunk", "left_shank", "left_foot", "right_foot_link", "right_foot", "head",
          "left_hand_link")
FREE = tuple(n for n in JOINT_NAMES if n not in ("left_gripper", "right_gripper"))
RNG = np.random.default_rng(3)


@pytest.fixture(scope="module")
def model():
    return load_pinocchio_model()


@pytest.fixture(scope="module")
def step(model):
    return IKStep(model, FRAMES, FREE, URDF_PATH.read_text())


def _pose(model) -> np.ndarray:
    """A bent, turned, lifted (nq,) configuration."""
    q = home_pose() + RNG.uniform(-0.2, 0.2, len(JOINT_NAMES))
    base = base_pose_on_floor(home_pose())
    base[2] += 0.01
    turn = pin.Quaternion(pin.rpy.rpyToMatrix(0.05, -0.04, 0.3))
    base[3:] = turn.coeffs()
    return to_pinocchio_q(model, q, base)


def _parameters(step: IKStep, model, q: np.ndarray) -> None:
    """Every term on, with weights and targets near the pose (bounds wide: no bound active)."""
    p = step.parameters
    p.vector[:] = 0.0
    step.q[:] = q
    step.measure()
    p.target_offsets[:] = RNG.uniform(-0.02, 0.02, p.target_offsets.shape)
    p.target_positions[:] = step.points + RNG.uniform(-0.03, 0.03, step.points.shape)
    p.target_weights[:] = RNG.uniform(0.5, 2.0, len(FRAMES))
    p.limits_lower[:], p.limits_upper[:] = -10.0, 10.0
    p.reach[:] = np.inf
    free = [model.joints[model.getJointId(n)].idx_q for n in FREE]
    p.history[0] = 2
    p.previous[:] = q
    p.previous[free] += 0.01
    p.before[:] = q
    p.before[free] -= 0.01
    p.posture_weight[0] = 0.3
    p.yaw_home[:] = q[free] + 0.05
    p.yaw_weights[:] = RNG.uniform(0.0, 0.2, len(FREE))
    p.level_weight[0], p.pitch_level_weight[0] = 0.2, 0.1
    p.stance_weights[:] = [3.0, 0.0]
    p.stance_positions[:] = step.soles[:, :3] + 0.004
    p.stance_rotations[:] = pin.rpy.rpyToMatrix(0.02, 0.03, 0.25)
    for s in range(2):  # the sole's forward axis, turned and tilted
        p.level_forward[s] = pin.rpy.rpyToMatrix(0.0, 0.1, 0.2 + s) @ step.soles[s, 3::3]
    p.floor_weights[:] = [[1.0, 0.0, 2.0, 0.0], [0.0, 0.5, 0.0, 0.0]]
    p.com_target[:] = [0.01, -0.02]
    p.balance_weight[0] = 0.7
    p.damping[0] = 1e-3


def _position_rows(model, data, q: np.ndarray, step: IKStep) -> np.ndarray:
    """The weighted residual rows of the step's least squares but the orientation ones."""
    p = step.parameters
    pin.framesForwardKinematics(model, data, q)
    rows = []
    for k, frame in enumerate(FRAMES):
        point = data.oMf[model.getFrameId(frame)].act(p.target_offsets[k])
        rows.extend(np.sqrt(p.target_weights[k]) * (point - p.target_positions[k]))
    for s, side in enumerate(SIDES):
        pose = data.oMf[model.getFrameId(SOLE_FRAMES[side])]
        rows.extend(np.sqrt(p.stance_weights[s]) * (pose.translation - p.stance_positions[s]))
        for c, corner in enumerate(SOLE_CORNERS):
            rows.append(np.sqrt(p.floor_weights[s, c]) * pose.act(corner)[2])
    com = pin.centerOfMass(model, data, q)
    rows.extend(np.sqrt(p.balance_weight[0]) * (com[:2] - p.com_target))
    return np.array(rows)


def _sole_rotations(model, data, q: np.ndarray) -> list[np.ndarray]:
    pin.framesForwardKinematics(model, data, q)
    return [data.oMf[model.getFrameId(SOLE_FRAMES[side])].rotation.copy() for side in SIDES]


def _level_targets(forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A sole's level targets from its forward axis: heading and pitch without roll (columns
    forward, across, up), and heading alone."""
    across = np.cross([0.0, 0.0, 1.0], forward)
    across /= np.linalg.norm(across)
    heading = np.cross(across, [0.0, 0.0, 1.0])
    return (np.column_stack([forward, across, np.cross(forward, across)]),
            np.column_stack([heading, across, [0.0, 0.0, 1.0]]))


def _orientation_rows(step: IKStep, rotations, angular) -> tuple[np.ndarray, np.ndarray]:
    """Residual (errors toward the targets, negated) and Jacobian rows of the level and lock
    tasks, from the soles' rotations and (3, n) world angular Jacobians."""
    p = step.parameters
    values, rows = [], []
    for s in range(2):
        level, pitch_level = _level_targets(p.level_forward[s])
        for weight, target, axis in ((p.level_weight[0], level, 0),
                                     (p.pitch_level_weight[0], pitch_level, 1)):
            error = target.T @ pin.log3(target @ rotations[s].T)
            values.append(-np.sqrt(weight) * error[axis])
            rows.append(np.sqrt(weight) * (target.T @ angular[s])[axis])
        locked = np.sqrt(p.stance_weights[s])
        values.extend(-locked * pin.log3(p.stance_rotations[s] @ rotations[s].T))
        rows.extend(locked * angular[s])
    return np.array(values), np.array(rows)


def test_measured_points_soles_and_corners_match_pinocchio(model, step):
    data = model.createData()
    q = _pose(model)
    _parameters(step, model, q)
    step.measure()
    assert np.array_equal(step.q, q)  # measuring does not move
    pin.framesForwardKinematics(model, data, q)
    for k, frame in enumerate(FRAMES):
        expected = data.oMf[model.getFrameId(frame)].act(step.parameters.target_offsets[k])
        assert np.allclose(step.points[k], expected, atol=1e-12)
    for s, side in enumerate(SIDES):
        pose = data.oMf[model.getFrameId(SOLE_FRAMES[side])]
        assert np.allclose(step.soles[s, :3], pose.translation, atol=1e-12)
        assert np.allclose(step.soles[s, 3:].reshape(3, 3), pose.rotation, atol=1e-12)
        assert np.allclose(step.corners[s], [(pose.act(c))[2] for c in SOLE_CORNERS],
                           atol=1e-12)


def test_step_is_the_gauss_newton_step_of_finite_difference_jacobians(model, step):
    """The compiled Jacobians (through the step they make) against central differences: of the
    residuals, and of the soles' rotations (angular velocity) for the orientation rows."""
    data = model.createData()
    q = _pose(model)
    _parameters(step, model, q)
    v_index = [0, 1, 2, 3, 4, 5] + [model.joints[model.getJointId(n)].idx_v for n in FREE]
    q_index = [model.joints[model.getJointId(n)].idx_q for n in FREE]
    epsilon = 1e-6
    positions = np.empty((len(_position_rows(model, data, q, step)), len(v_index)))
    angular = np.empty((2, 3, len(v_index)))
    for column, v in enumerate(v_index):
        tangent = np.zeros(model.nv)
        tangent[v] = epsilon
        ahead, behind = pin.integrate(model, q, tangent), pin.integrate(model, q, -tangent)
        positions[:, column] = (_position_rows(model, data, ahead, step)
                                - _position_rows(model, data, behind, step)) / (2 * epsilon)
        for s, (after, before) in enumerate(zip(_sole_rotations(model, data, ahead),
                                                _sole_rotations(model, data, behind),
                                                strict=True)):
            angular[s, :, column] = pin.log3(after @ before.T) / (2 * epsilon)
    turned, turned_rows = _orientation_rows(step, _sole_rotations(model, data, q), angular)
    residual = np.r_[_position_rows(model, data, q, step), turned]
    jacobian = np.vstack([positions, turned_rows])
    p = step.parameters
    free = q[q_index]
    posture = np.clip(2 * p.previous[q_index] - p.before[q_index], p.limits_lower,
                      p.limits_upper)
    diagonal = np.r_[np.zeros(6), p.posture_weight[0] + p.yaw_weights] + p.damping[0]
    hessian = jacobian.T @ jacobian + np.diag(diagonal)
    gradient = jacobian.T @ residual + np.r_[
        np.zeros(6), p.posture_weight[0] * (free - posture) + p.yaw_weights * (free - p.yaw_home)]
    expected = -np.linalg.solve(hessian, gradient)
    step()
    taken = pin.difference(model, q, step.q)
    assert np.allclose(taken[v_index], expected, atol=1e-7, rtol=1e-5)
    others = np.setdiff1d(np.arange(model.nv), v_index)
    assert np.all(taken[others] == 0.0)  # the joints that are not free stay
    assert step.status[0] == pytest.approx(np.abs(expected).max(), rel=1e-5)


def test_step_keeps_the_joint_and_speed_bounds(model, step):
    q = _pose(model)
    _parameters(step, model, q)
    p = step.parameters
    p.target_positions[:] += [0.3, -0.2, 0.4]  # far away: the bounds must hold the joints
    free = [model.joints[model.getJointId(n)].idx_q for n in FREE]
    p.previous[:] = q
    p.reach[:] = 0.01
    p.limits_lower[:] = q[free] - 0.02
    p.limits_upper[:] = q[free] + 0.005
    for _ in range(5):
        step()
        moved = step.q[free] - q[free]
        assert np.all(moved <= 0.005 + 1e-9) and np.all(moved >= -0.01 - 1e-9)
    assert np.isclose(moved.max(), 0.005, atol=1e-9)  # the targets push up to the bounds


def test_floor_weight_of_a_corner_below_the_floor_is_reported(model, step):
    q = _pose(model)
    _parameters(step, model, q)
    p = step.parameters
    p.floor_weights[:] = 0.0
    p.floor_weights[0, 0] = 5.0  # already pushed: keeps its weight
    p.floor_weight[0] = 100.0
    p.stance_weights[:] = 0.0
    step.q[2] -= 0.05  # the robot and its targets 5 cm down: every corner below the floor
    p.target_positions[:, 2] -= 0.05
    step()
    assert step.corners.max() < 0 and step.status[1] == 1.0
    assert step.floor_weights[0, 0] == 5.0
    assert np.all(step.floor_weights.ravel()[1:] == 100.0)
    p.floor_weights[:] = step.floor_weights
    step()
    assert step.status[1] == 0.0  # none newly below


def test_virtual_machine_without_a_compiler_gives_the_same_step(model, step, tmp_path,
                                                               monkeypatch):
    monkeypatch.setenv(ik_step.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(ik_step.shutil, "which", lambda name: None)
    interpreted = IKStep(model, FRAMES, FREE, URDF_PATH.read_text())
    assert not list(tmp_path.iterdir())  # nothing compiled, nothing cached
    q = _pose(model)
    _parameters(step, model, q)
    interpreted.q[:] = q
    interpreted.parameters.vector[:] = step.parameters.vector
    for solver in (step, interpreted):
        solver()
    assert np.allclose(interpreted.q, step.q, atol=1e-12)
    assert np.allclose(interpreted.points, step.points, atol=1e-12)
    assert np.array_equal(interpreted.status, step.status)


def test_compiled_step_is_cached_and_reused(model, step, monkeypatch):
    cached = sorted(ik_step.cache_dir().glob("*.so"))
    assert cached  # the fixture's step was compiled (or found) there

    def no_compiling(self, library):
        raise AssertionError(f"compiled again: {library}")

    monkeypatch.setattr(IKStep, "_compile", no_compiling)
    IKStep(model, FRAMES, FREE, URDF_PATH.read_text())


def test_compiling_deletes_the_cache_entries_unused_for_a_month(model, tmp_path, monkeypatch):
    stale, recent = tmp_path / "stale.so", tmp_path / "recent.so"
    for entry, age_s in ((stale, ik_step.CACHE_MAX_AGE_S + 3600), (recent, 3600)):
        entry.write_bytes(b"an old version's step")
        os.utime(entry, (time.time() - age_s,) * 2)
    monkeypatch.setenv(ik_step.CACHE_ENV, str(tmp_path))
    IKStep(model, FRAMES, FREE, URDF_PATH.read_text())
    assert not stale.exists() and recent.exists()
    assert len(list(tmp_path.glob("*.so"))) == 2  # the recent one and the new one


def test_a_damaged_cache_entry_is_built_again(model, step, tmp_path, monkeypatch):
    damaged = []
    for library in ik_step.cache_dir().glob("*.so"):  # the fixture's library among them
        (tmp_path / library.name).write_bytes(b"not a library")
        damaged.append(tmp_path / library.name)
    monkeypatch.setenv(ik_step.CACHE_ENV, str(tmp_path))
    rebuilt = IKStep(model, FRAMES, FREE, URDF_PATH.read_text())
    assert any(path.read_bytes() != b"not a library" for path in damaged)
    q = _pose(model)
    _parameters(step, model, q)
    rebuilt.q[:] = q
    rebuilt.parameters.vector[:] = step.parameters.vector
    step()
    rebuilt()
    assert np.array_equal(rebuilt.q, step.q)
