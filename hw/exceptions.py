"""Typed errors of the actuator interface."""

from hoap2_description.exceptions import Hoap2Error


class RobotError(Hoap2Error):
    """Root of the actuator interface's errors."""


class UnsafeCommandError(RobotError, ValueError):
    """A command that must never reach a servo (NaN, inf, wrong size)."""


class NonFiniteCommandError(UnsafeCommandError):
    """A joint target that is NaN or infinite."""


class CommandShapeError(UnsafeCommandError):
    """A joint-target vector of the wrong size or shape."""


class EmergencyStopError(RobotError):
    """A command sent while the emergency stop is latched."""


class RobotConnectionError(RobotError, ConnectionError):
    """The robot (or its bridge) cannot be reached or stopped answering."""


class PacketError(RobotError, ValueError):
    """A datagram that breaks the bridge protocol; ``reason`` is the counter it is filed under."""

    def __init__(self, reason: str, message: str):
        super().__init__(f"{reason}: {message}")
        self.reason = reason


class AdapterError(RobotError):
    """A robot-side adapter that is misconfigured or cannot be loaded."""
