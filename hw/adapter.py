"""The robot side of the bridge: what the bridge drives, one servo tick at a time.

Two kinds plug in: ``hw.vendor.VendorAdapter`` (the physical HOAP-2's control PC, a real-time
1 ms loop) and ``sim.bridge_adapter.SimulationAdapter`` (the MuJoCo simulation, which advances
only when told to; the bridge loads it by name, ``hw`` never imports ``sim``). The bridge
applies its own safety rules before ``write``; an adapter only converts.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from hoap2_description.sensors import SensorFrame
from hw.limits import JointLimits


class RobotAdapter(ABC):
    """A robot the bridge drives.

    joint_names: (J,) the joints of every array, the bridge's wire order.
    servo_period: s per ``step``; the bridge's speed limit allows ``velocity * servo_period``
        per step.
    lockstep: False for a robot with its own clock (``step`` waits for the next servo tick);
        True for a simulation (``step`` advances time by ``servo_period`` at once), which the
        bridge steps once per command and, while the host is silent, on the wall clock.
    limits: the joint limits the bridge enforces.
    safe_pose: (J,) rad, where the watchdog ramps to after a long silence (valid after ``open``).
    """

    joint_names: tuple[str, ...]
    servo_period: float
    lockstep: bool

    @property
    def limits(self) -> JointLimits:
        return JointLimits.for_joints(self.joint_names)

    @property
    @abstractmethod
    def safe_pose(self) -> np.ndarray: ...

    @abstractmethod
    def open(self) -> None:
        """Start talking to the robot; ``read`` is valid afterwards."""

    @abstractmethod
    def close(self) -> None:
        """Stop; the robot keeps holding its last target."""

    @abstractmethod
    def read(self) -> SensorFrame:
        """The newest sensor frame (``q`` in ``joint_names`` order, SI units)."""

    @abstractmethod
    def write(self, q_target: np.ndarray) -> None:
        """Set the (J,) servo targets, rad, for the next tick (already checked by the bridge)."""

    def servo_targets(self) -> np.ndarray | None:
        """(J,) rad the servos hold now, if the robot can tell: a restarted bridge starts there.
        None (the default): it starts from the measured pose."""
        return None

    def host_connected(self) -> bool:
        """A new host session has bound the bridge. An emulated robot may stand in for the
        operator's reset between runs here (``hoap2-bridge --emulated --reset-on-connect``):
        True if the robot was reset (the bridge then starts from its new pose). The default,
        the physical robot: nothing happens, False."""
        return False

    @abstractmethod
    def step(self) -> None:
        """End this servo tick: wait for the next one (real robot) or simulate it (lockstep)."""
