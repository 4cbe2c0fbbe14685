"""The physics predictor's model on runs of the real runner: its state estimate against the
simulator's truth, the coarse model against the fine one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.physics_model import PhysicsModel, PhysicsParameters


@pytest.fixture(scope="module")
def gap_run(reference_gait_runs):
    return reference_gait_runs("sim-gap:1", (0.6,)).runs[0]


@pytest.fixture(scope="module")
def nominal(reference_gait_runs):
    return reference_gait_runs("sim", (0.6,))


def test_state_estimate_from_a_gap_log_matches_the_simulators_truth(gap_run):
    """The gap robot reports no trunk pose: tilt, height and rates come from its sensors."""
    log, truth = gap_run.log, gap_run.truth
    assert np.isnan(log.base_pose).all()
    model = PhysicsModel()
    tilt, height, rates = [], [], []
    for row in range(60, len(log) - 1, 9):
        state = model.estimate_state(log, row)
        true = Rotation.from_quat(truth.base_pose[row, 3:])
        level = Rotation.from_euler("z", -true.as_euler("ZYX")[0]) * true
        estimated = Rotation.from_quat(state.qpos[3:7], scalar_first=True)
        tilt.append(np.degrees((estimated.inv() * level).magnitude()))
        height.append(abs(state.qpos[2] - truth.base_pose[row, 2]))
        rates.append(np.abs(state.qvel[model.joint_dofs] - gap_run.dq[row]).max())
    assert np.mean(tilt) < 1.5 and np.max(tilt) < 5.0
    assert np.mean(height) < 0.003
    assert np.median(rates) < 0.1  # rad/s; the joints' peak rates are ~0.7


def test_coarse_model_agrees_with_the_fine_one(nominal):
    run = nominal.runs[0]
    log, start = run.log, run.log.metadata["cycle_start"]
    length = run.log.metadata["cycle_length"]
    coarse, fine = PhysicsModel(coarse=True), PhysicsModel(coarse=False)
    assert coarse.physics_dt == 0.005 and fine.physics_dt == 0.001
    differences, signals = [], []
    for begin in range(start, len(log) - length + 1, length):
        commands = log.q_cmd[begin:begin + length]
        difference = coarse.replay(log, begin - 1, commands)[0] - fine.replay(
            log, begin - 1, commands)[0]
        differences.append(np.sqrt(np.mean(difference[0] ** 2, axis=0)))
        signals.append(np.sqrt(np.mean(log.gyro[begin:begin + length] ** 2, axis=0)))
    assert np.all(np.mean(differences, axis=0) < 0.35 * np.mean(signals, axis=0))


def test_parameters_change_a_copy_of_the_model():
    model = PhysicsModel()
    changed = model.with_parameters(PhysicsParameters(friction=0.5, stiffness_scale=0.5,
                                                      mass_scale=1.2))
    assert np.allclose(changed.actuator_gainprm[:, 0], 150.0)
    assert np.allclose(changed.body_mass, model.nominal.body_mass * 1.2)
    assert np.allclose(model.nominal.actuator_gainprm[:, 0], 300.0)
