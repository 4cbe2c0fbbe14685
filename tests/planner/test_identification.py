"""Identification recovers a known perturbation of the model from a log of the real runner."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.config import LearningConfig
from planner.identification import (
    IdentificationOptions,
    Identifier,
    centre_of_mass_offset,
    windows_of,
)
from planner.physics_model import PhysicsModel, centre_of_mass_in_trunk
from planner.pipeline import load_motion, prepare_motion
from planner.runner import Runner, scale_coords
from sim.gap import RobotGap
from sim.model import build_model
from sim.robots import SimulatedRobots

PERTURBED = {"friction_scale": 0.5, "stiffness_scale": 0.6, "delay_periods": 1}


@pytest.fixture(scope="module")
def perturbed_logs():
    """Two runs of the reference gait (scales 0.8 and 0.6, no balance filter, 3 cycles) on a
    robot that is the model with its friction, servo stiffness and delay changed."""
    gap = dataclasses.replace(RobotGap.nominal(), **PERTURBED)
    config = LearningConfig(balance=False, cycles_per_episode=3)
    runner = Runner(config, 0.01, SimulatedRobots(gap, kp=config.kp, kv=config.kv,
                                                  settle=config.settle))
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, None, 0.01, description)
    logs = []
    for index, scale in enumerate((0.8, 0.6)):
        targets = runner.coords_targets(setup.subspace.scaled(scale),
                                        scale_coords(setup.initial_coords, scale))
        logs.append(runner.run(targets, index=index).log)
    return logs


def test_identification_recovers_friction_stiffness_and_delay(perturbed_logs):
    model = PhysicsModel(coarse=False)
    result = Identifier(model, IdentificationOptions()).identify(perturbed_logs)
    fitted = result.parameters
    # from the nominal 1.0 at least half the way to the robot's 0.5: the state estimate's pad
    # depths depend on the friction (planner.physics_model.pad_depths), and with them the
    # windows' starts (0.50 with the pads put on the floor, 0.73 with their depths;
    # docs/experiments/2026-12-17-predictor-pitch.md)
    assert fitted.friction == pytest.approx(PERTURBED["friction_scale"], abs=0.25)
    # a delay is found, but one period more or less is mimicked by a stiffer or softer servo
    # over these windows (docs/experiments/2026-12-17-physics-predictor.md)
    assert fitted.delay_periods in (1, 2)
    assert result.cost_by_delay[0] > min(result.cost_by_delay.values())
    # from the nominal 1.0 most of the way to the robot's 0.6 (0.62–0.79 with the variants of
    # the state estimate measured; the delay's ambiguity shows here)
    assert fitted.stiffness_scale == pytest.approx(PERTURBED["stiffness_scale"], abs=0.2)
    assert result.cost < 0.8 * result.nominal_cost
    assert model.parameters == fitted


def test_windows_spread_over_the_cycles_and_bad_logs_are_refused(perturbed_logs):
    options = IdentificationOptions(window=40, max_windows=5)
    windows = windows_of(perturbed_logs, options)
    assert len(windows) == 5
    for log, start in windows:
        assert log.metadata["cycle_start"] <= start <= len(log) - options.window - 1
    from planner.exceptions import LearningError
    with pytest.raises(LearningError, match="rows to identify"):
        windows_of([perturbed_logs[0]], IdentificationOptions(window=10_000))


def test_centre_of_mass_offset_is_the_gap_robots(reference_gait_runs):
    """sim-gap:1's links' masses and centres of mass move its centre of mass by about 2 mm; the
    stance's centre of pressure finds it (the truth is the evaluator's, not the fit's)."""
    recorded = reference_gait_runs("sim-gap:1", (0.6,))
    log = recorded.runs[0].log
    gap = recorded.runner.robot_factory.gap
    truth = (centre_of_mass_in_trunk(build_model(gap=gap), log.q[0])
             - centre_of_mass_in_trunk(build_model(), log.q[0]))[:2]
    assert np.linalg.norm(truth) > 0.001
    found = centre_of_mass_offset(PhysicsModel(), [log])
    assert np.all(np.abs(found - truth) < 0.0005)


def test_centre_of_mass_offset_of_an_unmoved_robot_is_small(perturbed_logs):
    found = centre_of_mass_offset(PhysicsModel(), perturbed_logs)
    assert np.all(np.abs(found) < 0.0007)
