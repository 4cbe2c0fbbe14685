"""``hoap2-learn``: exit codes, outputs and errors."""

from __future__ import annotations

import json

from planner.cli import _parser, config_from_args, main
from planner.learning import LearningConfig
from planner.pipeline import MOCAP_LEARNING

SHORT = ["--cycles", "2", "--episodes", "1", "--scales", "", "--start-scale", "1.0",
         "--no-plots", "--no-replay", "--quiet"]


def test_learns_a_saved_trajectory_and_prints_the_report(sway_motion, tmp_path, capsys):
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    code = main([str(path), "--out", str(tmp_path / "out"), *SHORT])
    out = capsys.readouterr().out
    assert code == 0
    assert "final" in out and "gyro RMS x/y/z: initial" in out
    assert (tmp_path / "out" / "plan.npz").exists()
    assert main([str(path), "--out", str(tmp_path / "out"), *SHORT, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["finished"] and report["config"]["cycles_per_episode"] == 2


def test_bad_input_exits_1_naming_the_problem(tmp_path, capsys):
    assert main([str(tmp_path / "missing.npz"), "--out", str(tmp_path / "o"), *SHORT]) == 1
    assert "missing.npz" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "o"), "--episodes", "0", *SHORT[4:]]) == 1
    assert "episodes_per_scale" in capsys.readouterr().err


def test_balance_is_on_by_default_and_can_be_turned_off(sway_motion, tmp_path, capsys):
    def config(*argv):
        return config_from_args(_parser().parse_args(list(argv)))

    assert config().balance and config("walk.bvh").balance
    assert not config("walk.bvh", "--balance", "off").balance
    assert config("--max-phase-change-factor", "0.05").max_phase_change_factor == 0.05
    assert config().learned_plan == "best"
    assert config("--learned-plan", "last").learned_plan == "last"
    assert config().predictor_inputs == "points"
    assert config("--predictor-inputs", "polar").predictor_inputs == "polar"
    assert config("--min-step-fraction", "0").min_step_fraction == 0
    chosen = config("side.bvh", "--contacts", "motion", "--min-clearance", "0.01")
    assert chosen.contacts == "motion" and chosen.balance_options == {"min_clearance": 0.01}
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    assert main([str(path), "--out", str(tmp_path / "out"), *SHORT, "--balance", "off",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["config"]["balance"] is False


def test_a_mocap_file_gets_the_mocap_settings_unless_told_otherwise():
    def config(*argv):
        return config_from_args(_parser().parse_args(list(argv)))

    thesis, mocap = LearningConfig(), config("walk.bvh")
    assert all(getattr(mocap, k) == v for k, v in MOCAP_LEARNING.items())
    assert all(getattr(config(), k) == getattr(thesis, k) for k in MOCAP_LEARNING)
    assert all(getattr(config("walk.npz"), k) == getattr(thesis, k) for k in MOCAP_LEARNING)
    told = config("walk.bvh", "--pressure-weight", "0", "--epsilon-phase-rule", "max")
    assert told.pressure_weight == 0 and told.epsilon_phase_rule == "max"
    assert told.out_of_range_cost == MOCAP_LEARNING["out_of_range_cost"]
