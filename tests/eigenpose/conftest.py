"""Synthetic clips shared by the eigenpose tests (seeded)."""

import numpy as np
import pytest

from hoap2_description.joints import WALKING_JOINTS
from hoap2_description.trajectory import JointTrajectory

RATE = 100.0  # Hz
PERIOD = 0.8  # s


def periodic_clip(frames: int = 600, period: float = PERIOD, noise: float = 0.002,
                  seed: int = 0, still: tuple[int, ...] = ()) -> np.ndarray:
    """(frames, 20) joint angles, rad: a smooth gait-like cycle (a main and a weak second harmonic,
    random amplitudes and phases, per joint) plus noise; columns in ``still`` are constant."""
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(frames) / (RATE * period)
    joints = len(WALKING_JOINTS)
    amplitude = np.array([rng.uniform(0.1, 0.4, joints), rng.uniform(0.0, 0.06, joints)])
    offset = rng.uniform(0, 2 * np.pi, (2, joints))
    theta = (amplitude[0] * np.sin(phase[:, None] + offset[0])
             + amplitude[1] * np.sin(2 * phase[:, None] + offset[1])
             + rng.uniform(-0.3, 0.3, joints))
    theta += noise * rng.normal(size=theta.shape)
    theta[:, list(still)] = 0.25
    return theta


def ellipse_cycle(points: int = 80, dim: int = 3, tilt: float = 0.3) -> np.ndarray:
    """(points, dim) a closed, tilted, slightly wavy loop around (1, 2, 3 …), counter-clockwise
    in the first two axes."""
    phi = 2 * np.pi * np.arange(points) / points
    out = np.zeros((points, dim))
    out[:, 0] = 2.0 * np.cos(phi)
    out[:, 1] = 1.0 * np.sin(phi)
    out[:, 2] = tilt * out[:, 0] + 0.2 * np.sin(2 * phi)
    for k in range(3, dim):
        out[:, k] = 0.1 * np.cos((k - 1) * phi + k)
    return out + np.arange(1, dim + 1)


@pytest.fixture(name="periodic_clip")
def periodic_clip_factory():
    return periodic_clip


@pytest.fixture(name="ellipse_cycle")
def ellipse_cycle_factory():
    return ellipse_cycle


@pytest.fixture
def clip() -> JointTrajectory:
    """A 6 s, 20-joint periodic clip at 100 Hz."""
    return JointTrajectory(WALKING_JOINTS, RATE, periodic_clip())
