"""The planner: reference gait, gyro predictors, objectives, motion generator, ``Plan``, and the
learning loop that strings the stages together (see planner/README.md).

The learning pipeline (``learn``, ``LearningConfig``, ``LearningLoop``) is imported from
``planner.pipeline``, ``planner.config`` and ``planner.learning`` (runs: ``planner.runner``,
checkpoints: ``planner.checkpoint``); this package exports the building blocks, each imported
when first used (so that ``hoap2-learn`` starts without loading the toolkit: see
``planner.cli``).
"""

import importlib
from typing import Any

_EXPORTS = {
    "planner.accuracy": ("AccuracyTable", "prediction_accuracy"),
    "planner.episode": ("Episode",),
    "planner.generator": ("MotionGenerator",),
    "planner.narx": ("NARX",),
    "planner.objective": ("CenterOfPressureObjective", "GyroObjective", "LinearObjective",
                          "Objective", "QuadraticObjective"),
    "planner.plan": ("Plan",),
    "planner.predictor": ("Prediction", "Predictor"),
    "planner.rbf": ("TimeDelayRBF",),
    "planner.reference_gait": ("GaitParameters", "generate_reference_gait"),
    "planner.search": ("BruteForce", "CrossEntropy", "SearchBox", "ZoomSearch"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name: str) -> Any:
    if name not in _MODULE_OF:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    return getattr(importlib.import_module(_MODULE_OF[name]), name)
