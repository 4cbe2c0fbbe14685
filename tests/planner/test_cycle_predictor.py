"""The step predictors as whole-cycle predictors: batched closed-loop rollouts."""

import numpy as np
import pytest

from planner.cycle_predictor import (
    CyclePredictor,
    RangeReportingCyclePredictor,
    RolloutCyclePredictor,
)
from planner.episode import Episode
from planner.exceptions import InvalidEpisodeError, ShapeError
from planner.narx import NARX
from planner.rbf import TimeDelayRBF

STEP_PREDICTORS = {"rbf": lambda: TimeDelayRBF(max_kernels=300, seed=1),
                   "narx": lambda: NARX(hidden=6, max_iterations=150, seed=1)}


@pytest.fixture(scope="module", params=sorted(STEP_PREDICTORS))
def fitted(request, resonant_episodes):
    return STEP_PREDICTORS[request.param]().fit(resonant_episodes[:4])


def test_batched_cycles_match_the_predictors_own_rollout(fitted, resonant_episodes):
    held_out = resonant_episodes[4]
    context = Episode(held_out.states[:200], held_out.actions[:200])
    # three candidates of different lengths, one far off the data
    cycles = [held_out.actions[200:260], held_out.actions[300:341],
              held_out.actions[400:470] + np.array([0.0, 3.0, 0.0])]
    cycle_predictor = RolloutCyclePredictor(fitted)
    assert isinstance(cycle_predictor, CyclePredictor)
    assert isinstance(cycle_predictor, RangeReportingCyclePredictor)
    predicted = cycle_predictor.rollout_cycles(context, cycles)
    order = fitted.order
    for cycle, prediction in zip(cycles, predicted, strict=True):
        direct = fitted.rollout(context.states[200 - order:], context.actions[200 - order:199],
                                cycle, warn=False)
        assert prediction.states.shape == (len(cycle), 3)
        np.testing.assert_allclose(prediction.states, direct.states, atol=1e-6)
        np.testing.assert_array_equal(prediction.out_of_range, direct.out_of_range)
    # (the first step of cycle 0 jumps over the context's last action, so it may be outside)
    assert predicted[2].out_of_range.all() and not predicted[0].out_of_range[1:].any()
    states = cycle_predictor.predict_cycles(context, cycles)
    np.testing.assert_array_equal(states[1], predicted[1].states)


def test_the_context_decides_the_prediction(fitted, resonant_episodes):
    held_out = resonant_episodes[4]
    cycle = held_out.actions[200:240]
    cycle_predictor = RolloutCyclePredictor(fitted)
    early = cycle_predictor.predict_cycles(Episode(held_out.states[:100],
                                                   held_out.actions[:100]), [cycle])[0]
    late = cycle_predictor.predict_cycles(Episode(held_out.states[:200],
                                                  held_out.actions[:200]), [cycle])[0]
    assert not np.allclose(early[:3], late[:3])


def test_bad_cycles_and_contexts_are_refused(fitted, resonant_episodes):
    held_out = resonant_episodes[4]
    context = Episode(held_out.states[:50], held_out.actions[:50])
    cycle_predictor = RolloutCyclePredictor(fitted)
    with pytest.raises(ShapeError, match="cycle 1 has shape"):
        cycle_predictor.predict_cycles(context, [held_out.actions[:5], np.zeros((4, 2))])
    with pytest.raises(InvalidEpisodeError, match="at least the predictor's order"):
        cycle_predictor.predict_cycles(Episode(held_out.states[:1], held_out.actions[:1]),
                                       [held_out.actions[:5]])
    assert cycle_predictor.predict_cycles(context, []) == []
