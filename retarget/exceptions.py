"""Typed errors of the retargeting stage; each message names the file (or input) and the problem."""

from hoap2_description.exceptions import FileFormatError, Hoap2Error


class RetargetError(Hoap2Error):
    """Root of the errors ``retarget`` raises on purpose."""


class MocapFormatError(RetargetError, FileFormatError):
    """A motion file that cannot be read: wrong format, truncated, unknown BVH channel, ..."""


class UnitsError(RetargetError, ValueError):
    """A length unit that is unknown, or missing where it cannot be inferred."""


class InvalidMarkerTrajectoryError(RetargetError, ValueError):
    """A ``MarkerTrajectory`` whose arrays, names or rate are inconsistent."""


class NoValidDataError(RetargetError, ValueError):
    """A clip (or a selection of it) with no valid sample of the landmarks needed."""


class MarkerSetError(RetargetError, ValueError):
    """A marker-set definition (preset or TOML file) that is malformed or names unknown entries."""


class MissingMarkersError(MarkerSetError):
    """A clip lacking the markers a marker set needs."""


class ImplausibleRetargetError(RetargetError):
    """A result the plausibility gate refuses (``retarget.quality.plausibility``); ``report`` is
    its ``QualityReport``, whose ``verdict`` says why. Nothing is written."""

    def __init__(self, message: str, report=None):
        super().__init__(message)
        self.report = report

    def __reduce__(self):
        return type(self), (str(self), self.report)


def source_line(source: str, exc: BaseException) -> str:
    """An error as one line that names ``source``."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    return message if source in message else f"{source}: {message}"
