"""The planner: reference gait, gyro predictors, objectives, motion generator, ``Plan``, and the
learning loop that strings the stages together (see planner/README.md).

The learning pipeline (``learn``, ``LearningConfig``, ``LearningLoop``) is imported from
``planner.pipeline``, ``planner.config`` and ``planner.learning`` (runs: ``planner.runner``,
checkpoints: ``planner.checkpoint``); this package exports the building blocks.
"""

from planner.accuracy import AccuracyTable, prediction_accuracy
from planner.episode import Episode
from planner.generator import MotionGenerator
from planner.narx import NARX
from planner.objective import (
    CenterOfPressureObjective,
    GyroObjective,
    LinearObjective,
    Objective,
    QuadraticObjective,
)
from planner.plan import Plan
from planner.predictor import Prediction, Predictor
from planner.rbf import TimeDelayRBF
from planner.reference_gait import GaitParameters, generate_reference_gait
from planner.search import BruteForce, CrossEntropy, SearchBox, ZoomSearch

__all__ = [
    "NARX",
    "AccuracyTable",
    "BruteForce",
    "CenterOfPressureObjective",
    "CrossEntropy",
    "Episode",
    "GaitParameters",
    "GyroObjective",
    "LinearObjective",
    "MotionGenerator",
    "Objective",
    "Plan",
    "Prediction",
    "Predictor",
    "QuadraticObjective",
    "SearchBox",
    "TimeDelayRBF",
    "ZoomSearch",
    "generate_reference_gait",
    "prediction_accuracy",
]
