"""``MujocoRobot``: the simulation behind the ``hw.Robot`` interface.

``command`` sets the targets of the current period, ``sync`` advances the physics by one command
period, ``read`` returns the frame read at its end. Between commands the last targets hold, as
on the physical robot. ``ground_truth`` keeps the simulator's exact state of every period apart
from what ``read`` reports, for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoap2_description.joints import JOINT_NAMES
from hoap2_description.sensors import SensorFrame, SensorLog
from hw.limits import JointLimits
from sim.exceptions import SimulationError
from sim.simulation import GroundTruth, Simulation, checked_joint_vector


@dataclass(frozen=True)
class GroundTruthLog:
    """The simulator's exact state over a robot's periods.

    log: one exact frame per ``sync`` (no noise, base pose known), ``q_cmd`` the targets
        commanded; ready for ``hoap2_description.walk.analyse_walk``.
    dq: (T, 25) joint velocities, rad/s, at each period's end.
    """

    log: SensorLog
    dq: np.ndarray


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
        self._truth: list[GroundTruth] = []
        self._commanded: list[np.ndarray] = []

    def command(self, q_target: np.ndarray) -> None:
        """Submit (25,) joint targets, rad, canonical order, for the current period."""
        self._check_open()
        self._target = checked_joint_vector(q_target, "command q_target").copy()

    def sync(self) -> None:
        """Advance the simulation by one command period towards the current targets."""
        self._check_open()
        self.simulation.step(self._target)
        self._commanded.append(self._target)
        self._truth.append(self.simulation.ground_truth())

    def read(self) -> SensorFrame:
        """The frame read at the end of the last period."""
        return self.simulation.read()

    def ground_truth(self) -> GroundTruthLog:
        """The exact state after every ``sync`` so far; ``log.metadata`` is the simulation's,
        with whether it fell."""
        frames = [truth.frame for truth in self._truth]
        log = SensorLog.from_frames(self.joint_names, self._commanded, frames,
                                    {**self.simulation.metadata,
                                     "fallen": self.simulation.fallen})
        dq = np.array([truth.dq for truth in self._truth]).reshape(-1, len(self.joint_names))
        return GroundTruthLog(log, dq)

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
