"""The MuJoCo simulation behind the robot side of the bridge: what ``hoap2-bridge --emulated``
drives in place of the HOAP-2's control PC.

``hw.bridge`` loads ``SimulationAdapter`` by name (``hw.bridge.EMULATED_ADAPTER``) because ``sim``
sits above ``hw``: ``hw`` never imports ``sim``.
"""

from __future__ import annotations

import numpy as np

from hoap2_description.sensors import SensorFrame
from hw.adapter import RobotAdapter
from sim.robots import NOMINAL_SPEC, gap_simulation, noise_seed, parse_robot_spec


class SimulationAdapter(RobotAdapter):
    """A ``Simulation`` as a lockstep ``hw.adapter.RobotAdapter``: the bridge writes the servo
    targets and steps the physics one servo tick at a time.

    servo_period: s simulated per ``step`` (the simulation's command period).
    physics_dt: passed to ``Simulation``.
    seed: the simulation's (its sensor noise's, for a ``sim-gap`` robot: ``sim.robots``).
    robot: ``sim`` or ``sim-gap:SEED`` (``sim.robots.ROBOT_SPECS``), the robot emulated.
    q0: (J,) rad initial pose; default the simulation's home pose, which is also ``safe_pose``.
    record_targets: keep every target written, (J,) rad each, in ``written_targets``.
    reset_settle: s; if given, every new host session finds the simulation reset to ``q0``
        (the home pose) and settled this long, as an operator resets the physical robot
        between runs (``hoap2-bridge --emulated --reset-on-connect``); None: it stays as it is.
    """

    lockstep = True

    def __init__(self, servo_period: float = 0.01, physics_dt: float = 0.001, seed: int = 0,
                 q0: np.ndarray | None = None, record_targets: bool = False,
                 robot: str = NOMINAL_SPEC, reset_settle: float | None = None):
        self.gap = parse_robot_spec(robot)
        self.seed = seed
        self.simulation = gap_simulation(self.gap, seed, command_period=servo_period,
                                         physics_dt=physics_dt)
        self.servo_period = servo_period
        self.joint_names = tuple(self.simulation.joint_names)
        self._q0 = q0
        self.reset_settle = reset_settle
        self.resets = 0
        self._frame: SensorFrame | None = None
        self._target: np.ndarray | None = None
        self._safe_pose: np.ndarray | None = None
        self.written_targets: list[np.ndarray] | None = [] if record_targets else None

    @property
    def safe_pose(self) -> np.ndarray:
        return self._safe_pose

    @property
    def fallen(self) -> bool:
        return bool(self.simulation.fallen)

    def open(self) -> None:
        self._frame = self.simulation.reset(self._q0)
        self._safe_pose = self.limits.clip(self._frame.q)
        self._target = self._safe_pose.copy()

    def host_connected(self) -> bool:
        if self.reset_settle is None:
            return False
        if self.gap is not None:  # each run's own sensor noise, as sim.robots draws it
            self.simulation.seed = noise_seed(self.seed, self.resets)
        self._frame = self.simulation.reset(self._q0, settle=self.reset_settle)
        self._target = self.limits.clip(self._frame.q)
        self.resets += 1
        return True

    def close(self) -> None:
        """The simulation stays as it is: a restarted bridge finds the robot where it was."""

    def read(self) -> SensorFrame:
        return self._frame

    def write(self, q_target: np.ndarray) -> None:
        self._target = np.array(q_target, dtype=float)
        if self.written_targets is not None:
            self.written_targets.append(self._target.copy())

    def servo_targets(self) -> np.ndarray | None:
        return None if self._target is None else self._target.copy()

    def step(self) -> None:
        self._frame = self.simulation.step(self._target)
