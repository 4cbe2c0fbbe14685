"""Typed errors of the eigenpose package; all derive from ``hoap2_description``'s ``Hoap2Error``."""

from hoap2_description.exceptions import FileFormatError, Hoap2Error


class EigenposeError(Hoap2Error, ValueError):
    """Root of the eigenpose package's errors."""


class InsufficientDataError(EigenposeError):
    """Too few frames (or points) for the requested fit."""


class NonFiniteDataError(EigenposeError):
    """Input holds NaN or infinity; the message names the first bad frame and column."""


class ConstantDataError(EigenposeError):
    """No joint moves in the clip, so there is no posture subspace to find."""


class JointMismatchError(EigenposeError):
    """Joint names missing, duplicated, unknown, or not the ones the model was fitted on."""


class CycleNotFoundError(EigenposeError):
    """No periodic cycle could be found in the clip (or a manual frame range is invalid)."""


class EmbeddingError(EigenposeError):
    """Cycle points that do not wind around their mean, or coordinates of the wrong shape."""


class ModelFileError(EigenposeError, FileFormatError):
    """A saved model, subspace or segmentation whose fields are inconsistent; names the file and
    the field."""
