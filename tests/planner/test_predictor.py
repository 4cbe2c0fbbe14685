"""Behaviour every predictor shares (input layout, encoding, range checks, save/load)."""

import warnings

import numpy as np
import pytest

from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import save_archive
from planner.exceptions import NotFittedError, OutOfRangeWarning, ShapeError
from planner.narx import NARX
from planner.predictor import Predictor
from planner.rbf import TimeDelayRBF


@pytest.fixture(scope="module", params=["rbf", "narx"])
def fitted(request, resonant_episodes):
    if request.param == "rbf":
        return TimeDelayRBF(max_kernels=300, seed=1).fit(resonant_episodes[:4])
    return NARX(hidden=6, max_iterations=150, seed=1).fit(resonant_episodes[:4])


def test_predict_matches_the_general_batched_form(fitted, resonant_episodes):
    episode = resonant_episodes[4]
    t = 50
    candidates = episode.actions[t:t + 6]
    fast = fitted.predict(episode.states[t - 1:t + 1], episode.actions[t - 1:t], candidates,
                          warn=False)
    states = np.broadcast_to(episode.states[t - 1:t + 1], (6, 2, 3))
    actions = np.stack([np.vstack([episode.actions[t - 1], c]) for c in candidates])
    np.testing.assert_allclose(fast, fitted.predict_batch(states, actions, warn=False),
                               atol=1e-5)
    assert fast.shape == (6, 3)


def test_rollout_is_closed_loop(fitted, resonant_episodes):
    episode = resonant_episodes[4]
    rolled = fitted.rollout(episode.states[:2], episode.actions[:1], episode.actions[1:30])
    assert rolled.states.shape == (29, 3)
    # the first step sees recorded history only, so it equals the one-step prediction
    np.testing.assert_allclose(rolled.states[0], fitted.one_step(episode).states[0], atol=1e-9)
    # later steps feed predictions back, so they differ from the series-parallel ones
    assert not np.allclose(rolled.states[5:], fitted.one_step(episode).states[4:28])


def test_phase_is_encoded_periodically(fitted, resonant_episodes):
    episode = resonant_episodes[4]
    shifted = episode.actions[60:61].copy()
    shifted[0, 0] += 2 * np.pi
    args = episode.states[59:61], episode.actions[59:60]
    np.testing.assert_allclose(fitted.predict(*args, shifted),
                               fitted.predict(*args, episode.actions[60:61]), atol=1e-9)


def test_out_of_range_inputs_are_counted_and_warned(fitted, resonant_episodes):
    episode = resonant_episodes[4]
    inside = episode.actions[80:81]
    outside = inside.copy()
    outside[0, 1] += 10.0  # radius far beyond anything seen
    args = episode.states[79:81], episode.actions[79:80]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = fitted.predict(*args, np.vstack([inside, outside]), warn=False,
                                return_out_of_range=True)
    assert result.out_of_range[0] == 0
    assert result.out_of_range[1] >= 1
    with pytest.warns(OutOfRangeWarning, match="1 of 2 predictions"):
        fitted.predict(*args, np.vstack([inside, outside]))


def test_save_and_load_round_trip(fitted, resonant_episodes, tmp_path):
    path = fitted.save(tmp_path / "model.npz")
    loaded = Predictor.load(path)
    assert type(loaded) is type(fitted)
    assert loaded.describe() == fitted.describe()
    episode = resonant_episodes[4]
    np.testing.assert_array_equal(loaded.one_step(episode).states,
                                  fitted.one_step(episode).states)


def test_load_rejects_an_unknown_kind_and_missing_fields(tmp_path):
    path = save_archive(tmp_path / "bad.npz", "Predictor", {"x": np.zeros(1)}, {"kind": "Foo"})
    with pytest.raises(FileFormatError, match="field 'kind'"):
        Predictor.load(path)
    path = save_archive(tmp_path / "bad2.npz", "Predictor", {"x": np.zeros(1)},
                        {"kind": "NARX"})
    with pytest.raises(FileFormatError, match="missing field"):
        Predictor.load(path)


def test_unfitted_and_misshaped_calls_raise(fitted):
    with pytest.raises(NotFittedError):
        TimeDelayRBF().predict(np.zeros((2, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(ShapeError, match="state_history has shape"):
        fitted.predict(np.zeros((3, 3)), np.zeros((1, 3)), np.zeros((1, 3)))


def test_action_columns_restrict_the_inputs(resonant_episodes):
    phase_only = NARX(hidden=4, max_iterations=50, action_columns=(0,)).fit(resonant_episodes[:2])
    full = NARX(hidden=4, max_iterations=50).fit(resonant_episodes[:2])
    # order 2: states 6 + encoded past action + past step + candidate + candidate step
    assert len(phase_only.scaling["input_mean"]) == 6 + 2 + 2 + 1
    assert len(full.scaling["input_mean"]) == 6 + 4 + 4 + 3
