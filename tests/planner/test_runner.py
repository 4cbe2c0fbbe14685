"""Run execution: targets, the run on the real simulation, and the log read back."""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest

import hw
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS, index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hoap2_description.walk import first_fall
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.pipeline import learn_setup, prepare_motion
from planner.runner import (
    BridgeOptions,
    BridgeRobots,
    Runner,
    RunTargets,
    bridge_address,
    bridge_spec_as_one,
    cycle_episode,
    explored_coords,
    robot_factory_of,
    run_summary,
    run_targets,
    simulated_robot,
    slice_log,
    supervised_execute,
)

SHORT = LearningConfig(cycles_per_episode=2, hold_duration=0.1, transition_duration=0.3,
                       settle=0.1, balance=False)


@pytest.fixture(scope="module")
def gentle(sway_motion):
    return prepare_motion(sway_motion(0.5))


def test_run_targets_start_at_home_blend_smoothly_and_hold_other_joints():
    cycle = np.tile(home_pose()[index_of(list(WALKING_JOINTS))], (50, 1))
    cycle[:, 0] += 0.2 * np.sin(np.linspace(0, 2 * np.pi, 50, endpoint=False))
    cycle[:, 3] += 0.3
    run = run_targets(WALKING_JOINTS, cycle, 3, 0.01, 0.2, 0.5)
    assert run.targets.shape == (20 + 50 + 3 * 50, len(JOINT_NAMES))
    assert run.cycle_start == 70 and run.cycle_length == 50
    np.testing.assert_allclose(run.targets[:20], np.tile(home_pose(), (20, 1)))
    np.testing.assert_allclose(run.targets[70:120, index_of(list(WALKING_JOINTS))], cycle)
    still = [i for i, n in enumerate(JOINT_NAMES) if n not in WALKING_JOINTS]
    np.testing.assert_allclose(run.targets[:, still], np.tile(home_pose()[still], (220, 1)))
    # Minimum-jerk blend: no step into the cycle larger than the blend's peak rate.
    assert np.abs(np.diff(run.targets[:71], axis=0)).max() < 1.9 * 0.3 / 50


def test_a_run_balanced_in_one_cycle_has_that_cycle_of_the_whole_balanced_run():
    from planner.balance import BalanceFilter

    cycle = np.tile(home_pose()[index_of(list(WALKING_JOINTS))], (40, 1))
    cycle[:, [2, 8]] += 0.1 * np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))[:, None]
    balance = BalanceFilter()
    whole = run_targets(WALKING_JOINTS, cycle, 3, 0.01, 0.2, 0.3, balance)
    middle = run_targets(WALKING_JOINTS, cycle, 3, 0.01, 0.2, 0.3, balance, balanced_cycle=1)
    unbalanced = run_targets(WALKING_JOINTS, cycle, 3, 0.01, 0.2, 0.3)
    lean = whole.cycle_start - unbalanced.cycle_start  # into the filter's held pose
    assert lean == 20 and middle.cycle_start == whole.cycle_start
    rows = slice(whole.cycle_start + 40, whole.cycle_start + 80)
    np.testing.assert_array_equal(middle.targets[rows], whole.targets[rows])
    assert np.abs(whole.targets[rows] - unbalanced.targets[rows.start - lean:
                                                           rows.stop - lean]).max() > 1e-3
    others = np.r_[lean:rows.start, rows.stop:len(whole.targets)]
    np.testing.assert_array_equal(middle.targets[others], unbalanced.targets[others - lean])
    np.testing.assert_array_equal(middle.targets[:lean], np.tile(home_pose(), (lean, 1)))
    with pytest.raises(LearningError, match=r"balanced_cycle is 3, expected .* 0 … 2"):
        run_targets(WALKING_JOINTS, cycle, 3, 0.01, 0.2, 0.3, balance, balanced_cycle=3)


