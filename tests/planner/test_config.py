"""``LearningConfig``: validation, choices, saved form, schedule and factories."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.tempo import DEFAULT_ACCELERATION_LIMIT, TEMPO_MODES

# A configuration as state.json holds it (``to_dict``), written before the configuration had
# its own module: existing checkpoints must still load and compare equal.
SAVED = json.loads("""{"mode": "full", "predictor": "narx",
 "predictor_options": {"n_centres": 20}, "predictor_inputs": "polar", "epsilon_phase": null,
 "epsilon_phase_factor": 2.0, "epsilon_phase_rule": "median", "min_phase_step_factor": 0.5,
 "max_phase_change_factor": null, "epsilon_offsets": 0.5, "out_of_range_cost": 0.0,
 "objective_weights": [1.0, 1.0, 2.0], "pressure_weight": 0.0, "optimiser": "brute_force",
 "cycles_per_episode": 8, "hold_duration": 0.5, "transition_duration": 1.0, "settle": 0.5,
 "target_scale": 1.0, "scale_ladder": [], "probe_scales": [1.0, 0.8, 0.7, 0.5, 0.3, 0.2, 0.1],
 "episodes_per_scale": 3, "final_episodes": 10, "start_scale": null, "seed": 0, "kp": 300.0,
 "kv": 3.0, "friction": 1.0, "exploration": 0.0, "exploration_smoothing": 0.1,
 "balance": true, "balance_options": {"min_clearance": 0.01}, "contacts": "motion",
 "learned_plan": "last", "min_step_fraction": 0.5}""")

NEWER_DEFAULTS = {"robot": "sim", "tempo": "free", "acceleration_limit": 50.0,
                  "search": "greedy", "cycle_population": 12, "cycle_generations": 40,
                  "cycle_rate_knots": 4, "cycle_offset_knots": 8, "cycle_rollout_cycles": 2,
                  "cycle_rollout_starts": 1, "cycle_entry_factor": None, "heading_weight": 0.0,
                  "travel_weight": 0.0, "cycle_offset_bound": 0.5,
                  "physics_residual": "none",
                  "physics_coarse": True, "physics_runs": 3,
                  "identification_options": {}}
"""Settings added since ``SAVED`` was written, as a checkpoint reads them: at their defaults,
but the tempo, the search, the rollouts' starts, the entry check, the travel cost and the
offset profiles' bound as the loop ran before they existed (unbounded, greedy, one, none, none,
0.5)."""


def test_config_rejects_bad_settings_by_name():
    with pytest.raises(LearningError, match="mode"):
        LearningConfig(mode="sideways")
    with pytest.raises(LearningError, match="episodes_per_scale"):
        LearningConfig(episodes_per_scale=0)
    with pytest.raises(LearningError, match="start_scale"):
        LearningConfig(start_scale=0.9, target_scale=0.8)
    with pytest.raises(LearningError, match="learned_plan"):
        LearningConfig(learned_plan="first")
    with pytest.raises(LearningError, match="min_step_fraction"):
        LearningConfig(min_step_fraction=-0.5)
    with pytest.raises(LearningError, match="predictor_inputs"):
        LearningConfig(predictor_inputs="cartesian")
    with pytest.raises(LearningError, match="epsilon_phase_rule"):
        LearningConfig(epsilon_phase_rule="mean")
    with pytest.raises(LearningError, match="exploration"):
        LearningConfig(exploration=-0.1)
    with pytest.raises(LearningError, match="unknown learning settings"):
        LearningConfig.from_dict({"mdoe": "phase"})
    with pytest.raises(LearningError, match="cycle_population is 1, expected >= 2"):
        LearningConfig(cycle_population=1)
    with pytest.raises(LearningError, match="cycle_rate_knots is 2, expected 0 or an int >= 3"):
        LearningConfig(cycle_rate_knots=2)
    with pytest.raises(LearningError, match="cycle_generations"):
        LearningConfig(cycle_generations=0)
    for bad in (-1.0, float("nan")):
        for name in ("heading_weight", "travel_weight", "cycle_offset_bound"):
            with pytest.raises(LearningError, match=rf"{name} is .*expected >= 0"):
                LearningConfig(**{name: bad})


def test_each_choice_is_one_literal_and_saved_as_its_plain_string():
    choices = LearningConfig.choices()
    assert choices == {"mode": ("phase", "full"), "predictor": ("rbf", "narx", "physics"),
                       "physics_residual": ("none", "rbf", "narx"),
                       "predictor_inputs": ("points", "polar"),
                       "epsilon_phase_rule": ("max", "median"),
                       "optimiser": ("fast", "brute_force"),
                       "contacts": ("heights", "motion"), "learned_plan": ("best", "last"),
                       "tempo": TEMPO_MODES, "search": ("greedy", "cma", "cem")}
    for name, allowed in choices.items():
        for value in allowed:
            # the physics predictor (the default) predicts whole cycles: the greedy search
            # needs a step predictor
            needs = {"predictor": "rbf"} if value == "greedy" else {}
            config = LearningConfig(**{name: value, **needs})
            assert config.to_dict()[name] == value and type(config.to_dict()[name]) is str
        with pytest.raises(LearningError, match=f"{name} is 'nonsense', expected one of"):
            LearningConfig(**{name: "nonsense"})


def test_a_config_saved_before_the_split_loads_and_compares_equal():
    # the resume check fills in the settings added since as saved_defaults gives them, and
    # the balance filter's as it ran then (planner.checkpoint)
    read = LearningConfig.completed(SAVED)
    ran = {"low_lift_share": 0.0, "min_clearance": 0.01}
    assert read == {**SAVED, **NEWER_DEFAULTS, "balance_options": ran}
    config = LearningConfig.from_dict(read)
    assert config.mode == "full" and config.scale_ladder == () and config.final_episodes == 10
    assert config.balance_options == ran
    assert config.to_dict() == read
    assert LearningConfig().to_dict() == {**SAVED, **NEWER_DEFAULTS, **{
        "tempo": "natural", "search": "cma", "cycle_rollout_starts": 3,
        "cycle_entry_factor": 4.0, "travel_weight": 0.5, "cycle_offset_bound": 2.0,
        "objective_weights": [2.5, 7.0, 1.0],
        "mode": "full", "predictor": "physics", "predictor_options": {},
        "predictor_inputs": "points", "epsilon_phase_rule": "max", "optimiser": "fast",
        "scale_ladder": [0.3, 0.5, 0.7, 0.8, 1.0], "final_episodes": None,
        "balance_options": {"low_lift_share": 0.5}, "contacts": "heights",
        "learned_plan": "best"}}


def test_every_field_is_documented_once_and_the_docstring_is_made_from_it():
    for f in dataclasses.fields(LearningConfig):
        text = LearningConfig.help(f.name)
        assert text and f"{f.name}: {text}" in LearningConfig.__doc__


def test_predictor_inputs_choose_points_or_the_thesis_polar_inputs():
    assert LearningConfig(predictor="rbf").make_predictor().radius_column == 1
    assert LearningConfig(predictor="rbf",
                          predictor_inputs="polar").make_predictor().radius_column is None
    narx = LearningConfig(predictor="narx").make_predictor()
    assert narx.radius_column == 1 and narx.action_columns == (0,)  # φ-only: no r to encode
    told = LearningConfig(predictor="rbf",
                          predictor_options={"radius_column": None}).make_predictor()
    assert told.radius_column is None


def test_schedule_follows_the_ladder_from_the_start_scale():
    config = LearningConfig(scale_ladder=(0.3, 0.5, 0.7, 0.8), target_scale=0.8,
                            episodes_per_scale=5, final_episodes=10)
    assert config.schedule(0.3) == [(0.3, 5), (0.5, 5), (0.7, 5), (0.8, 10)]
    assert config.schedule(0.6) == [(0.6, 5), (0.7, 5), (0.8, 10)]
    assert LearningConfig(scale_ladder=()).schedule(0.5) == [(0.5, 3)]
    assert config.probes() == [0.8, 0.7, 0.5, 0.3, 0.2, 0.1]
    assert LearningConfig.from_dict(config.to_dict()) == config


def test_the_pressure_term_adds_the_foot_forces_to_the_state_and_the_objective():
    config = LearningConfig(pressure_weight=2500.0)
    assert config.sensors == ("gyro", "foot_forces")
    assert LearningConfig().sensors == ("gyro",)
    states = np.zeros((2, 11))
    states[1, 3:7] = [10.0, 10.0, 0.0, 0.0]  # the left foot's load all on its front sensors
    np.testing.assert_allclose(config.make_objective()(states)[0], 0.0)
    assert config.make_objective()(states)[1] > 1.0


def test_tempo_is_natural_by_default_and_the_acceleration_limit_a_positive_recorded_setting():
    config = LearningConfig()
    assert config.tempo == "natural"
    assert config.acceleration_limit == DEFAULT_ACCELERATION_LIMIT
    assert LearningConfig(tempo="natural", acceleration_limit=20.0).to_dict()[
        "acceleration_limit"] == 20.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(LearningError, match=r"acceleration_limit is .*expected > 0 rad/s²"):
            LearningConfig(acceleration_limit=bad)
