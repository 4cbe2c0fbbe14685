"""Typed errors of the toolkit's base package; every package's errors derive from ``Hoap2Error``."""


class Hoap2Error(Exception):
    """Root of every error this toolkit raises on purpose."""


class InvalidTrajectoryError(Hoap2Error, ValueError):
    """A joint trajectory whose arrays, names or rate are inconsistent or not finite."""


class FileFormatError(Hoap2Error, ValueError):
    """A file that is not in the documented format; the message names the file and the field."""


class InvalidConfigurationError(Hoap2Error, ValueError):
    """A joint vector, base pose or model that does not fit HOAP-2's joint space."""


class SensorLogError(Hoap2Error, ValueError):
    """A ``SensorLog`` whose arrays disagree in shape with each other, or whose time runs back."""


class InvalidLogError(Hoap2Error, ValueError):
    """A sensor log too short to measure a walk on."""


class EngineError(Hoap2Error, ValueError):
    """A batch engine that cannot be made or started: an unknown name, a bad worker count, a Ray
    cluster that cannot be reached."""
