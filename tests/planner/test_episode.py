import numpy as np
import pytest

from hoap2_description.sensors import SensorFrame, SensorLog
from planner.episode import Episode, as_episodes
from planner.exceptions import InvalidEpisodeError


def test_default_state_names_are_gyro_axes():
    episode = Episode(np.zeros((5, 3)), np.zeros((5, 2)))
    assert episode.state_names == ("gyro_x", "gyro_y", "gyro_z")
    assert len(episode) == 5


@pytest.mark.parametrize(("states", "actions", "message"), [
    (np.zeros((5, 3)), np.zeros((4, 2)), "one action per state"),
    (np.zeros(5), np.zeros((5, 2)), "must be 2-D"),
    (np.array([[0, 0, np.nan]] * 5), np.zeros((5, 2)), "states is not finite at row 0"),
])
def test_bad_episodes_are_rejected_with_the_field(states, actions, message):
    with pytest.raises(InvalidEpisodeError, match=message):
        Episode(states, actions)


def test_episodes_must_agree_in_width():
    with pytest.raises(InvalidEpisodeError, match="episode 1"):
        as_episodes([(np.zeros((5, 3)), np.zeros((5, 2))), (np.zeros((5, 3)), np.zeros((5, 3)))])


def test_from_sensor_log_pairs_each_command_with_the_reading_before_it():
    frames = [SensorFrame(time=0.01 * k, q=np.zeros(2), gyro=np.full(3, k), accel=np.zeros(3),
                          foot_forces=np.full(8, 10.0 * k)) for k in range(6)]
    log = SensorLog.from_frames(("right_knee", "left_knee"), np.zeros((6, 2)), frames)
    coords = np.column_stack([np.arange(6) * 0.1, np.ones(6), np.zeros(6)])
    episode = Episode.from_sensor_log(log, coords, sensors=("gyro", "foot_forces"))
    assert episode.states.shape == (5, 11)
    assert episode.state_names[:3] == ("gyro_x", "gyro_y", "gyro_z")
    # action k+1 was chosen after reading k: states[j] = reading j, actions[j] = command j + 1
    np.testing.assert_array_equal(episode.states[:, 0], np.arange(5))
    np.testing.assert_array_equal(episode.actions[:, 0], np.arange(1, 6) * 0.1)
    with pytest.raises(InvalidEpisodeError, match="'gyro' first"):
        Episode.from_sensor_log(log, coords, sensors=("accel",))
