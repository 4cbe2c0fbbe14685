"""The one actuator interface: every plan reaches a robot, simulated or physical, through it.

A robot is driven in command periods (e.g. 10 ms). In each period the caller submits joint
targets with ``command``, waits for the period to end with ``sync`` and reads the sensors with
``read``. This fits both a simulation (``sync`` advances the physics by one period) and the
physical HOAP-2, whose own control PC runs a 1 ms servo loop and reports sensors
asynchronously (``command`` only sends, ``read`` returns the newest frame received, ``sync``
waits on the wall clock).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from hw.sensors import SensorFrame, SensorLog


@runtime_checkable
class Robot(Protocol):
    """What the planner knows of a robot.

    joint_names: the commanded joints, in the order of every (J,) array below.
    command_period: s between two commands.
    lower_limits, upper_limits: (J,) rad.   velocity_limits: (J,) rad/s.
    """

    joint_names: tuple[str, ...]
    command_period: float
    lower_limits: np.ndarray
    upper_limits: np.ndarray
    velocity_limits: np.ndarray

    def command(self, q_target: np.ndarray) -> None:
        """Submit (J,) joint targets, rad, for the current period."""

    def sync(self) -> None:
        """Return when the current command period has ended."""

    def read(self) -> SensorFrame:
        """The newest sensor frame."""

    def close(self) -> None:
        """Release the robot (hold or relax safely, close connections)."""

    def __enter__(self) -> Robot: ...

    def __exit__(self, *exc_info) -> None: ...


def execute(robot: Robot, q_targets: np.ndarray, metadata: dict | None = None) -> SensorLog:
    """Send (T, J) targets one per command period and return the log of what followed.

    ``q_cmd`` in the log records the targets as submitted; the safety layer in front of a backend
    records what it actually let through in its own counters.
    """
    q_targets = np.asarray(q_targets, dtype=float)
    frames = []
    for q in q_targets:
        robot.command(q)
        robot.sync()
        frames.append(robot.read())
    info = {"command_period": robot.command_period, **(metadata or {})}
    return SensorLog.from_frames(robot.joint_names, q_targets, frames, info)