def test_a_run_balanced_from_its_start_has_the_whole_balanced_runs_entry():
    """``from_start``: the hold, the blend and the cycle are solved as in the whole run
    (the entry into the cycle, ``runner_entry_decoder``), the cycles after left as
    commanded."""
    from planner.balance import BalanceFilter

    cycle = np.tile(home_pose()[index_of(list(WALKING_JOINTS))], (40, 1))
    cycle[:, [2, 8]] += 0.1 * np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))[:, None]
    balance = BalanceFilter()
    whole = run_targets(WALKING_JOINTS, cycle, 2, 0.01, 0.2, 0.3, balance)
    entry = run_targets(WALKING_JOINTS, cycle, 2, 0.01, 0.2, 0.3, balance, balanced_cycle=0,
                        from_start=True)
    unbalanced = run_targets(WALKING_JOINTS, cycle, 2, 0.01, 0.2, 0.3)
    end = whole.cycle_start + 40
    np.testing.assert_array_equal(entry.targets[:end], whole.targets[:end])
    assert np.abs(entry.targets[20:end] - unbalanced.targets[:end - 20]).max() > 1e-3
    np.testing.assert_array_equal(entry.targets[end:], unbalanced.targets[end - 20:])


def test_a_balanced_run_leans_into_the_filters_held_pose_then_stands_still():
    """The robot starts at home; through the filter the held pose is not home, so the run
    leans into it over one hold_duration and then holds it for another, the stance."""
    from planner.balance import BalanceFilter

    cycle = np.tile(home_pose()[index_of(list(WALKING_JOINTS))], (40, 1))
    cycle[:, [2, 8]] += 0.1 * np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))[:, None]
    run = run_targets(WALKING_JOINTS, cycle, 2, 0.01, 0.3, 0.3, BalanceFilter())
    plain = run_targets(WALKING_JOINTS, cycle, 2, 0.01, 0.3, 0.3)
    assert plain.stance == (0, 30) and run.stance == (30, 60) and run.cycle_start == 90
    held = run.targets[30]
    assert np.abs(held - home_pose()).max() > 5e-3  # the filter moved the held pose
    steps = np.abs(np.diff(run.targets[:31], axis=0)).max(axis=1)
    assert np.abs(run.targets[0] - home_pose()).max() < 0.01 * np.abs(held - home_pose()).max()
    assert steps.max() < 0.1 * np.abs(held - home_pose()).max()  # no jump on the way
    np.testing.assert_allclose(run.targets[30:60], np.tile(held, (30, 1)), atol=1e-3)


