"""retarget: human motion capture → HOAP-2 joint trajectories (thesis §5.1).

``retarget_file(path, ...) -> (JointTrajectory, QualityReport)`` is the entry point other
stages call; ``retarget`` (``retarget.cli``) is the command.

The names below are imported on first use, so that ``retarget --help`` does not load the
solver's libraries (Pinocchio, casadi, SciPy).
"""

from hoap2_description.lazy import lazy_attributes

_EXPORTS = {"retarget_file": "retarget.pipeline", "retarget_motion": "retarget.pipeline",
            "QualityReport": "retarget.quality"}

__all__ = ["QualityReport", "retarget_file", "retarget_motion"]


__getattr__, __dir__ = lazy_attributes(__name__, _EXPORTS, globals())
