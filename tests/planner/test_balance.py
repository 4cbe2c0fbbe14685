"""The balance filter: odometry, planted feet, the multibody ZMP, and a retargeted human walk
that falls in MuJoCo without the filter and stands through it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio
import pytest

from hoap2_description.configuration import to_pinocchio_q
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.models import load_pinocchio_model
from hoap2_description.poses import base_pose_on_floor, home_pose
from hw.robot import execute
from planner.balance import (
    BalanceFilter,
    BalanceOptions,
    ContactSchedule,
    Odometry,
    flat,
    flight_as_double_support,
    multibody_zmp,
    plant_feet,
    rotation_z,
    smooth_poses,
)
from planner.config import LearningConfig
from planner.exceptions import BalanceError, LearningError
from planner.runner import run_summary, run_targets, scale_coords, simulated_robot

WALK = (Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"
        / "cmu_07_01_walk_iclone.bvh")


@pytest.fixture(scope="module")
def balance_filter():
    return BalanceFilter()


@pytest.fixture(scope="module")
def human_walk():
    """The CMU walk retargeted and prepared as the learning loop prepares it."""
    from planner.pipeline import load_motion, prepare_motion

    trajectory, description = load_motion(WALK)
    return prepare_motion(trajectory, 3, description=description)


def scaled_run(setup, scale: float, cycles: int, balance=None, slower: float = 1.0):
    """The run of the motion's cycle at ``scale``; ``slower`` > 1: on its curve g, with its
    phase stretched over ``slower`` times as many commands."""
    subspace = setup.subspace.scaled(scale)
    coords = scale_coords(setup.initial_coords, scale)
    if slower != 1.0:
        coords = subspace.stretched_loop(coords[:, 0], round(slower * len(coords)))
    return run_targets(subspace.model.joint_names, subspace.to_joints(coords), cycles, 0.01,
                       0.5, 1.0, balance)


def test_options_are_checked_by_name():
    with pytest.raises(BalanceError, match="min_swing"):
        BalanceOptions(min_swing=-0.1)
    with pytest.raises(BalanceError, match="straighten"):
        BalanceOptions(straighten=1)
    with pytest.raises(BalanceError, match="contact_height"):
        BalanceOptions(contact_height=0.0)
    with pytest.raises(BalanceError, match=r"zmp_iterations is 1\.5"):
        BalanceOptions(zmp_iterations=1.5)
    with pytest.raises(LearningError, match="unknown settings"):
        LearningConfig(balance=True, balance_options={"feet_wieght": 1.0})
    with pytest.raises(BalanceError, match="shape"):
        BalanceFilter()(np.zeros((5, 3)), 100.0)


def test_helpers():
    pose = np.eye(4)
    pose[:3, :3] = rotation_z(0.4) @ pinocchio.exp3(np.array([0.1, -0.2, 0.0]))
    pose[:3, 3] = [0.1, 0.2, 0.03]
    level = flat(pose)
    np.testing.assert_allclose(level[:3, 2], [0, 0, 1], atol=1e-12)
    assert level[2, 3] == 0 and np.allclose(level[:2, 3], [0.1, 0.2])
    np.testing.assert_allclose(np.arctan2(level[1, 0], level[0, 0]),
                               np.arctan2(pose[1, 0], pose[0, 0]))
    jumpy = np.tile(np.eye(4), (40, 1, 1))
    jumpy[20:, :3, :3] = rotation_z(0.3)
    smooth = smooth_poses(jumpy, 3.0)
    np.testing.assert_allclose(smooth[:, :3, :3] @ smooth[:, :3, :3].transpose(0, 2, 1),
                               np.tile(np.eye(3), (40, 1, 1)), atol=1e-12)
    yaw = np.arctan2(smooth[:, 1, 0], smooth[:, 0, 0])
    assert np.all(np.diff(yaw) >= -1e-12) and np.max(np.diff(yaw)) < 0.1


def test_odometry_of_standing_still_is_the_pose_on_the_floor(balance_filter):
    targets = np.tile(home_pose(), (30, 1))
    odometry = balance_filter.odometry(targets, 100.0)
    np.testing.assert_allclose(odometry.soles[:, :, 2, 3], 0.0, atol=1e-9)
    np.testing.assert_allclose(odometry.soles[:, :, :3, 2], np.tile([0, 0, 1], (30, 2, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(odometry.trunk[:, 2, 3], base_pose_on_floor(home_pose())[2],
                               atol=1e-6)
    assert odometry.turn_removed == 0.0


def test_standing_still_passes_through_almost_unchanged(balance_filter):
    targets = np.tile(home_pose(), (40, 1))
    run = balance_filter(targets, 100.0)
    assert run.stance.all()
    assert np.max(np.abs(run.q - targets)) < 0.05  # the CoM moved over the soles' middle
    np.testing.assert_allclose(run.com[:, :2], run.com_target[:, :2], atol=2e-3)
    np.testing.assert_allclose(run.zmp_reference, run.soles[:, :, :2, 3].mean(axis=1),
                               atol=1e-9)


def _odometry_of(sole_heights: np.ndarray, slide: np.ndarray) -> Odometry:
    """An odometry whose right sole (index 1) is the support throughout and whose left sole
    has the given heights (T,) m and forward positions (T,) m."""
    n = len(sole_heights)
    soles = np.tile(np.eye(4), (n, 2, 1, 1))
    soles[:, 0, 0, 3] = slide
    soles[:, 0, 1, 3] = 0.078
    soles[:, 0, 2, 3] = sole_heights
    return Odometry(np.tile(np.eye(4), (n, 1, 1)), soles, np.ones(n, dtype=int),
                    np.zeros((n, 3)), 0.0)


def test_planted_feet_hold_still_and_swings_join_their_landings():
    n = 60
    heights = np.zeros(n)
    heights[10:13] = 0.005  # a 3-frame flicker: noise, not a step
    heights[30:45] = 0.02 * np.sin(np.linspace(0, np.pi, 17)[1:-1]) - 0.004  # dips below
    # the sole steps 5 cm forward in the swing and creeps 1 mm per frame in stance
    slide = 0.05 * np.clip((np.arange(n) - 30) / 15, 0, 1) + 0.001 * np.arange(n)
    odometry = _odometry_of(heights, slide)
    soles, stance = plant_feet(odometry, 0.003, 5)
    assert stance[:, 1].all()
    swing = np.flatnonzero(~stance[:, 0])
    assert swing.min() >= 29 and swing.max() <= 45  # the flicker was filled
    left = soles[:, 0]
    np.testing.assert_allclose(left[:swing.min(), :3, 3], np.tile(left[0, :3, 3],
                                                                   (swing.min(), 1)))
    after = swing.max() + 1
    np.testing.assert_allclose(left[after:, :3, 3], np.tile(left[after, :3, 3],
                                                            (n - after, 1)))
    assert np.all(left[:, 2, 3] >= 0.0)
    steps = np.linalg.norm(np.diff(left[:, :3, 3], axis=0), axis=1)
    own = np.linalg.norm(np.diff(odometry.soles[:, 0, :3, 3], axis=0), axis=1)
    # no jump at either end: the swing leaves and lands at the motion's own speed
    assert steps[swing.min() - 1] <= own[swing.min() - 1] + 1e-3
    assert steps[swing.max()] <= own[swing.max()] + 1e-3
    assert steps.max() < 2.5 * (0.05 + 0.016) / len(swing)  # a min-jerk swing's peak speed
    lifted, _ = plant_feet(odometry, 0.003, 5, min_clearance=0.03)
    middle = (swing.min() + swing.max()) // 2
    assert lifted[middle, 0, 2, 3] >= 0.029 > left[middle, 2, 3]
    np.testing.assert_allclose(lifted[~np.isin(np.arange(n), swing), 0],
                               left[~np.isin(np.arange(n), swing)])


def test_a_sole_that_lifts_less_than_the_contact_height_swings_by_its_own_lift():
    n = 60
    lift = np.sin(np.linspace(0, np.pi, 22)[1:-1])  # a 20-frame lift, peak 1 at frame 40
    slide = 0.05 * np.clip((np.arange(n) - 30) / 20, 0, 1)

    def planted(peak: float, share: float, travel: float = 1.0):
        heights = np.zeros(n)
        heights[30:50] = peak * lift
        return plant_feet(_odometry_of(heights, travel * slide), 0.005, 5, 0.0, None, share)

    # 4 mm, judged by the 5 mm rule alone: down throughout, held where it stood
    soles, stance = planted(0.004, 0.0)
    assert stance[:, 0].all()
    np.testing.assert_allclose(soles[:, 0, 0, 3], 0.0)
    # judged by its own lift: in swing above 2 mm, stepping to where it lands, lifted to 10 mm
    soles, stance = planted(0.004, 0.5)
    swing = np.flatnonzero(~stance[:, 0])
    assert 31 <= swing.min() and swing.max() <= 48 and len(swing) >= 10
    assert soles[-1, 0, 0, 3] == pytest.approx(slide[swing.max() + 1])
    assert soles[-1, 0, 0, 3] > 0.03
    assert soles[40, 0, 2, 3] >= 0.0099 > soles[swing.min() - 1, 0, 2, 3]
    assert stance[:, 1].all()
    # a lift of 10 mm or more is the 5 mm rule's, one under 2.5 mm the floor's noise, and one
    # that moves the sole 1.5 cm a weight shift: each as the 5 mm rule judges it
    for peak, travel in ((0.012, 1.0), (0.002, 1.0), (0.004, 0.3)):
        for share_soles, plain_soles in zip(planted(peak, 0.5, travel),
                                            planted(peak, 0.0, travel), strict=True):
            np.testing.assert_array_equal(share_soles, plain_soles)


def test_a_walk_scaled_down_until_a_sole_lifts_4_mm_steps_on_both_and_walks(human_walk):
    """CMU 07_01 at 0.7 lifts its left sole 4.4 mm in the odometry's world: judged down
    throughout, it stayed planted while the right stepped on (the soles split 3.4 cm further
    apart each cycle and the robot shuffled on the spot); judged by its own lift, both soles
    step every cycle, the cycles repeat, and the robot walks forward."""
    from planner.pipeline import MOCAP_LEARNING
    from planner.runner import Runner

    raw = scaled_run(human_walk, 0.7, 4)
    cycle, start = raw.cycle_length, raw.cycle_start
    ends = start + cycle * np.arange(1, 4) - 1  # the last cycle's swing lands after the run

    def balanced(share: float):
        run = BalanceFilter(BalanceOptions(low_lift_share=share))(raw.targets, 100.0)
        # the left sole's place against the right's as each cycle ends
        return run, run.soles[ends, 0, :2, 3] - run.soles[ends, 1, :2, 3]

    plain, apart = balanced(0.0)
    assert plain.stance[start:, 0].all()
    assert np.all(np.diff(apart[:, 0]) < -0.02)
    ours, apart = balanced(0.5)
    for k in range(4):
        rows = slice(start + k * cycle, start + (k + 1) * cycle)
        assert not ours.stance[rows, 0].all() and not ours.stance[rows, 1].all()
    np.testing.assert_allclose(apart, np.tile(apart[:1], (3, 1)), atol=1e-3)
    config = LearningConfig(**MOCAP_LEARNING)
    runner = Runner(config, human_walk.command_period)
    coords = scale_coords(human_walk.initial_coords, 0.7)
    summary = runner.run(runner.coords_targets(human_walk.subspace.scaled(0.7),
                                               coords)).summary
    assert not summary["fell"] and summary["stepping"]
    assert summary["distance"] > 0.15


def test_multibody_zmp_matches_the_pendulum_under_a_constant_push():
    """Fixed joints, trunk translating with constant acceleration a: ZMP x = c_x − c_z a / g
    (no rotation, so no angular momentum term); y = c_y; vertical force = m g."""
    q = np.tile(home_pose(), (21, 1))
    base = np.tile(base_pose_on_floor(home_pose()), (21, 1))
    t = np.arange(21) / 100.0
    acceleration = 1.5
    base[:, 0] += 0.5 * acceleration * t**2
    zmp, vertical = multibody_zmp(q, base, 100.0)
    model = load_pinocchio_model()
    data = model.createData()
    com = pinocchio.centerOfMass(model, data, to_pinocchio_q(model, q[10], base[10]))
    mass = pinocchio.computeTotalMass(model)
    np.testing.assert_allclose(vertical[5:-5], mass * 9.81, rtol=1e-3)
    np.testing.assert_allclose(zmp[10], [com[0] - com[2] * acceleration / 9.81, com[1]],
                               atol=1e-4)


def test_a_retargeted_walk_that_falls_stands_through_the_filter(human_walk, balance_filter):
    """CMU 07_01 at scale 0.8, 1.5× slower than the human, falls within its first step;
    balanced, it walks four cycles."""
    config = LearningConfig()
    outcomes = {}
    for name, balance in (("raw", None), ("balanced", balance_filter)):
        run = scaled_run(human_walk, 0.8, 4, balance, slower=1.5)
        with simulated_robot(config, 0.01) as robot:
            log = execute(robot, run.targets)
        outcomes[name] = run_summary(log, run)
    assert outcomes["raw"]["fell"]
    assert not outcomes["balanced"]["fell"]
    assert outcomes["balanced"]["distance"] > 0.2 and outcomes["balanced"]["steps"] >= 6


def test_the_balanced_walk_keeps_its_feet_and_its_zmp_over_them(human_walk, balance_filter):
    run = scaled_run(human_walk, 0.8, 3)
    balanced = balance_filter(run.targets, 100.0)
    assert balanced.q.shape == (len(run.targets), len(JOINT_NAMES))
    walking = slice(run.cycle_start, len(run.targets) - 20)  # the last frames stop abruptly
    assert np.percentile(balanced.com_error[walking], 90) < 0.01
    zmp, vertical = multibody_zmp(balanced.q, balanced.base_pose, 100.0)
    raw_odometry = balance_filter.odometry(run.targets, 100.0)
    raw_zmp, _ = multibody_zmp(run.targets, _base_poses(raw_odometry), 100.0)
    error = np.linalg.norm(zmp - balanced.zmp_reference, axis=1)[walking]
    raw_error = np.linalg.norm(raw_zmp - balanced.zmp_reference, axis=1)[walking]
    assert np.median(error) < 0.5 * np.median(raw_error)
    assert vertical[walking].min() > 0.5 * np.median(vertical)  # no planned free fall
    # the straightened odometry does not turn from cycle to cycle
    yaw = np.unwrap(np.arctan2(balanced.odometry.trunk[:, 1, 0],
                               balanced.odometry.trunk[:, 0, 0]))
    start, length = run.cycle_start, run.cycle_length
    assert abs(yaw[start + 2 * length] - yaw[start + length]) < np.radians(0.5)
    assert balanced.odometry.turn_removed != 0.0


@pytest.mark.parametrize("zmp_iterations", [0, 1])
def test_the_rows_solved_alone_are_those_of_the_whole_run(human_walk, zmp_iterations):
    """Every frame is planned, the rows asked are solved as in the whole run (with a ZMP
    pass, after the whole run's first solve), the others keep their targets."""
    balance = BalanceFilter(BalanceOptions(zmp_iterations=zmp_iterations))
    run = scaled_run(human_walk, 0.8, 3)
    rows = slice(run.cycle_start + run.cycle_length, run.cycle_start + 2 * run.cycle_length)
    whole = balance(run.targets, 100.0)
    part = balance(run.targets, 100.0, rows=rows)
    for name in ("q", "com", "base_pose"):
        np.testing.assert_array_equal(getattr(part, name)[rows], getattr(whole, name)[rows])
    np.testing.assert_array_equal(part.com_target, whole.com_target)
    others = np.r_[:rows.start, rows.stop:len(run.targets)]
    np.testing.assert_array_equal(part.q[others], run.targets[others])
    assert np.isnan(part.com[others]).all() and np.isnan(part.base_pose[others]).all()


def test_the_odometry_of_a_repeated_cycle_repeats(human_walk, balance_filter):
    """Each posture's sole poses are computed once: a cycle's repetitions get the same ones."""
    run = scaled_run(human_walk, 0.8, 3)
    odometry = balance_filter.odometry(run.targets, 100.0)
    first = slice(run.cycle_start, run.cycle_start + run.cycle_length)
    second = slice(first.stop, first.stop + run.cycle_length)
    local = np.linalg.inv(odometry.trunk)[:, None] @ odometry.soles
    np.testing.assert_allclose(local[first], local[second], atol=1e-12)
    np.testing.assert_array_equal(odometry.com_in_trunk[first], odometry.com_in_trunk[second])


def _base_poses(odometry: Odometry) -> np.ndarray:
    return np.array([np.concatenate([pose[:3, 3], pinocchio.Quaternion(pose[:3, :3]).coeffs()])
                     for pose in odometry.trunk])


def test_contact_schedule_gives_the_contacts_of_the_nearest_phase():
    schedule = ContactSchedule(np.array([0.0, 2.0, 4.0, 2 * np.pi - 0.1]),
                               np.array([[1, 1], [1, 0], [0, 1], [0, 0]], dtype=bool))
    np.testing.assert_array_equal(
        schedule.at(np.array([0.2, 2.9, 3.1, 6.2, 2 * np.pi + 1.9, -0.06])),
        [[1, 1], [1, 0], [0, 1], [0, 0], [1, 0], [0, 0]])
    with pytest.raises(BalanceError, match="expected"):
        ContactSchedule(np.zeros(3), np.zeros((3, 3), dtype=bool))
    with pytest.raises(BalanceError, match="contacts have shape"):
        BalanceFilter()(np.tile(home_pose(), (5, 1)), 100.0, np.ones((4, 2), dtype=bool))


def test_a_flight_between_stances_is_filtered_as_double_support(balance_filter):
    contacts = np.array([[1, 0], [0, 0], [0, 0], [0, 1], [1, 1]], dtype=bool)
    grounded = flight_as_double_support(contacts)
    np.testing.assert_array_equal(grounded, [[1, 0], [1, 1], [1, 1], [0, 1], [1, 1]])
    assert not contacts[1:3].any()  # the caller's array is left as it was
    # through the filter: both soles planted over the flight, the weight passing across it
    targets = np.tile(home_pose(), (60, 1))
    run_contacts = np.repeat(contacts, 12, axis=0)
    run = balance_filter(targets, 100.0, run_contacts)
    assert run.stance[12:36].all()
    np.testing.assert_allclose(run.soles[12:36, :, 2, 3], 0.0, atol=1e-9)


SIDESTEP = WALK.parent / "cmu_06_09_sideways_iclone.bvh"


def test_the_sidestep_slowed_into_its_tempo_bound_stands_and_steps_the_humans_way():
    """CMU 06_09 (a gallop: its weight passes through a flight phase) at scale 0.8, re-timed
    evenly from the source's 64 commands to 124, inside the natural tempo bound (112–137):
    with the motion's contacts it fell at 3.7 s, stepping the wrong way, while its flight was
    filtered as a stance on the last sole; as double support it sidesteps to the human's left
    (+y) without turning."""
    from planner.pipeline import MOCAP_LEARNING, load_motion, prepare_motion
    from planner.runner import Runner
    from planner.tempo import retime_coords

    trajectory, description = load_motion(SIDESTEP)
    setup = prepare_motion(trajectory, 20, "spline", description=description)
    config = LearningConfig(**MOCAP_LEARNING, contacts="motion",
                            balance_options={"min_clearance": 0.01})
    runner = Runner(config, setup.command_period, contacts=setup.contacts)
    coords = retime_coords(scale_coords(setup.initial_coords, 0.8), 124)
    summary = runner.run(runner.coords_targets(setup.subspace.scaled(0.8), coords)).summary
    assert not summary["fell"] and summary["stepping"]
    assert summary["lateral_drift"] > 0.4
    assert summary["max_yaw_deg"] < 15.0
