import numpy as np

from planner.accuracy import prediction_accuracy


def test_table_reports_rms_per_axis_against_the_baseline(bowl_rbf, bowl_episodes):
    table = prediction_accuracy(bowl_rbf, bowl_episodes[3:])
    episode = bowl_episodes[3]
    baseline = np.sqrt(np.mean((episode.states[1:-1] - episode.states[2:]) ** 2, axis=0))
    np.testing.assert_allclose(table.rms_baseline, baseline)
    model = np.sqrt(np.mean((bowl_rbf.one_step(episode).states - episode.states[2:]) ** 2,
                            axis=0))
    np.testing.assert_allclose(table.rms_model, model)
    assert table.n_predictions == len(episode) - 2
    text = str(table)
    assert "gyro_z" in text and "next=current" in text
    np.testing.assert_allclose(table.ratio, model / baseline)
