"""retarget: human motion capture → HOAP-2 joint trajectories (thesis §5.1).

``retarget_file(path, ...) -> (JointTrajectory, QualityReport)`` is the entry point other
stages call; ``retarget`` (``retarget.cli``) is the command.
"""

from retarget.pipeline import retarget_file, retarget_motion
from retarget.quality import QualityReport

__all__ = ["QualityReport", "retarget_file", "retarget_motion"]
