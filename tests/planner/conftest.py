"""Synthetic stand-ins shared by the planner tests: a closed-curve embedding with the
``ActionSubspace`` API, and two dynamical "gyro" systems driven by embedding coordinates."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hoap2_description.angles import wrap_angle
from hoap2_description.joints import WALKING_JOINTS
from planner.episode import Episode

TWO_PI = 2 * np.pi


class ClosedCurve:
    """coords [φ, r, h]: r = 1 + 0.3 cos 2φ, h = 0.2 sin φ; joints = a fixed linear map of the
    cylindrical point (r cos φ, r sin φ, h), rad."""

    joint_names = tuple(WALKING_JOINTS[:4])
    scale = 1.0
    mixing = np.array([[0.2, 0.0, 0.1], [0.0, 0.3, 0.0], [0.1, 0.1, 0.4], [-0.2, 0.1, 0.0]])

    def g(self, phi: np.ndarray) -> np.ndarray:
        phi = np.asarray(phi, dtype=float)
        return np.column_stack([1 + 0.3 * np.cos(2 * phi), 0.2 * np.sin(phi)])

    def to_joints(self, coords: np.ndarray) -> np.ndarray:
        phi, r, h = coords[:, 0], coords[:, 1], coords[:, 2]
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), h]) @ self.mixing.T


def random_actions(rng: np.random.Generator, n_steps: int, curve: ClosedCurve,
                   max_offset: float = 0.0, smooth: bool = True) -> np.ndarray:
    """(T, 3) coordinates moving along ``curve`` at random per-step phase increments in
    [0.01, 0.15] rad, with offsets of at most ``max_offset`` from it: slowly wandering
    (``smooth``) or drawn afresh every step."""
    phase = np.cumsum(rng.uniform(0.01, 0.15, n_steps))
    if smooth:
        offsets = max_offset * np.sin(np.cumsum(rng.normal(0, 0.3, (n_steps, 2)), axis=0)
                                      + rng.uniform(0, TWO_PI, 2))
    else:
        offsets = rng.uniform(-max_offset, max_offset, (n_steps, 2))
    phi = np.mod(phase, TWO_PI)
    return np.column_stack([phi, curve.g(phi) + offsets])


def resonant_gyro(actions: np.ndarray, rng: np.random.Generator,
                  noise: float = 0.002) -> np.ndarray:
    """(T, 3) "gyro" of a damped second-order system driven by nonlinear functions of the
    phase, its step (the speed) and the radius/height: a system with memory for fitting."""
    states = np.zeros((len(actions), 3))
    for t in range(1, len(actions) - 1):
        step = np.sin(actions[t, 0] - actions[t - 1, 0])
        drive = np.array([actions[t, 1] * np.sin(actions[t, 0]) - np.sin(actions[t - 1, 0]),
                          4 * step * actions[t, 1] ** 2,
                          8 * actions[t, 2] * np.cos(actions[t, 0]) * step])
        states[t + 1] = (0.7 * states[t] - 0.2 * states[t - 1] + 0.3 * np.tanh(drive)
                         + noise * rng.normal(size=3))
    return states


BEST_STEP = 0.07
"""Phase increment per step (rad) at which ``bowl_gyro`` is zero."""
BEST_OFFSETS = np.array([0.1, -0.05])
"""Offsets (r, h) from the curve at which ``bowl_gyro`` is zero."""


def bowl_gyro(actions: np.ndarray, curve: ClosedCurve, rng: np.random.Generator,
              noise: float = 0.0) -> np.ndarray:
    """(T, 3) "gyro" that responds to the step just taken: zero exactly when the phase advances
    by ``BEST_STEP`` and the action sits ``BEST_OFFSETS`` off the curve. s_{t+1} depends on
    a_t, a_{t−1}, so Γ's optimum in every step is known."""
    states = np.zeros((len(actions), 3))
    step = wrap_angle(np.diff(actions[:, 0]))
    offsets = actions[1:, 1:] - curve.g(actions[1:, 0]) - BEST_OFFSETS
    states[2:] = np.column_stack([
        5 * (step - BEST_STEP) + 2 * offsets[:, 0] * offsets[:, 1],
        3 * offsets[:, 0],
        3 * offsets[:, 1] + 20 * (step - BEST_STEP) ** 2])[:-1]
    return states + noise * rng.normal(size=states.shape)


@pytest.fixture(scope="session")
def synthetic() -> SimpleNamespace:
    """This module's systems for tests that build their own data (test modules cannot import
    conftest under ``--import-mode=importlib``)."""
    return SimpleNamespace(random_actions=random_actions, bowl_gyro=bowl_gyro,
                           best_step=BEST_STEP, best_offsets=BEST_OFFSETS)


@pytest.fixture(scope="session")
def curve() -> ClosedCurve:
    return ClosedCurve()


@pytest.fixture(scope="session")
def resonant_episodes(curve):
    """Five 1,000-step episodes of ``resonant_gyro`` (four to fit, one held out)."""
    rng = np.random.default_rng(7)
    out = []
    for _ in range(5):
        actions = random_actions(rng, 1000, curve, max_offset=0.1)
        out.append(Episode(resonant_gyro(actions, rng), actions))
    return out


