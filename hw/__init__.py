"""hw: the one actuator interface (``Robot``), its safety layer, and the UDP bridge to the HOAP-2.

``sim`` (the MuJoCo backend) is never imported here; ``hw.emulated`` imports it when used.
"""

from hw.hoap2 import Hoap2Robot
from hw.limits import JointLimits
from hw.robot import Robot, execute
from hw.safety import SafeRobot
from hw.sensors import FOOT_SENSOR_NAMES, SensorFrame, SensorLog

__all__ = ["FOOT_SENSOR_NAMES", "Hoap2Robot", "JointLimits", "Robot", "SafeRobot", "SensorFrame",
           "SensorLog", "execute"]
