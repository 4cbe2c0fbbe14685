"""Typed errors of the simulation package."""

from hoap2_description.exceptions import Hoap2Error


class SimulationError(Hoap2Error):
    """The simulation cannot do what was asked (root of this package's errors)."""


class SimulationParameterError(SimulationError, ValueError):
    """A simulation parameter out of range: periods, gains, friction."""


class ModelBuildError(SimulationError):
    """The robot description lacks something the MuJoCo model needs (a joint, a frame)."""


class InvalidCommandError(SimulationError, ValueError):
    """Joint targets, a base pose or a push of the wrong shape, or not finite."""
