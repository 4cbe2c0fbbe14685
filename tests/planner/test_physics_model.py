"""The physics predictor's model on runs of the real runner: its state estimate against the
simulator's truth, the gyro's bias, the centre-of-mass offset, the coarse model against the fine
one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import planner.physics_model as physics_model
from hoap2_description.poses import home_pose
from hoap2_description.sensors import FOOT_SENSOR_NAMES
from planner.physics_model import (
    PhysicsModel,
    PhysicsParameters,
    centre_of_mass_in_trunk,
    pad_depths,
    stance_rows,
    torso_attitudes,
)
from sim.model import PAD_RADIUS, pad_name
from sim.simulation import Simulation


@pytest.fixture(scope="module")
def gap_run(reference_gait_runs):
    return reference_gait_runs("sim-gap:1", (0.6,)).runs[0]


@pytest.fixture(scope="module")
def nominal(reference_gait_runs):
    return reference_gait_runs("sim", (0.6,))


def estimate_errors(gap_run, model: PhysicsModel):
    """(R,) trunk tilt errors, degrees, (R,) height errors, m, and (R,) worst joint-rate
    errors, rad/s, of the state estimated every 9th row of the cycle part."""
    log, truth = gap_run.log, gap_run.truth
    tilt, height, rates = [], [], []
    for row in range(60, len(log) - 1, 9):
        state = model.estimate_state(log, row)
        true = Rotation.from_quat(truth.base_pose[row, 3:])
        level = Rotation.from_euler("z", -true.as_euler("ZYX")[0]) * true
        estimated = Rotation.from_quat(state.qpos[3:7], scalar_first=True)
        tilt.append(np.degrees((estimated.inv() * level).magnitude()))
        height.append(abs(state.qpos[2] - truth.base_pose[row, 2]))
        rates.append(np.abs(state.qvel[model.joint_dofs] - gap_run.dq[row]).max())
    return np.array(tilt), np.array(height), np.array(rates)


def test_state_estimate_from_a_gap_log_matches_the_simulators_truth(gap_run):
    """The gap robot reports no trunk pose: tilt, height and rates come from its sensors."""
    assert np.isnan(gap_run.log.base_pose).all()
    tilt, height, rates = estimate_errors(gap_run, PhysicsModel())
    assert np.mean(tilt) < 0.6 and np.max(tilt) < 3.0
    assert np.mean(height) < 0.0005
    assert np.median(rates) < 0.1  # rad/s; the joints' peak rates are ~0.7


def test_the_loaded_pads_depth_in_the_floor_is_what_makes_the_tilt_right(gap_run, monkeypatch):
    tilt, height, _ = estimate_errors(gap_run, PhysicsModel())
    monkeypatch.setattr(physics_model, "PAD_DEPTH_BY_FRICTION",
                        physics_model.PAD_DEPTH_BY_FRICTION * [1.0, 0.0, 0.0])
    flat_tilt, flat_height, _ = estimate_errors(gap_run, PhysicsModel())
    assert np.mean(flat_tilt) > 1.3 * np.mean(tilt)
    assert np.mean(flat_height) > 2 * np.mean(height)


@pytest.mark.parametrize("friction", [0.5, 1.0])
def test_pad_depths_are_the_simulated_pads_depths(friction):
    """Standing at home on the robot's own 1 ms model, each loaded pad sinks as deep as
    ``pad_depths`` says for its load at that floor friction (softer as the friction grows)."""
    simulation = Simulation(friction=friction)
    frame = simulation.reset(home_pose(), settle=1.0)
    pads = [simulation.model.geom(pad_name(s)).id for s in FOOT_SENSOR_NAMES]
    sunk = PAD_RADIUS - simulation.data.geom_xpos[pads][:, 2]
    assert np.all(frame.foot_forces > 1.0)
    assert np.allclose(pad_depths(frame.foot_forces, friction), sunk, atol=0.00015)
    assert pad_depths([30.0], 1.0)[0] > 2 * pad_depths([30.0], 0.5)[0]


def test_the_gyros_bias_is_taken_from_the_opening_stance(gap_run):
    log = gap_run.log
    rows = stance_rows(log)
    assert len(rows) >= physics_model.STANCE_LEAST_ROWS
    assert rows[-1] < log.metadata["cycle_start"]
    assert np.all(log.q_cmd[rows] == log.q_cmd[0])
    bias = np.array([0.02, -0.015, 0.01])  # rad/s, within the gap's U(±0.02)
    biased = dataclasses.replace(log, gyro=log.gyro + bias)
    model = PhysicsModel()
    assert np.allclose(model.gyro_bias(biased) - model.gyro_bias(log), bias, atol=1e-12)
    corrected = Rotation.from_quat(torso_attitudes(biased, model.gyro_bias(biased)))
    plain = Rotation.from_quat(torso_attitudes(log, model.gyro_bias(log)))
    uncorrected = Rotation.from_quat(torso_attitudes(biased))
    cycle = slice(log.metadata["cycle_start"], None)
    drift = np.degrees((uncorrected[cycle].inv() * plain[cycle]).magnitude())
    assert np.max(np.degrees((corrected[cycle].inv() * plain[cycle]).magnitude())) < 0.01
    assert np.mean(drift) > 1.0  # the bias integrated over the filter's 2 s


def test_the_centre_of_mass_offset_moves_the_whole_bodys_centre_of_mass():
    model = PhysicsModel()
    moved = model.with_parameters(PhysicsParameters(com_offset_x=0.002, com_offset_y=-0.001,
                                                    mass_scale=1.1))
    posture = np.zeros(len(model.joint_dofs))
    shift = centre_of_mass_in_trunk(moved, posture) - centre_of_mass_in_trunk(model.nominal,
                                                                              posture)
    assert np.allclose(shift, [0.002, -0.001, 0.0], atol=1e-9)
    assert np.allclose(model.nominal.body_ipos, model.with_parameters(
        PhysicsParameters()).body_ipos)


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
