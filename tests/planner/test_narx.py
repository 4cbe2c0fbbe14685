import numpy as np
import pytest

from planner.accuracy import prediction_accuracy
from planner.narx import NARX


def test_gradient_matches_central_finite_differences():
    rng = np.random.default_rng(0)
    model = NARX(hidden=5, weight_decay=1e-2)
    inputs, targets = rng.normal(size=(40, 12)), rng.normal(size=(40, 3))
    theta = model.initial_parameters(12, 3, rng) + rng.normal(0, 0.1, 5 * 12 + 5 + 3 * 5 + 3)
    _, gradient = model.loss_and_gradient(theta, inputs, targets)
    step = 1e-6
    numeric = np.array([
        (model.loss_and_gradient(theta + step * e, inputs, targets)[0]
         - model.loss_and_gradient(theta - step * e, inputs, targets)[0]) / (2 * step)
        for e in np.eye(len(theta))])
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-8)


@pytest.fixture(scope="module")
def resonant_narx(resonant_episodes):
    return NARX(hidden=8, max_iterations=400, seed=0).fit(resonant_episodes[:4])


def test_fits_a_known_dynamical_system_and_beats_next_equals_current(resonant_narx,
                                                                     resonant_episodes):
    table = prediction_accuracy(resonant_narx, resonant_episodes[4:])
    assert np.all(table.ratio < 0.7), str(table)
    assert resonant_narx.fit_info["training_loss"] > 0


def test_closed_loop_rollout_tracks_the_system(resonant_narx, resonant_episodes):
    episode = resonant_episodes[4]
    rolled = resonant_narx.rollout(episode.states[:2], episode.actions[:1],
                                   episode.actions[1:200])
    error = np.sqrt(np.mean((rolled.states - episode.states[2:201]) ** 2, axis=0))
    spread = np.std(episode.states[2:201], axis=0)
    assert np.all(error < 0.6 * spread)


def _windows(model, episodes):
    from planner.narx import ClosedLoopWindows
    from planner.predictor import as_episodes

    episodes = as_episodes(episodes)
    model.fit(episodes)  # sets the scaling the windows are built in
    inputs, current, following, groups = model._rows(episodes)
    scaled = (inputs - model.scaling["input_mean"]) / model.scaling["input_std"]
    return ClosedLoopWindows.of(model, scaled, (following - current)
                                / model.scaling["target_std"], groups)


def test_closed_loop_gradient_matches_central_finite_differences(resonant_episodes):
    rng = np.random.default_rng(1)
    model = NARX(hidden=3, weight_decay=1e-2, max_iterations=5, parallel_horizon=6,
                 parallel_iterations=1)
    windows = _windows(model, [(e.states[:40], e.actions[:40]) for e in resonant_episodes[:2]])
    assert windows.fixed.shape[:2] == (2 * 11, 6)  # 38 rows an episode: starts 0, 3 … 30
    theta = np.concatenate([model._weights()[k].ravel() for k in model.weight_fields])
    theta = theta + rng.normal(0, 0.1, len(theta))
    _, gradient = model.closed_loop_loss_and_gradient(theta, windows)
    step = 1e-6
    numeric = np.array([
        (model.closed_loop_loss_and_gradient(theta + step * e, windows)[0]
         - model.closed_loop_loss_and_gradient(theta - step * e, windows)[0]) / (2 * step)
        for e in np.eye(len(theta))])
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-9)


def test_parallel_refinement_lowers_the_closed_loop_error(resonant_episodes):
    episode = resonant_episodes[4]

    def closed_loop_error(model):
        rolled = model.rollout(episode.states[:2], episode.actions[:1], episode.actions[1:300],
                               warn=False)
        return np.sqrt(np.mean((rolled.states - episode.states[2:301]) ** 2))

    settings = {"hidden": 5, "max_iterations": 200, "seed": 0}
    series = NARX(**settings).fit(resonant_episodes[:2])
    parallel = NARX(**settings, parallel_horizon=40, parallel_iterations=100).fit(
        resonant_episodes[:2])
    info = parallel.fit_info
    assert info["closed_loop_loss"] < info["closed_loop_loss_before"]
    assert closed_loop_error(parallel) < closed_loop_error(series)
