"""The walk analysis and the fall rule on logs whose answer is known by construction."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import hw
from hoap2_description.exceptions import InvalidLogError
from hoap2_description.poses import home_pose
from hoap2_description.walk import (
    FALL_HEIGHT,
    FALL_TILT,
    STEPPING_LIFTED_SHARE,
    STEPPING_TOUCHDOWNS,
    analyse_walk,
    first_fall,
    imu_fall,
    imu_tilt,
    is_stepping,
    trunk_down,
)


def test_counts_steps_and_measures_distance_and_drift(synthetic_walk):
    forces, base = synthetic_walk.walk(6, yaw_end=np.radians(4))
    gyro = np.tile([0.3, -0.4, 0.0], (len(forces), 1))
    report = analyse_walk(synthetic_walk.log(forces, base, gyro))
    assert (report.steps, report.left_steps, report.right_steps) == (6, 3, 3)
    assert not report.fell
    assert report.distance == pytest.approx(0.6)
    assert report.yaw_drift_deg == pytest.approx(4.0)
    assert report.max_yaw_deg == pytest.approx(4.0)
    # First lift-off at 1.0 s; the last touch-down ends the sixth single support at 5.0 s.
    assert report.walking_time == pytest.approx(4.0)
    assert report.speed == pytest.approx(0.6 / 4.0)
    np.testing.assert_allclose(report.gyro_rms, [0.3, 0.4, 0.0])
    assert report.single_support_fraction == pytest.approx(300 / len(forces))
    assert report.peak_foot_force == (70.0, 70.0)


def test_a_trunk_on_the_floor_is_a_fall(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    base[150:, 2] = 0.05
    report = analyse_walk(synthetic_walk.log(forces, base))
    assert report.fell
    assert report.fall_time == pytest.approx(1.5)


def test_unknown_base_pose_gives_nan_distance_but_counts_steps(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    report = analyse_walk(synthetic_walk.log(forces, np.full_like(base, np.nan)))
    assert np.isnan(report.distance) and np.isnan(report.speed)
    assert report.steps == 2 and not report.fell


def test_a_one_frame_log_is_refused(synthetic_walk):
    forces, base = synthetic_walk.walk(1)
    with pytest.raises(InvalidLogError, match="1 frames"):
        analyse_walk(synthetic_walk.log(forces[:1], base[:1]))


def test_a_bounce_at_touch_down_is_not_a_step(synthetic_walk):
    forces, base = synthetic_walk.walk(4)
    landing = 100 + 50  # the left sole lands at the end of the first single support
    forces[landing + 2:landing + 4, :4] = 0.0  # 20 ms in the air again
    assert analyse_walk(synthetic_walk.log(forces, base)).steps == 4


def test_trunk_down_below_the_fall_height_or_tilted_past_the_fall_tilt():
    upright = np.array([0.0, 0.0, 0.22, 0.0, 0.0, 0.0, 1.0])
    assert not trunk_down(upright)
    assert trunk_down(np.r_[upright[:2], FALL_HEIGHT - 1e-3, upright[3:]])
    for tilt, down in ((FALL_TILT - 0.01, False), (FALL_TILT + 0.01, True)):
        pose = np.r_[upright[:3], Rotation.from_euler("y", tilt).as_quat()]
        assert trunk_down(pose) == down


def test_first_fall_skips_frames_whose_trunk_pose_is_unknown(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    base[150:, 2] = 0.05
    base[150:160, 3:] = np.nan  # height known, orientation not: not evidence of a fall
    assert first_fall(synthetic_walk.log(forces, base)) == 160
    assert first_fall(synthetic_walk.log(forces, np.full_like(base, np.nan))) is None


def test_a_fallen_walk_is_measured_up_to_its_fall(synthetic_walk):
    """After the fall at 2.0 s the trunk, on the floor, slides 1 m and spins 3 turns while the
    soles flap: none of it is walking."""
    forces, base = synthetic_walk.walk(6)
    standing = analyse_walk(synthetic_walk.log(forces, base))
    fall = 200
    before = analyse_walk(synthetic_walk.log(forces[:fall + 1], base[:fall + 1]))
    base[fall:, 2] = 0.05
    base[fall:, 0] += np.linspace(0.0, 1.0, len(base) - fall)
    base[fall:, 3:] = Rotation.from_euler("z", np.linspace(0, 6 * np.pi, len(base) - fall)[:, None]
                                          ).as_quat()
    forces[fall:] = np.where(np.arange(len(forces) - fall)[:, None] % 20 < 10, 0.0, 20.0)
    fallen = analyse_walk(synthetic_walk.log(forces, base))
    assert fallen.fell and fallen.fall_time == pytest.approx(2.0)
    assert fallen.duration == standing.duration
    assert fallen.measured_duration == pytest.approx(2.01)
    assert fallen.steps == before.steps < standing.steps
    assert fallen.distance == pytest.approx(base[fall, 0] - base[0, 0])
    assert abs(fallen.yaw_drift_deg) < 1e-9 and fallen.max_yaw_deg < 1e-9


def test_stepping_needs_a_lifted_sole_and_two_touch_downs_per_cycle(synthetic_walk):
    forces, base = synthetic_walk.walk(6)  # 6 steps of 0.7 s: one cycle (2 steps) is 1.4 s
    walk = analyse_walk(synthetic_walk.log(forces, base))
    assert walk.lifted_fraction == pytest.approx(300 / len(forces))
    assert is_stepping(walk, cycle_duration=len(forces) * 0.01 / 3)  # 3 cycles, 6 steps
    assert not is_stepping(walk, cycle_duration=len(forces) * 0.01 / 4)  # 4 cycles: 1.75
    # a shuffle: the same touch-downs, but each step lifts a sole for 60 ms of its 0.5 s
    shuffle = forces.copy()
    single = np.flatnonzero(np.isin(forces[:, :4].sum(axis=1), (0.0, 70.0)))  # one sole
    for phase in np.split(single, np.flatnonzero(np.diff(single) > 1) + 1):
        shuffle[phase[6:]] = 35.0 / 4
    walk = analyse_walk(synthetic_walk.log(shuffle, base))
    assert walk.steps == 6 and walk.lifted_fraction < STEPPING_LIFTED_SHARE
    assert not is_stepping(walk, cycle_duration=len(forces) * 0.01 / 3)
    assert STEPPING_TOUCHDOWNS == 2 and STEPPING_LIFTED_SHARE == 0.10


def _without_trunk_pose(log):
    """The log as the physical robot reports it: no trunk pose."""
    return dataclasses.replace(log, base_pose=np.full_like(log.base_pose, np.nan))


@pytest.fixture(scope="module")
def pushed_falls():
    """Real simulated falls of the nominal HOAP-2 standing at home: pushed 0.2 s at 40 N
    forward, backward and sideways (each falls: sim/README.md's fall detection)."""
    from sim.robots import make_robot

    logs = {}
    for name, push in {"forward": (40, 0, 0), "backward": (-40, 0, 0),
                       "sideways": (0, 40, 0)}.items():
        robots = make_robot("sim", kp=300.0, kv=3.0, settle=0.5)
        with robots() as robot:
            robots.last_robot.simulation.apply_push(np.array(push, dtype=float), 0.2)
            logs[name] = hw.execute(robot, np.tile(home_pose(), (150, 1)))
    return logs


@pytest.fixture(scope="module")
def reference_walks():
    """The reference gait replayed on the nominal robot and on a perturbed one (sim-gap:4, the
    largest gyro among seeds 0-5): (reported log, ground-truth log) each; both walk."""
    from planner.reference_gait import generate_reference_gait
    from sim.robots import make_robot

    gait = generate_reference_gait()
    walks = {}
    for spec in ("sim", "sim-gap:4"):
        robots = make_robot(spec, kp=300.0, kv=3.0, settle=0.5)
        with robots() as robot:
            walks[spec] = (hw.execute(robot, gait.q), robots.last_robot.ground_truth().log)
    return walks


def test_the_imu_rule_flags_the_falls_the_trunk_pose_rule_flags_soon_after(pushed_falls):
    for name, log in pushed_falls.items():
        by_pose = first_fall(log)
        assert by_pose is not None, name
        by_imu = imu_fall(log)
        assert by_imu is not None and 0 <= (by_imu - by_pose) * 0.01 <= 0.1, (name, by_imu,
                                                                              by_pose)
        # without a trunk pose the fall is the IMU's
        assert first_fall(_without_trunk_pose(log)) == by_imu
        assert analyse_walk(_without_trunk_pose(log)).fall_time == pytest.approx(
            log.time[by_imu])


def test_the_imu_rule_flags_no_fall_in_walks_on_the_model_or_a_perturbed_robot(
        reference_walks):
    for spec, (reported, truth) in reference_walks.items():
        assert first_fall(truth) is None, spec
        assert imu_fall(reported) is None, spec
        assert np.degrees(imu_tilt(reported).max()) < 25, spec  # well below FALL_TILT's 45°
        if spec != "sim":
            assert np.isnan(reported.base_pose).all()  # what the planner sees
            assert first_fall(reported) is None


def test_the_imu_tilt_reads_the_accelerometers_gravity_low_passed(synthetic_walk):
    forces, base = synthetic_walk.walk(2)
    log = synthetic_walk.log(forces, base)
    tilted = np.radians(60)
    log = dataclasses.replace(log, accel=np.tile([0.0, 0.0, 9.81], (len(log), 1)))
    log.accel[100:] = 9.81 * np.array([np.sin(tilted), 0.0, np.cos(tilted)])
    tilt = imu_tilt(log)
    assert tilt[:100] == pytest.approx(0.0, abs=1e-12)
    assert tilt[100] < FALL_TILT < tilt[-1]  # a step in gravity's direction is smoothed
    assert tilt[-1] == pytest.approx(tilted, abs=1e-3)
    assert imu_fall(log) > 100
    assert imu_fall(dataclasses.replace(log, accel=np.zeros_like(log.accel))) is None
