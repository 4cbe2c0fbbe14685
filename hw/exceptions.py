"""Typed errors of the actuator interface."""

from hoap2_description.exceptions import Hoap2Error


class RobotError(Hoap2Error):
    """Root of the actuator interface's errors."""


class UnsafeCommandError(RobotError, ValueError):
    """A command that must never reach a servo (NaN, inf, wrong size)."""


class EmergencyStopError(RobotError):
    """A command sent while the emergency stop is latched."""


class RobotConnectionError(RobotError, ConnectionError):
    """The robot (or its bridge) cannot be reached or stopped answering."""
