"""hoap2-play: a learned plan played again, on the nominal robot, a perturbed one and one behind
a bridge (real MuJoCo, real sockets)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hoap2_description.exitcodes import ExitCode
from hoap2_description.sensors import SensorLog
from planner.config import LearningConfig
from planner.pipeline import learn_setup, prepare_motion
from planner.play import main, play

SHORT = LearningConfig(cycles_per_episode=2, hold_duration=0.1, transition_duration=0.3,
                       settle=0.1, episodes_per_scale=1, scale_ladder=(), start_scale=1.0)


@pytest.fixture(scope="module")
def learned(sway_motion, tmp_path_factory):
    """A short learning run's output directory (plan.npz, subspace.npz, report.json)."""
    out = tmp_path_factory.mktemp("learned")
    result = learn_setup(prepare_motion(sway_motion(0.5)), out, SHORT, plots=False,
                         replay=False, progress=False)
    assert result.plan is not None
    return out, result.report


def test_playing_the_plan_on_sim_repeats_the_learned_run(learned, capsys):
    out, report = learned
    learned_run = report["runs"][report["learned_run"]]
    assert main([str(out / "plan.npz")]) == ExitCode.SUCCESS
    printed = capsys.readouterr().out
    assert "robot             sim" in printed and "fell              no" in printed
    result = play(out / "plan.npz")
    # the same plan, settings, robot and seed: the same run, to the bit
    for key in ("gyro_rms", "distance", "steps", "yaw_drift_deg", "fell"):
        assert result.run.summary[key] == learned_run[key], key


def test_playing_on_a_perturbed_robot_keeps_its_perturbations_apart(learned, tmp_path):
    out, _ = learned
    assert main([str(out / "plan.npz"), "--robot", "sim-gap:1", "--out", str(tmp_path),
                 "--cycles", "3"]) == ExitCode.SUCCESS
    summary = json.loads((tmp_path / "play.json").read_text())
    gap = json.loads((tmp_path / "robot_gap.json").read_text())
    assert summary["robot"] == "sim-gap:1" and summary["cycles"] == 3
    assert not summary["fell"] and not summary["fell_detected"]
    assert np.isfinite(summary["distance"])  # the ground truth's
    log = SensorLog.load(tmp_path / "log.npz")
    assert np.isnan(log.base_pose).all()  # what the robot reported: no trunk pose
    assert log.metadata["robot"] == "sim-gap:1"
    text = (tmp_path / "play.json").read_text() + json.dumps(log.metadata)
    drawn = [str(gap[k])[:8] for k in ("friction_scale", "servo_stiffness_scale",
                                        "servo_damping_scale")]
    assert "delay" not in text and not any(value in text for value in drawn)
    nominal = play(out / "plan.npz", cycles=3).run.summary
    assert summary["gyro_rms"] != nominal["gyro_rms"]  # another robot, another run


def test_bad_input_and_usage_get_their_exit_statuses(learned, tmp_path, capsys):
    out, _ = learned
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(out / "plan.npz", alone / "plan.npz")
    assert main([str(alone / "plan.npz")]) == ExitCode.ERROR
    assert "subspace.npz: not found" in capsys.readouterr().err
    assert main([str(out / "plan.npz"), "--robot", "sim-gap:one"]) == ExitCode.ERROR
    assert "sim-gap:SEED" in capsys.readouterr().err
    assert main([str(out / "plan.npz"), "--robot", "bridge", "localhost"]) == ExitCode.ERROR
    assert "HOST:PORT" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main([str(out / "plan.npz"), "--out", str(tmp_path / "file")]) == ExitCode.ERROR
    assert "is a file" in capsys.readouterr().err
    for usage in (["--robot", "sim", "extra"], ["--cycles", "0"]):
        with pytest.raises(SystemExit) as exited:
            main([str(out / "plan.npz"), *usage])
        assert exited.value.code == ExitCode.USAGE


def test_playing_on_the_emulated_robot_behind_a_bridge(learned, tmp_path):
    from hw.bridge import BridgeServer
    from sim.bridge_adapter import SimulationAdapter

    out, _ = learned
    adapter = SimulationAdapter()
    adapter.open()
    try:
        with BridgeServer(adapter) as server:
            host, port = server.address
            assert main([str(out / "plan.npz"), "--robot", "bridge", f"{host}:{port}",
                         "--out", str(tmp_path)]) == ExitCode.SUCCESS
    finally:
        adapter.close()
    log = SensorLog.load(tmp_path / "log.npz")
    summary = json.loads((tmp_path / "play.json").read_text())
    assert summary["robot"] == f"bridge {host}:{port}" and not summary["fell"]
    assert not (tmp_path / "robot_gap.json").exists()
    assert len(log) == len(play(out / "plan.npz").run.log)  # the whole run, period by period
    assert np.isfinite(log.gyro).all() and summary["steps"] == summary["steps"] // 1


def test_a_robot_without_a_trunk_pose_behind_a_bridge_reports_its_distance_as_unknown(
        learned, tmp_path, capsys):
    """``--robot "bridge HOST:PORT"`` as one argument, lockstep, on an emulated perturbed
    robot: the figures are what it reports, so distance and yaw are unknown, not 0.000 m."""
    from hw.bridge import BridgeServer
    from sim.bridge_adapter import SimulationAdapter

    out, _ = learned
    adapter = SimulationAdapter(robot="sim-gap:1")
    adapter.open()
    try:
        with BridgeServer(adapter) as server:
            host, port = server.address
            code = main([str(out / "plan.npz"), "--robot", f"bridge {host}:{port}",
                         "--pacing", "lockstep", "--cycles", "2", "--out", str(tmp_path)])
    finally:
        adapter.close()
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "play.json").read_text())
    assert code == (ExitCode.FELL if summary["fell"] else ExitCode.SUCCESS)
    assert summary["distance"] is None and summary["yaw_drift_deg"] is None
    assert "distance, drift, yaw  unknown (the robot reports no trunk pose)" in printed
    assert "0.000 m" not in printed and isinstance(summary["steps"], int)
