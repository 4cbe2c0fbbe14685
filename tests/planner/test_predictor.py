"""Behaviour every predictor shares (input layout, encoding, range checks, save/load)."""

import warnings

import numpy as np
import pytest

from hoap2_description.exceptions import FileFormatError
from hoap2_description.fileio import save_archive
from planner.episode import Episode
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


def speed_drive(speed: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(T, 3) input of ``posture_speed_gyro`` for posture speeds and phases (T,)."""
    return np.column_stack([10 * speed, 50 * speed**2, 10 * speed * np.cos(phase)])


def posture_speed_gyro(actions: np.ndarray) -> np.ndarray:
    """(T, 3) "gyro" driven by how far the point (r cos φ, r sin φ) moved in the last step,
    s_{t+1} = 0.6 s_t + drive: a system that, like the robot, feels the posture's speed, not φ
    and r separately."""
    speed = np.r_[0.0, np.linalg.norm(np.diff(plane_points(actions), axis=0), axis=1)]
    drive = speed_drive(speed, actions[:, 0])
    states = np.zeros((len(actions), 3))
    for t in range(len(actions) - 1):
        states[t + 1] = 0.6 * states[t] + drive[t]
    return states


def plane_points(actions: np.ndarray) -> np.ndarray:
    """(T, 2) points (r cos φ, r sin φ) of (T, ≥ 2) coordinates [φ, r, …]."""
    return actions[:, 1:2] * np.column_stack([np.cos(actions[:, 0]), np.sin(actions[:, 0])])


@pytest.fixture(scope="module")
def retimed_episodes():
    """Three episodes of ``posture_speed_gyro`` on one loop (r ≈ 1) run at random phase rates."""
    rng = np.random.default_rng(5)
    out = []
    for _ in range(3):
        phase = np.cumsum(rng.uniform(0.01, 0.15, 1500))
        actions = np.column_stack([np.mod(phase, 2 * np.pi), 1 + 0.02 * rng.normal(size=1500),
                                   0.1 * np.sin(phase)])
        out.append(Episode(posture_speed_gyro(actions), actions))
    return out


def test_radius_column_encodes_phase_and_radius_as_a_point(retimed_episodes):
    model = TimeDelayRBF(max_kernels=100, seed=1, radius_column=1).fit(retimed_episodes[:1])
    actions = retimed_episodes[0].actions
    points = np.column_stack([plane_points(actions), actions[:, 2]])
    # order 2: states 6, then the past point, the candidate point and its step (3 each)
    mean = model.scaling["input_mean"]
    assert len(mean) == 6 + 3 * 3
    np.testing.assert_allclose(mean[6:9], points[:-2].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(mean[9:12], points[1:-1].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(mean[12:15], np.diff(points, axis=0)[:-1].mean(axis=0),
                               atol=1e-12)
    assert model.describe()["radius_column"] == 1
    with pytest.raises(ShapeError, match="radius_column"):
        TimeDelayRBF(radius_column=0)
    # a φ-only model keeps (cos φ, sin φ): r is not among its inputs
    phase_only = NARX(hidden=2, max_iterations=5, action_columns=(0,), radius_column=1)
    assert len(phase_only.fit(retimed_episodes[:1]).scaling["input_mean"]) == 6 + 2 + 2 + 1


def test_a_point_encoded_model_carries_retiming_over_to_a_smaller_loop(retimed_episodes):
    """Trained only on one loop re-timed, asked about the loop shrunk to 0.6 at the same phase
    rate (a slower posture, so a calmer one): the point encoding ranks it below the full loop
    and near the truth; the polar encoding, for which r = 0.6 is a new input, does not."""
    episode, t = retimed_episodes[0], 400
    models = {column: TimeDelayRBF(max_kernels=300, seed=1, radius_column=column).fit(
        retimed_episodes) for column in (None, 1)}
    predictions, truths = {}, {}
    for radius in (1.0, 0.6):
        past = episode.actions[t - 1:t].copy()
        past[:, 1] = radius
        phase = np.mod(past[0, 0] + 0.1, 2 * np.pi)
        candidate = np.array([[phase, radius, 0.1 * np.sin(phase)]])
        speed = np.linalg.norm(plane_points(candidate) - plane_points(past), axis=1)
        truths[radius] = 0.6 * episode.states[t] + speed_drive(speed, candidate[:, 0])[0]
        for column, model in models.items():
            predictions[column, radius] = model.predict(episode.states[t - 1:t + 1], past,
                                                        candidate, warn=False)[0]
    assert np.all(predictions[1, 0.6] < predictions[1, 1.0])
    point_error = np.abs(predictions[1, 0.6] - truths[0.6])
    polar_error = np.abs(predictions[None, 0.6] - truths[0.6])
    assert np.all(point_error < 0.2 * truths[0.6])
    assert np.all(point_error < polar_error)
