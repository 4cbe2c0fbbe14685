"""Typed errors of the planner; all derive from ``Hoap2Error``."""

from hoap2_description.exceptions import Hoap2Error


class PlannerError(Hoap2Error):
    """Root of the planner's errors."""


class InvalidEpisodeError(PlannerError, ValueError):
    """Episode arrays with the wrong shape, length or non-finite values."""


class NotFittedError(PlannerError, RuntimeError):
    """A predictor used before ``fit`` (or loaded from an archive without weights)."""


class ShapeError(PlannerError, ValueError):
    """An array handed to a predictor, objective or optimiser has the wrong shape."""


class SearchSpaceError(PlannerError, ValueError):
    """An impossible search box or optimiser setting (e.g. ε_φ outside (0, 2π))."""


class OutOfRangeWarning(Hoap2Error, UserWarning):
    """A predictor was asked about inputs outside its training data's range (plus a margin)."""


class GaitError(PlannerError, ValueError):
    """Reference-gait parameters that cannot work, or a gait the IK could not follow."""


class InvalidPlanError(PlannerError, ValueError):
    """A ``Plan`` whose arrays, names or timing are inconsistent or not finite."""


class PredictionDivergedError(PlannerError, ArithmeticError):
    """Every candidate of a planning step has a non-finite predicted cost: the predictor's
    rollout over the cycle has diverged, so it cannot rank the next action."""


class IncompleteCycleWarning(Hoap2Error, UserWarning):
    """The generator hit its step limit before the phase completed a cycle."""


class LearningError(PlannerError, RuntimeError):
    """A learning run that cannot go on (every probe scale falls, no data, a checkpoint made
    with other settings)."""


class BalanceError(PlannerError, ValueError):
    """The balance filter was given bad targets or options."""


class TempoError(PlannerError, ValueError):
    """A cycle, tempo bound or re-timing that cannot be computed (bad shapes, an unknown tempo
    mode, a bound holding no whole command period, no feasible time parameterisation)."""


class JobStopped(PlannerError):
    """The operator stopped a learning job between runs (on a robot behind a bridge); its
    checkpoint is kept and the same command resumes it."""


class SweepSpecError(PlannerError, ValueError):
    """A sweep spec (``hoap2-sweep SPEC.toml``) that cannot be read or run: the message names
    the file, the key and what was expected."""
