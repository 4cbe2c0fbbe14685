"""Fixtures shared across packages."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description import JOINT_NAMES
from hoap2_description.sensors import SensorLog
from sim.bridge_adapter import SimulationAdapter


class SyntheticWalk:
    """Sensor logs of walks whose figures are known by construction (10 ms rows)."""

    period = 0.01

    @classmethod
    def log(cls, foot_forces: np.ndarray, base_pose: np.ndarray,
            gyro: np.ndarray | None = None) -> SensorLog:
        """A log of (T, 8) foot forces N, (T, 7) trunk poses and (T, 3) gyro rad/s (default 0);
        the joints at 0."""
        n = len(foot_forces)
        joints = np.zeros((n, len(JOINT_NAMES)))
        return SensorLog(JOINT_NAMES, np.arange(n) * cls.period, joints, joints,
                         np.zeros((n, 3)) if gyro is None else gyro, np.zeros((n, 3)),
                         foot_forces, base_pose, {"command_period": cls.period})

    @staticmethod
    def walk(n_steps: int, yaw_end: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(T, 8) foot forces and (T, 7) trunk poses: both feet 35 N for 1 s, then ``n_steps``
        alternate 0.5 s single supports (70 N on one sole), then both again; the trunk moves
        0.1 m forward per step and turns to ``yaw_end`` rad."""
        phases = [np.tile([35.0, 35.0], (100, 1))]
        for step in range(n_steps):
            single = np.zeros((50, 2))
            single[:, 1 - step % 2] = 70.0  # the left foot swings first: right support
            phases += [single, np.tile([35.0, 35.0], (20, 1))]
        phases.append(np.tile([35.0, 35.0], (100, 1)))
        totals = np.vstack(phases)
        forces = np.repeat(totals / 4, 4, axis=1)  # four equal corner sensors per sole
        n = len(totals)
        progress = np.linspace(0.0, 1.0, n)
        base = np.zeros((n, 7))
        base[:, 0] = 0.1 * n_steps * progress
        base[:, 2] = 0.22
        base[:, 3:] = Rotation.from_euler("z", (yaw_end * progress)[:, None]).as_quat()
        return forces, base


@pytest.fixture
def synthetic_walk() -> type[SyntheticWalk]:
    return SyntheticWalk


@pytest.fixture
def emulated():
    """The emulated HOAP-2 (the MuJoCo simulation as a bridge adapter), open, recording every
    target written."""
    robot = SimulationAdapter(record_targets=True)
    robot.open()
    yield robot
    robot.close()
