"""HOAP-2 simulated in MuJoCo: the model, a command-period ``Simulation``, ``MujocoRobot``
(the ``hw.Robot`` backend) and the ``sim-gap:SEED`` robots that differ from the model. See
sim/README.md."""

from sim.backend import MujocoRobot
from sim.gap import RobotGap
from sim.model import DEFAULT_GAINS, FRICTION, ServoGains, build_model, build_spec
from sim.noise import GAP_NOISE, NO_NOISE, SensorNoise
from sim.robots import make_robot
from sim.simulation import Simulation

__all__ = ["DEFAULT_GAINS", "FRICTION", "GAP_NOISE", "NO_NOISE", "MujocoRobot", "RobotGap",
           "SensorNoise", "ServoGains", "Simulation", "build_model", "build_spec", "make_robot"]
