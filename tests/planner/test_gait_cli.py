"""``hoap2-gait``: a short walk end to end, its saved files, and its refusals."""

from __future__ import annotations

import json

import pytest

from hoap2_description import JointTrajectory
from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions, software_versions_line
from hoap2_description.sensors import SensorLog
from planner.gait_cli import main


def test_short_walk_prints_the_report_and_saves_both_files(tmp_path, capsys):
    trajectory_path, log_path = tmp_path / "walk.npz", tmp_path / "log.npz"
    status = main(["--steps", "4", "--save-trajectory", str(trajectory_path),
                   "--save-log", str(log_path)])
    out = capsys.readouterr().out
    assert status == 0
    assert "steps             4 (left 2, right 2)" in out
    assert "fell              no" in out
    assert software_versions_line() in out.splitlines()
    trajectory, log = JointTrajectory.load(trajectory_path), SensorLog.load(log_path)
    assert trajectory.metadata["parameters"]["n_steps"] == 4
    assert len(log) == trajectory.n_frames


def test_json_output_is_strict_json(capsys):
    assert main(["--steps", "2", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out, parse_constant=lambda name: 1 / 0)
    assert figures["report"]["steps"] == 2
    assert figures["report"]["fall_time"] is None
    assert figures["gains"]["kp"] == 300.0
    assert figures["software_versions"] == software_versions()


def test_impossible_parameters_exit_non_zero_and_save_nothing(tmp_path, capsys):
    path = tmp_path / "walk.npz"
    assert main(["--foot-width", "0.07", "--save-trajectory", str(path)]) == 1
    assert "foot_width" in capsys.readouterr().err
    assert not path.exists()


def test_a_walk_that_falls_exits_4_not_the_usage_status(capsys):
    """Servos too weak to hold the robot up: it falls at once (exit 4; argparse's usage errors
    keep 2)."""
    assert main(["--steps", "2", "--kp", "5", "--kv", "0.5"]) == ExitCode.FELL == 4
    assert "fell              yes" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["--steps", "two"])
    assert exit_.value.code == ExitCode.USAGE
