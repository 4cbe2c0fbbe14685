import numpy as np
import pytest

from hoap2_description.fileio import software_versions, software_versions_line
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS, index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hoap2_description.trajectory import JointTrajectory
from sim import cli


def test_default_holds_the_home_pose_and_prints_the_summary(tmp_path, capsys):
    assert cli.main(["--hold", "1", "--log", str(tmp_path / "hold.npz")]) == 0
    out = capsys.readouterr().out
    for line in ("duration        1.00 s", "fell            no", "base drift", "gyro RMS x/y/z",
                 "foot force L/R", software_versions_line()):
        assert line in out
    log = SensorLog.load(tmp_path / "hold.npz")
    assert len(log) == 100
    np.testing.assert_allclose(log.q_cmd, np.tile(home_pose(), (100, 1)))
    assert log.metadata["source"] == "home pose"


def test_replays_a_trajectory_resampled_to_the_command_rate(tmp_path, capsys):
    """A 50 Hz trajectory of the 20 walking joints: a knee bend and back over 2 s."""
    rate, frames = 50.0, 101
    q = np.tile(home_pose()[index_of(WALKING_JOINTS)], (frames, 1))
    bend = 0.2 * np.sin(np.linspace(0, np.pi, frames))
    for side in ("left", "right"):
        for name, gain in ((f"{side}_hip_pitch", -1), (f"{side}_knee", 2),
                           (f"{side}_ankle_pitch", -1)):
            q[:, WALKING_JOINTS.index(name)] += gain * bend
    path = JointTrajectory(WALKING_JOINTS, rate, q).save(tmp_path / "bend.npz")
    assert cli.main([str(path), "--log", str(tmp_path / "log.npz")]) == 0
    log = SensorLog.load(tmp_path / "log.npz")
    assert len(log) == 201  # 0 .. 2 s every 10 ms
    knee = JOINT_NAMES.index("left_knee")
    assert log.q_cmd[100, knee] == pytest.approx(home_pose()[knee] + 0.4)
    assert log.q[:, knee].max() > home_pose()[knee] + 0.35
    assert "fell            no" in capsys.readouterr().out


def test_summary_reports_a_fall():
    from sim.simulation import Simulation

    simulation = Simulation()
    simulation.apply_push([0.0, -50.0, 0.0], 0.2)
    values = cli.summary(simulation.run(np.tile(home_pose(), (150, 1))))
    assert values["fell"] and 0.1 < values["fall_time"] < 1.5
    assert values["gyro_rms"][0] > 0.5
    assert values["software_versions"] == software_versions()
    # measured up to the fall: the frames on the floor after it are left out
    assert values["measured_duration"] == pytest.approx(values["fall_time"], abs=0.011)
    assert values["measured_duration"] < values["duration"] == pytest.approx(1.5)
    assert "figures below up to the fall" in cli.format_summary(values)


def test_bad_input_exits_non_zero_naming_the_file(tmp_path, capsys):
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not an archive")
    assert cli.main([str(bad)]) == 1
    assert "broken.npz" in capsys.readouterr().err
    assert cli.main([str(tmp_path / "missing.npz")]) == 1
    assert "missing.npz" in capsys.readouterr().err
    assert cli.main(["--hold", "0"]) == 1


def test_every_option_is_explained_in_the_help(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert out.startswith("usage: hoap2-sim ")
    assert "seed of the sensor noise" in out
