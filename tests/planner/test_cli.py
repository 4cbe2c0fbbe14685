"""``hoap2-learn``: exit codes, outputs and errors."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions_line
from planner.cli import NOT_FLAGS, _parser, config_from_args, main
from planner.config import LearningConfig
from planner.pipeline import MOCAP_LEARNING

# argv → the settings that differ from LearningConfig()'s, as the hand-written parser gave
# them before the flags were generated from LearningConfig (to_dict form).
OLD_FLAGS = [
    ([], {}),
    (['walk.bvh'],
     {'epsilon_phase_rule': 'median', 'out_of_range_cost': 1.0, 'pressure_weight': 1000.0}),
    (['walk.npz'], {}),
    (['--mode', 'full'], {'mode': 'full'}),
    (['--predictor', 'narx'], {'predictor': 'narx'}),
    (['--predictor-inputs', 'polar'], {'predictor_inputs': 'polar'}),
    (['--optimiser', 'brute_force'], {'optimiser': 'brute_force'}),
    (['--episodes', '5'], {'episodes_per_scale': 5}),
    (['--final-episodes', '10'], {'final_episodes': 10}),
    (['--cycles', '4'], {'cycles_per_episode': 4}),
    (['--target-scale', '0.8'], {'target_scale': 0.8}),
    (['--start-scale', '0.5', '--target-scale', '0.5'], {'target_scale': 0.5, 'start_scale': 0.5}),
    (['--scales', '0.3,0.5,0.7,0.8', '--target-scale', '0.8'],
     {'target_scale': 0.8, 'scale_ladder': [0.3, 0.5, 0.7, 0.8]}),
    (['--scales', ''], {'scale_ladder': []}),
    (['--epsilon-phase-factor', '3'], {'epsilon_phase_factor': 3.0}),
    (['--epsilon-phase-rule', 'median'], {'epsilon_phase_rule': 'median'}),
    (['walk.bvh', '--epsilon-phase-rule', 'max'],
     {'out_of_range_cost': 1.0, 'pressure_weight': 1000.0}),
    (['--pressure-weight', '2500'], {'pressure_weight': 2500.0}),
    (['walk.bvh', '--pressure-weight', '0'],
     {'epsilon_phase_rule': 'median', 'out_of_range_cost': 1.0}),
    (['--out-of-range-cost', '1'], {'out_of_range_cost': 1.0}),
    (['walk.c3d', '--out-of-range-cost', '0.5'],
     {'epsilon_phase_rule': 'median', 'out_of_range_cost': 0.5, 'pressure_weight': 1000.0}),
    (['--min-phase-step-factor', '0.25'], {'min_phase_step_factor': 0.25}),
    (['--epsilon-offsets', '0.3'], {'epsilon_offsets': 0.3}),
    (['--balance', 'off'], {'balance': False}),
    (['walk.bvh', '--balance', 'on'],
     {'epsilon_phase_rule': 'median', 'out_of_range_cost': 1.0, 'pressure_weight': 1000.0}),
    (['--max-phase-change-factor', '0.05'], {'max_phase_change_factor': 0.05}),
    (['--contacts', 'motion'], {'contacts': 'motion'}),
    (['--min-clearance', '0.01'],
     {'balance_options': {'low_lift_share': 0.5, 'min_clearance': 0.01}}),
    (['--learned-plan', 'last'], {'learned_plan': 'last'}),
    (['--min-step-fraction', '0'], {'min_step_fraction': 0.0}),
    (['--seed', '3'], {'seed': 3}),
    (['side.bvh', '--dims', '20', '--embedding', 'spline', '--predictor', 'narx', '--start-scale',
     '0.5', '--target-scale', '0.5', '--scales', '', '--episodes', '5', '--contacts', 'motion',
     '--min-clearance', '0.01', '--max-phase-change-factor', '0.05'],
     {'predictor': 'narx', 'epsilon_phase_rule': 'median', 'max_phase_change_factor': 0.05,
      'out_of_range_cost': 1.0, 'pressure_weight': 1000.0, 'target_scale': 0.5, 'scale_ladder': [],
      'episodes_per_scale': 5, 'start_scale': 0.5,
      'balance_options': {'low_lift_share': 0.5, 'min_clearance': 0.01},
      'contacts': 'motion'}),
    (['--out', 'o', '--no-plots', '--no-replay', '--json', '--quiet'], {}),
]
SHORT = ["--cycles", "2", "--episodes", "1", "--scales", "", "--start-scale", "1.0",
         "--no-plots", "--no-replay", "--quiet"]


def test_a_learned_motion_that_stands_without_stepping_exits_5(sway_motion, tmp_path, capsys):
    """The sway rocks from sole to sole without lifting one: it learns, but does not step."""
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    code = main([str(path), "--out", str(tmp_path / "out"), *SHORT])
    out = capsys.readouterr().out
    assert code == ExitCode.DID_NOT_STEP == 5
    assert "final" in out and "gyro RMS x/y/z: initial" in out and "stepping: no" in out
    assert software_versions_line() in out.splitlines()
    assert (tmp_path / "out" / "plan.npz").exists()
    assert main([str(path), "--out", str(tmp_path / "out"), *SHORT, "--json"]) == 5
    report = json.loads(capsys.readouterr().out)
    assert report["finished"] and report["config"]["cycles_per_episode"] == 2
    assert not report["runs"][report["learned_run"]]["stepping"]


def test_the_reference_gait_learns_to_step_and_exits_0(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "out"), *SHORT]) == ExitCode.SUCCESS
    assert "stepping: yes" in capsys.readouterr().out


def test_a_learned_motion_that_falls_exits_4(sway_motion, tmp_path, capsys):
    path = sway_motion(1.0).save(tmp_path / "sway.npz")  # falls at full scale, unbalanced
    assert main([str(path), "--out", str(tmp_path / "out"), *SHORT, "--balance", "off",
                 "--json"]) == ExitCode.FELL == 4
    report = json.loads(capsys.readouterr().out)
    assert report["runs"][report["learned_run"]]["fell"]


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--mode", "sideways"])
    assert exit_.value.code == ExitCode.USAGE == 2
    assert "invalid choice" in capsys.readouterr().err


def test_an_out_that_is_a_file_is_refused_before_any_run(tmp_path, capsys):
    taken = tmp_path / "report.txt"
    taken.write_text("mine")
    started = time.perf_counter()
    assert main(["--out", str(taken), *SHORT]) == ExitCode.ERROR
    assert time.perf_counter() - started < 2.0  # not even the reference gait was generated
    assert "report.txt is a file: expected a directory" in capsys.readouterr().err
    assert taken.read_text() == "mine"
    assert main(["--out", str(taken / "out"), *SHORT]) == ExitCode.ERROR
    assert main(["--out", "/sys/hoap2-learn-out", *SHORT]) == ExitCode.ERROR
    assert "cannot write in /sys" in capsys.readouterr().err


def test_another_motion_in_the_same_out_is_refused_until_restart(sway_motion, tmp_path,
                                                                 capsys):
    first = sway_motion(0.5).save(tmp_path / "first.npz")
    second = sway_motion(0.4).save(tmp_path / "second.npz")
    out = str(tmp_path / "out")
    main([str(first), "--out", out, *SHORT])
    capsys.readouterr()
    assert main([str(second), "--out", out, *SHORT]) == ExitCode.ERROR
    err = capsys.readouterr().err
    assert "another job" in err and "first.npz" in err and "motion:" in err
    assert "--restart" in err and "another output directory" in err
    assert main([str(second), "--out", out, *SHORT, "--restart", "--json"]) == 5
    report = json.loads(capsys.readouterr().out)
    assert report["source"]["path"] == str(second) and report["invocations"] == 1


@pytest.mark.parametrize("after", [0.0, 2.5])
def test_ctrl_c_during_start_up_prints_one_line_and_exits_130(tmp_path, after):
    """Ctrl-C once ``main`` has begun importing the toolkit (numpy is being loaded: the
    package and the command's module load none of it), and 2.5 s later, while the mocap file
    is retargeted (or, on a fast machine, the loop has begun: one line too)."""
    walk = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap" / (
        "cmu_07_01_walk_iclone.bvh")
    root = Path(__file__).resolve().parents[2]
    process = subprocess.Popen(
        [sys.executable, "-m", "planner.cli", str(walk), "--out", str(tmp_path / "out"),
         "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(root)})
    maps = Path(f"/proc/{process.pid}/maps")
    deadline = time.monotonic() + 60
    while "numpy" not in maps.read_text() and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(after)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == ExitCode.INTERRUPTED == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hoap2-learn: interrupted"), err
    assert "Traceback" not in err + out


def test_bad_input_exits_1_naming_the_problem(tmp_path, capsys):
    assert main([str(tmp_path / "missing.npz"), "--out", str(tmp_path / "o"), *SHORT]) == 1
    assert not (tmp_path / "o").exists()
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
    assert chosen.contacts == "motion" and chosen.balance_options == {"low_lift_share": 0.5,
                                                                "min_clearance": 0.01}
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    main([str(path), "--out", str(tmp_path / "out"), *SHORT, "--balance", "off", "--json"])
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


@pytest.mark.parametrize(("argv", "changed"), OLD_FLAGS, ids=lambda v: " ".join(v)
                         if isinstance(v, list) else None)
def test_every_old_flag_parses_to_the_same_config_as_before(argv, changed):
    config = config_from_args(_parser().parse_args(argv))
    assert config == LearningConfig.from_dict({**LearningConfig().to_dict(), **changed})


def test_the_flags_outside_the_config_parse_as_before():
    args = _parser().parse_args(["side.bvh", "--dims", "20", "--embedding", "spline", "--out",
                                 "o", "--no-plots", "--no-replay", "--json", "--quiet"])
    assert (args.motion, args.dims, args.embedding, args.out) == ("side.bvh", 20, "spline", "o")
    assert args.no_plots and args.no_replay and args.json and args.quiet
    args = _parser().parse_args([])
    assert (args.motion, args.dims, args.embedding, args.out) == (
        "reference-gait", 3, None, "learn-out")
    assert not (args.no_plots or args.no_replay or args.json or args.quiet)


def test_every_field_has_a_flag_with_its_help_or_is_excluded_by_name(capsys):
    parser = _parser()
    dests = {action.dest for action in parser._actions}
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    shown = "".join(capsys.readouterr().out.split())
    for f in dataclasses.fields(LearningConfig):
        assert (f.name in dests) != (f.name in NOT_FLAGS), f.name
        if f.name in dests:
            assert "".join(LearningConfig.help(f.name).split()) in shown, f.name
    # flags only added: the new ones parse into their fields
    added = config_from_args(parser.parse_args(
        ["--kp", "200", "--exploration", "0.05", "--hold-duration", "0.2",
         "--probe-scales", "0.5,0.2", "--objective-weights", "1,1,1", "--epsilon-phase", "0.1"]))
    assert (added.kp, added.exploration, added.hold_duration) == (200.0, 0.05, 0.2)
    assert added.probe_scales == (0.5, 0.2) and added.objective_weights == (1.0, 1.0, 1.0)
    assert added.epsilon_phase == 0.1


def test_a_bridge_robot_is_one_argument_or_two_and_a_bad_one_is_named(tmp_path, capsys):
    args = _parser().parse_args(["--robot", "bridge 127.0.0.1:15000"])
    assert config_from_args(args).robot == "bridge 127.0.0.1:15000"
    assert (args.pacing, args.no_confirm) == ("realtime", False)  # the physical robot's
    args = _parser().parse_args(["walk.bvh", "--pacing", "lockstep", "--no-confirm"])
    assert (args.pacing, args.no_confirm, args.motion) == ("lockstep", True, "walk.bvh")
    # two arguments, as hoap2-play takes them; nothing listens there, so the first run fails
    code = main(["--robot", "bridge", "127.0.0.1:9", "--out", str(tmp_path / "o"), *SHORT])
    err = capsys.readouterr().err
    assert code == ExitCode.ERROR and "Hoap2Robot 127.0.0.1:9: no answer to CONNECT" in err
    assert main(["--robot", "bridge", "localhost", "--out", str(tmp_path / "p"), *SHORT]) == 1
    assert "robot 'bridge localhost': expected bridge HOST:PORT" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:
        main(["--pacing", "fast"])
    assert exited.value.code == ExitCode.USAGE


@pytest.mark.parametrize("motion", [[], ["walk.bvh"], ["walk.npz"]], ids=["gait", "bvh", "npz"])
def test_method_thesis_is_the_defaults_of_2026_12_17_under_the_flags(motion):
    from planner.methods import METHODS

    def config(*argv):
        return config_from_args(_parser().parse_args([*motion, *argv]))

    # the preset is the defaults of 2026-12-17 but for the tempo, which the thesis left free:
    # under it cases 1–2 repeat to the digit the figures of before the natural tempo, the
    # physics predictor's whole-cycle search, the full mode, the filter's low-lift rule, the
    # axes-alike λ became the defaults
    thesis_way = {"mode": "phase", "tempo": "free", "predictor": "rbf", "search": "greedy",
                  "balance_options": {"low_lift_share": 0.0},
                  "objective_weights": (1.0, 1.0, 2.0)}
    assert config("--method", "thesis") == dataclasses.replace(config(), **thesis_way)
    assert LearningConfig(**METHODS["thesis"]) == LearningConfig(**thesis_way)
    assert (config().predictor, config().search, config().tempo) == ("physics", "cma", "natural")
    assert config("--method", "thesis", "--tempo", "natural", "--predictor", "physics",
                  "--search", "cma", "--mode", "full") == dataclasses.replace(
                      config(), **{name: thesis_way[name] for name in (
                          "balance_options", "objective_weights")})
    # the motion's own settings, then the flags given, go over the preset
    told = config("--method", "thesis", "--balance", "off", "--search", "cma", "--seed", "3",
                  "--min-clearance", "0.01")
    assert not told.balance and told.search == "cma" and told.seed == 3
    assert told.balance_options == {"low_lift_share": 0.0, "min_clearance": 0.01}
    if motion == ["walk.bvh"]:
        assert config("--method", "thesis").pressure_weight == MOCAP_LEARNING["pressure_weight"]


def test_an_unknown_method_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        _parser().parse_args(["--method", "fastest"])
    assert exit_info.value.code == ExitCode.USAGE
    assert "--method" in capsys.readouterr().err