def test_a_balanced_runs_middle_cycles_repeat_and_its_last_comes_to_rest():
    """Why a rollout that continues a balanced run's cycle starts from the end of its last
    cycle but one (``planner.learning.steady_contexts``): the filter's centre-of-mass path
    comes to rest where its zero-moment-point reference ends, so the run's last cycle is not
    commanded as the others (for CMU 07_01 at 0.8, up to 0.4 rad)."""
    from planner.pipeline import load_motion

    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, description=description)
    runner = Runner(LearningConfig(), setup.command_period)
    targets = runner.coords_targets(setup.subspace, setup.initial_coords)
    start, length = targets.cycle_start, targets.cycle_length
    cycles = targets.targets[start:].reshape(-1, length, len(JOINT_NAMES))
    assert len(cycles) == LearningConfig().cycles_per_episode
    off = np.abs(cycles - cycles[1]).max(axis=(1, 2))
    assert off[2:-1].max() < 1e-3, off
    assert off[-1] > 0.02 and off[-1] > 30 * off[2:-1].max(), off
    assert np.abs(cycles[-1, :length // 2] - cycles[1, :length // 2]).max() < 3e-3


def test_cycle_episode_stops_at_the_first_fall(gentle):
    n = 40
    pose = np.tile([0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (n, 1))
    pose[30:, 2] = 0.05  # trunk on the floor from row 30
    log = SensorLog(JOINT_NAMES, np.arange(n) * 0.01, np.zeros((n, 25)), np.zeros((n, 25)),
                    np.random.default_rng(0).normal(size=(n, 3)), np.zeros((n, 3)),
                    np.zeros((n, 8)), pose)
    coords = gentle.initial_coords[:7]
    episode = cycle_episode(log, coords, 10, order=2)
    assert len(episode) == 30 - 10 - 1
    np.testing.assert_array_equal(episode.states, log.gyro[10:29])
    np.testing.assert_array_equal(episode.actions, np.tile(coords, (3, 1))[1:20])
    assert cycle_episode(log, coords, 28, order=2) is None
    assert len(slice_log(log, 5, 9)) == 4


def test_explored_coords_perturb_the_middle_cycles_smoothly_and_reproducibly():
    cycle = np.column_stack([np.linspace(0, 2 * np.pi, 50, endpoint=False),
                             np.sin(np.linspace(0, 2 * np.pi, 50)), np.zeros(50)])

    def explore(std, seed=3, cycles=6):
        return explored_coords(cycle, cycles, std, 10.0, np.random.default_rng(seed))

    plain = np.tile(cycle, (6, 1))
    np.testing.assert_array_equal(explore(0.0), plain)
    np.testing.assert_array_equal(explore(0.3, cycles=2), np.tile(cycle, (2, 1)))
    explored = explore(0.3)
    np.testing.assert_array_equal(explored, explore(0.3))
    assert not np.allclose(explored, explore(0.3, seed=4))
    np.testing.assert_array_equal(explored[:, 0], plain[:, 0])  # the phase is not perturbed
    np.testing.assert_array_equal(explored[:50], cycle)  # nor the first and last cycles
    np.testing.assert_array_equal(explored[-50:], cycle)
    offsets = (explored - plain)[50:-50, 1:]
    np.testing.assert_allclose(offsets.std(axis=0), [0.3, 0.3])
    # low-passed (σ 10 steps) and tapered: steps much smaller than white noise's 0.42
    assert np.abs(np.diff(explored - plain, axis=0)).max() < 0.1
    assert np.corrcoef(offsets[:, 0], offsets[:, 1])[0, 1] ** 2 < 0.5


def test_coords_targets_repeat_the_cycle_or_run_the_explored_cycles_once(gentle):
    runner = Runner(SHORT, 0.01)
    subspace, coords = gentle.subspace, gentle.initial_coords
    plain = runner.coords_targets(subspace, coords)
    assert plain.cycle_length == len(coords)
    assert len(plain.targets) == 10 + 30 + 2 * len(coords)
    explored = explored_coords(coords, 3, 0.05, 10.0, np.random.default_rng(0))
    perturbed = runner.coords_targets(subspace, coords, explored)
    assert perturbed.cycle_start == plain.cycle_start
    assert perturbed.cycle_length == len(coords)
    assert len(perturbed.targets) == 10 + 30 + 3 * len(coords)
    assert runner.cycle_contacts(coords) is None  # contacts "heights": judged by the filter


def test_a_run_executes_on_a_fresh_robot_at_the_runners_command_period(gentle):
    made = []

    def factory(config):
        made.append(config)
        return simulated_robot(config, 0.01)

    runner = Runner(SHORT, 0.01, factory)
    targets = runner.coords_targets(gentle.subspace, gentle.initial_coords)
    run = runner.run(targets, {"scale": 1.0})
    again = Runner(SHORT, 0.01).run(targets, {"scale": 1.0})
    assert made == [SHORT]
    assert len(run.log) == len(targets.targets) and run.execute_s > 0
    assert run.log.metadata["command_period"] == 0.01
    assert run.log.metadata["cycle_start"] == targets.cycle_start
    assert run.log.metadata["cycle_length"] == targets.cycle_length
    assert run.log.metadata["scale"] == 1.0
    assert run.summary == run_summary(run.log, targets) and not run.summary["fell"]
    np.testing.assert_array_equal(run.log.gyro, again.log.gyro)  # seeded: reproducible


def test_the_default_robot_is_the_configs_and_a_gap_robot_is_evaluated_by_its_ground_truth(
        gentle):
    nominal = Runner(SHORT, 0.01)
    assert nominal.robot_factory.gap is None
    config = dataclasses.replace(SHORT, robot="sim-gap:1")
    runner = Runner(config, 0.01)
    assert runner.robot_factory.gap.seed == 1 and runner.robot_factory.seed == config.seed
    targets = runner.coords_targets(gentle.subspace, gentle.initial_coords)
    run = runner.run(targets, {"scale": 1.0}, index=3)
    assert np.isnan(run.log.base_pose).all()  # what the planner sees
    assert np.isfinite(run.truth.base_pose).all()  # what the evaluation uses
    assert run.summary == run_summary(run.log, targets, run.truth)
    truth_walk = run_summary(run.truth, targets)
    for key in ("distance", "yaw_drift_deg", "steps", "fell"):
        assert run.summary[key] == truth_walk[key], key
    assert np.isfinite(run.summary["distance"])
    assert run.summary["gyro_rms"] != truth_walk["gyro_rms"]  # the gyro as reported: noisy
    # what the loop decides by is the reported log's, its foot forces noisy
    reported = run_summary(run.log, targets)
    assert (run.summary["steps_detected"], run.summary["stepping_detected"]) == (
        reported["steps"], reported["stepping"])
    assert not run.summary["fell"] and not run.summary["fell_detected"]
    # the run's index seeds its sensor noise: a resumed job draws what an uninterrupted one did
    np.testing.assert_array_equal(runner.run(targets, index=3).log.gyro, run.log.gyro)
    assert not np.array_equal(runner.run(targets, index=4).log.gyro, run.log.gyro)
    with pytest.raises(LearningError, match=r"LearningConfig\.robot: robot 'sim-gap:x': "
                                            r"expected one of sim, sim-gap:SEED"):
        LearningConfig(robot="sim-gap:x")


def test_a_fall_is_the_ground_truths_and_the_loop_decides_by_what_the_robot_reported():
    """A real fall (the robot at home pushed 40 N for 0.2 s) as a robot without a trunk pose
    reports it: ``fell`` is the simulator's, ``fell_detected`` the IMU's, a little later."""
    from sim.robots import make_robot

    robots = make_robot("sim", kp=300.0, kv=3.0, settle=0.5)
    with robots() as robot:
        robots.last_robot.simulation.apply_push(np.array([40.0, 0.0, 0.0]), 0.2)
        truth = hw.execute(robot, np.tile(home_pose(), (150, 1)))
    reported = dataclasses.replace(truth, base_pose=np.full_like(truth.base_pose, np.nan))
    targets = RunTargets(np.tile(home_pose(), (150, 1)), cycle_start=35, cycle_length=50)
    summary = run_summary(reported, targets, truth)
    assert summary["fell"] and summary["fell_detected"]
    assert 0 < summary["fall_time_detected"] - summary["fall_time"] <= 0.1
    # the simulator saw the fall before the cycle began, the IMU only after
    assert summary["fell_before_cycle"] and not summary["fell_before_cycle_detected"]
    alone = run_summary(reported, targets)  # no ground truth: the reported log's alone
    assert alone["fall_time"] == summary["fall_time_detected"] and alone["fell_before_cycle"] \
        == summary["fell_before_cycle_detected"]
    # without a trunk pose and no ground truth the distance is unknown, not 0 or NaN
    assert alone["distance"] is None and alone["yaw_drift_deg"] is None
    assert np.isfinite(summary["distance"])


def test_a_learning_run_on_a_gap_robot_keeps_its_perturbations_out_of_the_report(
        gentle, tmp_path):
    config = dataclasses.replace(SHORT, robot="sim-gap:1", episodes_per_scale=1,
                                 scale_ladder=(), start_scale=1.0)
    result = learn_setup(gentle, tmp_path, config, plots=False, replay=False, progress=False)
    gap = json.loads((tmp_path / "robot_gap.json").read_text())
    assert gap["seed"] == 1 and result.files["robot_gap"] == tmp_path / "robot_gap.json"
    text = (tmp_path / "report.json").read_text()
    report = json.loads(text)
    assert report["config"]["robot"] == "sim-gap:1"
    assert report["identity"]["robot"]["name"] == "sim-gap:1"
    drawn = [str(gap[k])[:8] for k in ("friction_scale", "servo_stiffness_scale",
                                        "servo_damping_scale")]
    drawn += [str(link["mass_scale"])[:8] for link in gap["links"].values()]
    # the planner's own estimates are there (the physics predictor's "identified": friction,
    # stiffness, damping and mass factors, a delay); the draw is not, by value or by name
    assert not any(value in text for value in drawn)
    assert not any(f'"{name}"' in text for name in (*gap["drawn_from"], *gap)
                   if name not in ("seed", "links", "mass_scale"))
    assert [r["kind"] for r in report["runs"] if r["kind"] != "baseline"] == ["episode", "final"]
    assert all("fell_detected" in r and np.isfinite(r["distance"]) for r in report["runs"])
    assert np.isnan(result.final_log.base_pose).all()
    # another robot on the same --out is another job: refused by the identity check
    with pytest.raises(LearningError, match=r'robot\.name: "sim-gap:1" in the checkpoint, '
                                            r'"sim-gap:2" now'):
        learn_setup(gentle, tmp_path, dataclasses.replace(config, robot="sim-gap:2"),
                    plots=False, replay=False, progress=False)


def test_a_bridge_spec_names_its_address_and_is_validated_with_what_was_expected():
    assert bridge_address("bridge 127.0.0.1:15000") == ("127.0.0.1", 15000)
    assert bridge_address("bridge robot-pc.local:80") == ("robot-pc.local", 80)
    assert bridge_address("sim-gap:1") is None and bridge_address("sim") is None
    for bad in ("bridge localhost", "bridge :15000", "bridge host:0", "bridge host:65536",
                "bridge host:x1"):
        with pytest.raises(LearningError, match=rf"LearningConfig\.robot: robot '{bad}': "
                                                r"expected bridge HOST:PORT \(a port 1-65535\)"):
            LearningConfig(robot=bad)
    with pytest.raises(LearningError, match=r"robot 'bridge': expected one of sim, "
                                            r"sim-gap:SEED, bridge HOST:PORT"):
        LearningConfig(robot="bridge")
    # both spellings on a command line: one argument, or two
    assert bridge_spec_as_one(["p.npz", "--robot", "bridge", "h:1", "--out", "o"]) == [
        "p.npz", "--robot", "bridge h:1", "--out", "o"]
    assert bridge_spec_as_one(["--robot", "bridge h:1"]) == ["--robot", "bridge h:1"]
    assert bridge_spec_as_one(["--robot", "sim", "walk.bvh"]) == ["--robot", "sim", "walk.bvh"]


def test_a_bridge_robot_has_its_own_factory_pacing_and_operator(monkeypatch):
    """The one robot-spec → factory definition: a bridge spec gives ``BridgeRobots`` (no gap,
    no ground truth, supervised); its operator reads stdin and only it is ever asked."""
    config = LearningConfig(robot="bridge 10.0.0.2:15000")
    factory = robot_factory_of(config, 0.02)
    assert isinstance(factory, BridgeRobots) and factory.supervised
    assert (factory.host, factory.port, factory.command_period) == ("10.0.0.2", 15000, 0.02)
    assert factory.options == BridgeOptions("realtime", confirm=True)
    assert factory.gap is None and factory.last_robot is None
    assert not hasattr(robot_factory_of(LearningConfig(), 0.01), "confirm")  # sim never waits
    with pytest.raises(LearningError, match="bridge pacing 'fast': expected one of"):
        BridgeOptions("fast")
    monkeypatch.setattr("sys.stdin", io.StringIO("\n  Q \n"))
    assert factory.confirm("next: run 1") and not factory.confirm("next: run 2")
    assert not factory.confirm("next: run 3")  # stdin at its end: no operator, stop
    closed = io.StringIO()
    closed.close()
    monkeypatch.setattr("sys.stdin", closed)
    assert not factory.confirm("next: run 4")
    unattended = robot_factory_of(config, 0.01, BridgeOptions("lockstep", confirm=False))
    assert unattended.operator is None and unattended.confirm("anything")


def test_a_supervised_run_stops_at_a_fall_and_holds_the_robot():
    """``supervised_execute`` on a simulated robot behind the safety layer (the transport is
    test_bridge_learning.py's): pushed over, the run ends at the fall's check and the robot
    is emergency-stopped; without a fall it runs to the end."""
    from sim.robots import make_robot

    robots = make_robot("sim", kp=300.0, kv=3.0, settle=0.5)
    targets = np.tile(home_pose(), (200, 1))
    with robots() as robot:
        robots.last_robot.simulation.apply_push(np.array([40.0, 0.0, 0.0]), 0.2)
        log, stop = supervised_execute(robot, targets, {"run": 1}, check_every=5)
        assert robot.estopped and stop["reason"] == "fall" and stop["acknowledged"]
    assert len(log) < len(targets) and len(log) % 5 == 0 and stop["row"] == len(log) - 1
    fall = first_fall(log)
    assert fall is not None and len(log) - 5 <= fall < len(log)  # found at the first check
    assert log.metadata["run"] == 1
    with robots() as robot:
        log, stop = supervised_execute(robot, targets, {}, check_every=5)
        assert stop is None and not robot.estopped and len(log) == len(targets)
