"""Choosing the simulated robot by a spec string: ``sim`` (the planner's own model) or
``sim-gap:SEED`` (``sim.gap.RobotGap.from_seed(SEED)``, the physical robot's stand-in).

``make_robot`` returns a factory in the shape of ``planner.runner.RobotFactory``: each call
makes a fresh, settled ``MujocoRobot`` behind ``hw.safety.SafeRobot``, as one episode's robot.
"""

from __future__ import annotations

import numpy as np

from hoap2_description.poses import home_pose
from hw.safety import SafeRobot
from sim.backend import MujocoRobot
from sim.exceptions import SimulationParameterError
from sim.gap import RobotGap
from sim.model import FRICTION, ServoGains
from sim.noise import GAP_NOISE, NO_NOISE
from sim.simulation import Simulation

NOMINAL_SPEC = "sim"
GAP_PREFIX = "sim-gap:"
ROBOT_SPECS = (NOMINAL_SPEC, GAP_PREFIX + "SEED")
"""The accepted spec strings (SEED an integer >= 0)."""


def parse_robot_spec(spec: str) -> RobotGap | None:
    """The gap of the robot ``spec`` names: None for ``sim``; ``SimulationParameterError``
    listing the choices for anything else."""
    if spec == NOMINAL_SPEC:
        return None
    seed = spec[len(GAP_PREFIX):] if spec.startswith(GAP_PREFIX) else ""
    if not (seed.isascii() and seed.isdigit()):
        raise SimulationParameterError(
            f"robot '{spec}': expected one of {', '.join(ROBOT_SPECS)} (SEED an integer >= 0)")
    return RobotGap.from_seed(int(seed))


def noise_seed(seed: int, run: int) -> int:
    """The sensor-noise seed of run ``run`` (0, 1, ...) of a learning run seeded ``seed``: its
    own stream, a ``SeedSequence`` child, so it is independent of the gap's
    ``default_rng(seed)`` and differs from run to run."""
    return int(np.random.SeedSequence(seed, spawn_key=(run,)).generate_state(1)[0])


def gap_simulation(gap: RobotGap | None, seed: int, run: int = 0, **parameters) -> Simulation:
    """The ``Simulation`` of the robot with ``gap``: for None, today's nominal robot, noise-free
    and seeded ``seed``; for a gap, that robot with ``GAP_NOISE`` seeded ``noise_seed(seed,
    run)``. ``parameters``: ``Simulation``'s others (command_period, physics_dt, gains,
    friction)."""
    if gap is None:
        return Simulation(seed=seed, noise=NO_NOISE, **parameters)
    return Simulation(seed=noise_seed(seed, run), noise=GAP_NOISE, gap=gap, **parameters)


class SimulatedRobots:
    """Makes one robot per episode: ``factory(config)`` (the argument, the planner's
    ``LearningConfig``, is accepted and ignored: everything was given here).

    gap: the robot's ``RobotGap`` (None: nominal).   seed: the learning run's seed; episode i's
    sensor noise is ``noise_seed(seed, i)``.   settle: s at the home pose before the clock starts.
    last_robot: the latest ``MujocoRobot`` made (its ``ground_truth()`` is the evaluator's),
    episodes: how many were made.
    """

    def __init__(self, gap: RobotGap | None, *, kp: float, kv: float,
                 friction: float = FRICTION, command_period: float = 0.01, seed: int = 0,
                 settle: float = 0.0) -> None:
        self.gap = gap
        self.gains = ServoGains(kp=kp, kv=kv)
        self.friction = friction
        self.command_period = command_period
        self.seed = seed
        self.settle = settle
        self.episodes = 0
        self.last_robot: MujocoRobot | None = None

    def __call__(self, config: object = None) -> SafeRobot:
        simulation = gap_simulation(self.gap, self.seed, self.episodes,
                                    command_period=self.command_period, gains=self.gains,
                                    friction=self.friction)
        simulation.reset(home_pose(), settle=self.settle)
        self.episodes += 1
        self.last_robot = MujocoRobot(simulation)
        return SafeRobot(self.last_robot)


def make_robot(spec: str, *, kp: float, kv: float, friction: float = FRICTION,
               command_period: float = 0.01, seed: int = 0, settle: float = 0.0
               ) -> SimulatedRobots:
    """The robot factory for ``spec`` (``ROBOT_SPECS``); see ``SimulatedRobots``."""
    return SimulatedRobots(parse_robot_spec(spec), kp=kp, kv=kv, friction=friction,
                           command_period=command_period, seed=seed, settle=settle)
