"""HOAP-2 simulated in MuJoCo: the model, a command-period ``Simulation``, and ``MujocoRobot``
(the ``hw.Robot`` backend). See sim/README.md."""

from sim.backend import MujocoRobot
from sim.model import DEFAULT_GAINS, FRICTION, ServoGains, build_model, build_spec
from sim.simulation import NO_NOISE, SensorNoise, Simulation

__all__ = ["DEFAULT_GAINS", "FRICTION", "NO_NOISE", "MujocoRobot",
           "SensorNoise", "ServoGains", "Simulation", "build_model", "build_spec"]
