"""hw: the one actuator interface (``Robot``), its safety layer, and the UDP bridge to the HOAP-2.

``hw`` never imports ``sim``: the simulation plugs in from above (``sim.backend.MujocoRobot``
behind ``Robot``, ``sim.bridge_adapter.SimulationAdapter`` behind the bridge).
"""

from hw.hoap2 import Hoap2Robot
from hw.limits import JointLimits
from hw.robot import Robot, execute
from hw.safety import SafeRobot

__all__ = ["Hoap2Robot", "JointLimits", "Robot", "SafeRobot", "execute"]
