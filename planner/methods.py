"""Named methods: presets of ``LearningConfig`` values that ``hoap2-learn --method NAME``
applies before the motion's own settings (``planner.pipeline.MOCAP_LEARNING`` for a mocap file)
and the explicit flags.

"thesis" is the thesis's way as this toolkit ran it on 2026-12-17 (main at b1b7e1b): TD-RBF
predictors (NARX with ``--predictor narx``), the greedy step-by-step search, a free tempo, and
the balance filter on, as the cases other than the reference gait use it (that case turns it
off with ``--balance off``). The values are spelled out rather than read from
``LearningConfig``'s defaults, so that when the defaults change, ``--method thesis`` still
repeats that day's figures (the free tempo, TD-RBF and the greedy search among them, where the
defaults bound the tempo and search whole cycles on the physics predictor, and the balance
filter judges a low lift by its own height).
What describes the robot and the draw (robot, kp, kv, friction,
seed) is not a method's, and stays as given.
"""

from __future__ import annotations

from typing import Any

METHODS: dict[str, dict[str, Any]] = {
    "thesis": {
        "mode": "phase", "predictor": "rbf", "predictor_options": {},
        "predictor_inputs": "points", "epsilon_phase": None, "epsilon_phase_factor": 2.0,
        "epsilon_phase_rule": "max", "min_phase_step_factor": 0.5,
        "max_phase_change_factor": None, "epsilon_offsets": 0.5, "out_of_range_cost": 0.0,
        "objective_weights": (1.0, 1.0, 2.0), "pressure_weight": 0.0, "optimiser": "fast",
        "cycles_per_episode": 8, "hold_duration": 0.5, "transition_duration": 1.0,
        "settle": 0.5, "target_scale": 1.0, "scale_ladder": (0.3, 0.5, 0.7, 0.8, 1.0),
        "probe_scales": (1.0, 0.8, 0.7, 0.5, 0.3, 0.2, 0.1), "episodes_per_scale": 3,
        "final_episodes": None, "start_scale": None, "exploration": 0.0,
        "exploration_smoothing": 0.1, "balance": True,
        "balance_options": {"low_lift_share": 0.0},
        "contacts": "heights", "learned_plan": "best", "min_step_fraction": 0.5,
        "tempo": "free", "acceleration_limit": 50.0, "search": "greedy",
    },
}
"""Each method's ``LearningConfig`` values (field name → value, in ``LearningConfig``'s types)."""
