"""The one actuator interface: every plan reaches a robot, simulated or physical, through it.

A robot is driven in command periods (e.g. 10 ms). In each period the caller submits joint
targets with ``command``, waits for the period to end with ``sync`` and reads the sensors with
``read``. This fits both a simulation (``sync`` advances the physics by one period) and the
physical HOAP-2, whose own control PC runs a 1 ms servo loop and reports sensors
asynchronously (``command`` only sends, ``read`` returns the newest frame received, ``sync``
waits on the wall clock).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from hoap2_description.sensors import SensorFrame, SensorLog
from hw.limits import JointLimits


@runtime_checkable
class Robot(Protocol):
    """What the planner knows of a robot.

    joint_names: the commanded joints, in the order of every (J,) array below.
    command_period: s between two commands.
    limits: the joints' position and speed limits (``limits.joint_names == joint_names``), the
        same type and name as the bridge side's ``hw.adapter.RobotAdapter.limits``.
    """

    joint_names: tuple[str, ...]
    command_period: float
    limits: JointLimits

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


def execute(robot: Robot, q_targets: np.ndarray, metadata: dict | None = None,
            stop: Callable[[list[np.ndarray], list[SensorFrame]], bool] | None = None
            ) -> SensorLog:
    """Send (T, J) targets one per command period and return the log of what followed.

    ``q_cmd`` in the log records, per period, what the safety layer let through when the robot
    is a ``hw.safety.SafeRobot`` (its ``last_safe_command``), else the targets as submitted.
    ``stop(commands, frames)``, if given, is asked after every period with the log so far; True
    ends the run there (the log then has that period's row last, the rest is not sent).
    """
    q_targets = np.asarray(q_targets, dtype=float)
    frames, commands = [], []
    for q in q_targets:
        robot.command(q)
        safe = getattr(robot, "last_safe_command", None)
        commands.append(q if safe is None else safe)
        robot.sync()
        frames.append(robot.read())
        if stop is not None and stop(commands, frames):
            break
    info = {"command_period": robot.command_period, **(metadata or {})}
    return SensorLog.from_frames(robot.joint_names, commands, frames, info)
