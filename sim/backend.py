"""``MujocoRobot``: the simulation behind the ``hw.Robot`` interface.

``command`` sets the targets of the current period, ``sync`` advances the physics by one command
period, ``read`` returns the frame read at its end. Between commands the last targets hold, as
on the physical robot.
"""

from __future__ import annotations

import numpy as np

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.sensors import SensorFrame
from hw.limits import JointLimits
from sim.exceptions import SimulationError
from sim.simulation import Simulation, checked_joint_vector


class MujocoRobot:
    """A ``hw.Robot`` whose body is a ``Simulation`` (a new one with default parameters when
    ``simulation`` is omitted). The robot starts holding the pose the simulation is in."""

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, simulation: Simulation | None = None) -> None:
        self.simulation = Simulation() if simulation is None else simulation
        self.command_period = self.simulation.command_period
        self.limits = JointLimits.for_joints(self.joint_names)
        self._target = self.simulation.read().q.copy()
        self._closed = False

    def command(self, q_target: np.ndarray) -> None:
        """Submit (25,) joint targets, rad, canonical order, for the current period."""
        self._check_open()
        self._target = checked_joint_vector(q_target, "command q_target").copy()

    def sync(self) -> None:
        """Advance the simulation by one command period towards the current targets."""
        self._check_open()
        self.simulation.step(self._target)

    def read(self) -> SensorFrame:
        """The frame read at the end of the last period."""
        return self.simulation.read()

    def close(self) -> None:
        """Stop accepting commands; the simulation itself stays inspectable."""
        self._closed = True

    def __enter__(self) -> MujocoRobot:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise SimulationError("MujocoRobot is closed")
