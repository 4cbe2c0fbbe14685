import numpy as np
import pytest

from hoap2_description.exceptions import FileFormatError, SensorLogError
from hoap2_description.fileio import save_archive
from hoap2_description.sensors import (
    FOOT_SENSOR_NAMES,
    FOOT_SENSOR_POSITIONS,
    SensorFrame,
    SensorLog,
)

NAMES = ("left_knee", "right_knee")


def _frame(t):
    return SensorFrame(time=t, q=np.array([t, -t]), gyro=np.array([0.1, 0.2, 0.3]) * t,
                       accel=np.array([0.0, 0.0, 9.81]), foot_forces=np.arange(8.0) + t)


@pytest.fixture
def log():
    times = [0.01, 0.02, 0.03]
    return SensorLog.from_frames(NAMES, [[t, t] for t in times], [_frame(t) for t in times],
                                 {"backend": "test"})


def test_from_frames_stacks_commands_and_readings(log):
    assert len(log) == 3
    np.testing.assert_array_equal(log.time, [0.01, 0.02, 0.03])
    np.testing.assert_array_equal(log.q_cmd[:, 0], log.time)
    np.testing.assert_array_equal(log.q[:, 1], -log.time)
    assert log.gyro.shape == log.accel.shape == (3, 3)
    assert log.foot_forces.shape == (3, 8) and log.base_pose.shape == (3, 7)
    assert np.all(np.isnan(log.base_pose))  # the default: pose unknown
    np.testing.assert_allclose(log.foot_force_totals[0], [0 + 1 + 2 + 3 + 0.04, 4 + 5 + 6 + 7
                                                          + 0.04])
    np.testing.assert_allclose(log.gyro_rms(), np.sqrt(np.mean(log.gyro**2, axis=0)))


def test_from_no_frames_is_an_empty_log():
    empty = SensorLog.from_frames(NAMES, [], [])
    assert len(empty) == 0 and empty.q.shape == (0, 2) and empty.foot_forces.shape == (0, 8)


def test_save_and_load_round_trip(log, tmp_path):
    loaded = SensorLog.load(log.save(tmp_path / "log.npz"))
    assert loaded.joint_names == NAMES
    for name in SensorLog.ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(log, name), err_msg=name)
    assert loaded.metadata == {"backend": "test"}


def test_a_frame_of_the_wrong_width_is_refused():
    frames = [_frame(0.01), _frame(0.02)]
    frames[0].gyro = np.zeros(4)
    frames[1].gyro = np.zeros(4)
    with pytest.raises(SensorLogError, match=r"field 'gyro' has shape \(2, 4\), expected \(2, 3\)"):
        SensorLog.from_frames(NAMES, [[0, 0], [0, 0]], frames)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("q", np.zeros((3, 3)), r"field 'joint_names' has 2 names, expected 3"),
    ("q_cmd", np.zeros((3, 3)), r"field 'q_cmd' has shape \(3, 3\), expected \(3, 2\)"),
    ("accel", np.zeros((2, 3)), r"field 'accel' has shape \(2, 3\), expected \(3, 3\)"),
    ("foot_forces", np.zeros((3, 4)), r"field 'foot_forces' has shape \(3, 4\), expected \(3, 8"),
    ("base_pose", np.zeros((3, 6)), r"field 'base_pose' has shape \(3, 6\), expected \(3, 7\)"),
    ("time", np.zeros((3, 1)), r"field 'time' has shape \(3, 1\), expected \(3,\)"),
    ("time", np.array([0.0, 0.02, 0.01]), r"field 'time' decreases at row 2"),
    ("time", np.array([0.0, np.nan, 0.02]), r"field 'time' decreases at row 1"),
])
def test_inconsistent_logs_are_refused(log, tmp_path, field, value, message):
    arrays = {name: getattr(log, name) for name in SensorLog.ARRAYS} | {field: value}
    with pytest.raises(SensorLogError, match=message):
        SensorLog(NAMES, **arrays)
    path = save_archive(tmp_path / "bad.npz", "SensorLog",
                        {"joint_names": np.array(NAMES), **arrays})
    with pytest.raises(FileFormatError, match=rf"bad\.npz: {message}"):
        SensorLog.load(path)


def test_load_names_a_missing_field(log, tmp_path):
    arrays = {name: getattr(log, name) for name in SensorLog.ARRAYS if name != "gyro"}
    path = save_archive(tmp_path / "short.npz", "SensorLog",
                        {"joint_names": np.array(NAMES), **arrays})
    with pytest.raises(FileFormatError, match=r"short\.npz: missing field 'gyro'"):
        SensorLog.load(path)


def test_foot_sensors_sit_at_the_corners_of_hoap3s_rectangle():
    assert FOOT_SENSOR_POSITIONS.shape == (len(FOOT_SENSOR_NAMES), 2) == (8, 2)
    for name, (x, y) in zip(FOOT_SENSOR_NAMES, FOOT_SENSOR_POSITIONS, strict=True):
        assert x == pytest.approx(0.0415 if "_front_" in name else -0.0415)
        assert y == pytest.approx(0.0235 if name.endswith("_left") else -0.0235)
    with pytest.raises(ValueError, match="read-only"):
        FOOT_SENSOR_POSITIONS[0, 0] = 0.0


def test_command_period_is_the_recorded_one_else_the_first_time_step(synthetic_walk):
    forces, base = synthetic_walk.walk(1)
    log = synthetic_walk.log(forces, base)
    assert log.command_period == synthetic_walk.period
    log.metadata["command_period"] = 0.02  # what the log says wins over its time column
    assert log.command_period == 0.02
    del log.metadata["command_period"]
    assert log.command_period == pytest.approx(synthetic_walk.period)
    single = synthetic_walk.log(forces[:1], base[:1])
    del single.metadata["command_period"]
    with pytest.raises(SensorLogError, match="command period cannot be told"):
        single.command_period  # noqa: B018