@pytest.fixture(scope="session")
def bowl_episodes(curve):
    """Four 1,500-step episodes of ``bowl_gyro`` with offsets up to 0.3 from the curve, drawn
    afresh each step: with slowly wandering offsets the last reading would already tell the
    next one, and a model may lean on its (in planning: predicted) state instead of the action."""
    rng = np.random.default_rng(11)
    out = []
    for _ in range(4):
        actions = random_actions(rng, 1500, curve, max_offset=0.3, smooth=False)
        out.append(Episode(bowl_gyro(actions, curve, rng, noise=0.001), actions))
    return out


@pytest.fixture(scope="session")
def bowl_rbf(bowl_episodes):
    """An RBF fitted on ``bowl_episodes``."""
    from planner.rbf import TimeDelayRBF

    return TimeDelayRBF(max_kernels=600, seed=3).fit(bowl_episodes)


@pytest.fixture
def history(curve):
    """A planning history ending at φ = 0 as ``bowl_gyro`` records it: the readings s_{t−1},
    s_t after on-curve commands at φ = −0.14, −0.07, 0 (the last is a_{t−1}). Histories must be
    consistent: a model may carry part of what it learned in the state it is fed."""
    phi = np.mod([-0.14, -0.07, 0.0, 0.07], TWO_PI)
    lead_in = np.column_stack([phi, curve.g(phi)])
    states = bowl_gyro(lead_in, curve, np.random.default_rng(0))
    return states[2:4], lead_in[2:3]


def make_sway_motion(amplitude: float = 1.0, period: float = 1.0, cycles: int = 3,
                     rate: float = 100.0):
    """A ``JointTrajectory`` of all 25 joints around the home pose, a sideways sway (hip and
    ankle roll, ``amplitude`` × 0.06 rad), alternate knee bends and arm swings, ``period`` s.
    Through 3-D eigenposes the simulated robot does it standing at amplitude 0.5 and falls at
    amplitude 1 (but not at 0.2 × that, which the start-scale search finds)."""
    from hoap2_description.joints import JOINT_NAMES, index_of
    from hoap2_description.poses import home_pose
    from hoap2_description.trajectory import JointTrajectory

    w = 2 * np.pi * np.arange(round(cycles * period * rate)) / (period * rate)
    q = np.tile(home_pose(), (len(w), 1))
    sway = amplitude * 0.06 * np.sin(w)
    for side, sign in (("right", 1), ("left", -1)):
        hip_roll, ankle_roll, hip, knee, ankle, shoulder = index_of(
            [f"{side}_{j}" for j in ("hip_roll", "ankle_roll", "hip_pitch", "knee",
                                     "ankle_pitch", "shoulder_pitch")])
        bend = amplitude * 0.15 * np.maximum(0.0, sign * np.sin(w - np.pi / 2))
        q[:, hip_roll] += sway
        q[:, ankle_roll] -= sway
        q[:, hip] -= bend
        q[:, knee] += 2 * bend
        q[:, ankle] -= bend
        q[:, shoulder] += sign * amplitude * 0.2 * np.sin(w)
    return JointTrajectory(JOINT_NAMES, rate, q)


@pytest.fixture(scope="session")
def sway_motion():
    """``make_sway_motion``, the factory (tests choose the amplitude)."""
    return make_sway_motion


@pytest.fixture(scope="session")
def short_job(tmp_path_factory):
    """A finished short ``hoap2-learn`` job (``planner.pipeline.learn_setup``) on the sway at
    amplitude 0.5, with its outputs and baselines: one episode, the final run and the
    baselines, a cycle each. Returns its ``LearningResult``; tests must not change its
    directory."""
    from planner.config import LearningConfig
    from planner.pipeline import learn_setup, prepare_motion

    config = LearningConfig(cycles_per_episode=1, hold_duration=0.1, transition_duration=0.2,
                            settle=0.1, episodes_per_scale=1, scale_ladder=(), start_scale=1.0)
    return learn_setup(prepare_motion(make_sway_motion(0.5)), tmp_path_factory.mktemp("job"),
                       config, progress=False)


REFERENCE_GAIT_CYCLES = 4


def record_reference_gait(robot: str, scales: tuple[float, ...]) -> SimpleNamespace:
    """Runs of the reference gait at ``scales`` (3 eigenposes, no balance filter,
    ``REFERENCE_GAIT_CYCLES`` cycles) on ``robot`` with the real runner: per run its log,
    ``cycle_episode`` (order 2), coords, subspace, the simulator's truth and (T, 25) joint
    velocities; and the runner."""
    from planner.config import LearningConfig
    from planner.pipeline import load_motion, prepare_motion
    from planner.runner import Runner, cycle_episode, scale_coords

    config = LearningConfig(robot=robot, balance=False, cycles_per_episode=REFERENCE_GAIT_CYCLES)
    runner = Runner(config, 0.01)
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, None, 0.01, description)
    runs = []
    for index, scale in enumerate(scales):
        subspace = setup.subspace.scaled(scale)
        coords = scale_coords(setup.initial_coords, scale)
        targets = runner.coords_targets(subspace, coords)
        run = runner.run(targets, index=index)
        episode = cycle_episode(run.log, np.tile(coords, (REFERENCE_GAIT_CYCLES, 1)),
                                targets.cycle_start, 2)
        runs.append(SimpleNamespace(log=run.log, episode=episode, coords=coords,
                                    truth=run.truth, subspace=subspace,
                                    dq=runner.robot_factory.last_robot.ground_truth().dq))
    return SimpleNamespace(runs=runs, runner=runner)


@pytest.fixture(scope="session")
def reference_gait_runs():
    """``record_reference_gait``, for the physics predictor's tests."""
    return record_reference_gait
