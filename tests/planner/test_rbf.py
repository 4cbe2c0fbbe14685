import numpy as np
import pytest

from planner.accuracy import prediction_accuracy
from planner.rbf import TimeDelayRBF, _kmeans_pp, _spacing


@pytest.fixture(scope="module")
def resonant_rbf(resonant_episodes):
    return TimeDelayRBF(max_kernels=400, seed=2).fit(resonant_episodes[:4])


def test_fits_a_known_dynamical_system_and_beats_next_equals_current(resonant_rbf,
                                                                     resonant_episodes):
    table = prediction_accuracy(resonant_rbf, resonant_episodes[4:])
    # noise is 0.002 rad/s; "next = current" is 4–10× worse than that
    assert np.all(table.ratio < 0.5), str(table)
    assert np.all(table.rms_model < 0.004), str(table)


def test_kernel_count_and_ridge_are_chosen_on_held_out_rows(resonant_rbf):
    info = resonant_rbf.fit_info
    assert info["kernels_seeded"] == 400
    assert info["n_kernels"] in {100, 200, 400}
    assert len(resonant_rbf.centres) == info["n_kernels"]
    assert resonant_rbf.weights.shape == (1 + resonant_rbf.centres.shape[1] + info["n_kernels"],
                                          3)
    best = min(info["validation"], key=lambda row: row["rms_scaled"])
    assert (best["n_kernels"], best["ridge"]) == (info["n_kernels"], info["ridge"])


def test_fit_is_seeded(resonant_episodes):
    first = TimeDelayRBF(n_kernels=50, seed=5).fit(resonant_episodes[:2])
    second = TimeDelayRBF(n_kernels=50, seed=5).fit(resonant_episodes[:2])
    other = TimeDelayRBF(n_kernels=50, seed=6).fit(resonant_episodes[:2])
    np.testing.assert_array_equal(first.weights, second.weights)
    assert not np.array_equal(first.centres, other.centres)


def test_truncated_fast_path_stays_within_its_bound(resonant_rbf, resonant_episodes):
    episode = resonant_episodes[4]
    candidates = episode.actions[100:140] + np.array([0.0, 0.05, -0.03])
    args = episode.states[99:101], episode.actions[99:100]
    exact = TimeDelayRBF(max_kernels=400, seed=2, truncation=0.0).fit(resonant_episodes[:4])
    bound = resonant_rbf.truncation * resonant_rbf.scaling["target_std"]
    difference = np.abs(resonant_rbf.predict(*args, candidates, warn=False)
                        - exact.predict(*args, candidates, warn=False))
    assert np.all(difference <= bound + 1e-12)


def test_kmeans_pp_spreads_centres_and_widths_follow_the_spacing():
    rng = np.random.default_rng(0)
    clusters = np.repeat(np.eye(4) * 10, 50, axis=0) + rng.normal(0, 0.1, (200, 4))
    centres = _kmeans_pp(clusters, 4, np.random.default_rng(1))
    # D² sampling puts one centre in each of the four far-apart clusters
    assert len({int(np.argmax(c)) for c in centres}) == 4
    widths = _spacing(centres)
    assert np.all(widths > 10)  # clusters are ~14 apart
