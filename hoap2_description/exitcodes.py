"""The exit status of every command of the toolkit, one table (README.md, "Exit status")."""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """What a command's exit status means; each command uses the codes that apply to it."""

    SUCCESS = 0
    """Done, and the result met its goal."""
    ERROR = 1
    """An error or bad input (a file, a field, a setting); nothing half-written is left."""
    USAGE = 2
    """The command line could not be parsed (argparse's own status)."""
    IMPLAUSIBLE = 3
    """``retarget``: the result failed the plausibility gate."""
    FELL = 4
    """``hoap2-learn``, ``hoap2-gait``: the robot fell."""
    DID_NOT_STEP = 5
    """``hoap2-learn``: the learned motion stood without falling but did not step
    (``hoap2_description.walk.is_stepping``)."""
    INTERRUPTED = 130
    """Ctrl-C (SIGINT), by the shells' convention 128 + 2."""
