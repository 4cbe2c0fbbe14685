import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description.joints import JOINT_NAMES, index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import FOOT_SENSOR_NAMES, SensorLog
from hoap2_description.walk import FALL_HEIGHT
from sim.exceptions import InvalidCommandError, SimulationParameterError
from sim.gap import RobotGap
from sim.model import DEFAULT_GAINS, IMU_FRAME, pad_name
from sim.noise import GAP_NOISE
from sim.simulation import SensorNoise, Simulation

GRAVITY = 9.81


def weight(simulation):
    return simulation.model.body_subtreemass[1] * -simulation.model.opt.gravity[2]


def hold(q, seconds, period=0.01):
    return np.tile(q, (round(seconds / period), 1))


def weight_shift_and_lift(lean=0.26, lift=0.4):
    """(400, 25) targets: lean the pelvis over the left foot in 1.5 s (hip roll -lean, ankle
    roll +lean, feet flat), hold, lift the right foot with knee flexion from 2.0 s to 2.8 s."""
    q0 = home_pose()
    rolls = index_of(["left_hip_roll", "right_hip_roll", "left_ankle_roll", "right_ankle_roll"])
    pitches = index_of(["right_hip_pitch", "right_knee", "right_ankle_pitch"])
    ramp = lambda x: 0.5 - 0.5 * np.cos(np.pi * np.clip(x, 0.0, 1.0))  # noqa: E731
    targets = []
    for t in np.arange(400) * 0.01:
        q = q0.copy()
        q[rolls] += lean * ramp(t / 1.5) * np.array([-1, -1, 1, 1])
        q[pitches] += lift * ramp((t - 2.0) / 0.8) * np.array([-1, 2, -1])
        targets.append(q)
    return np.array(targets)


@pytest.fixture(scope="module")
def standing():
    """(simulation after 10 s at the home pose, the frame at its reset, the log)."""
    simulation = Simulation()
    start = simulation.read()
    log = simulation.run(hold(home_pose(), 10.0))
    return simulation, start.base_pose, log


def test_standing_at_home_for_10_s_stays_put(standing):
    simulation, start, log = standing
    assert not simulation.fallen
    assert len(log) == 1000 and log.time[-1] == pytest.approx(10.0)
    drift = np.linalg.norm(log.base_pose[-1, :3] - start[:3])
    assert drift < 0.01
    np.testing.assert_allclose(log.foot_force_totals[-100:].sum(axis=1), weight(simulation),
                               rtol=0.01)
    np.testing.assert_allclose(log.q[-1], home_pose(), atol=0.02)  # servo sag under load
    assert np.all(np.abs(log.gyro[-100:]) < 1e-3)


def test_weight_shift_and_lift_show_in_foot_forces_and_gyro():
    simulation = Simulation()
    simulation.reset(settle=0.5)
    log = simulation.run(weight_shift_and_lift())
    assert not simulation.fallen
    left, right = log.foot_force_totals.T
    mg = weight(simulation)
    np.testing.assert_allclose(log.foot_force_totals[0], mg / 2, rtol=0.01)
    leaning = (log.time > 1.6) & (log.time < 2.0)
    assert np.all(left[leaning] > 0.75 * mg)  # the weight went over the left foot
    lifted = log.time > 2.8
    assert np.all(right[lifted] < 0.5)
    np.testing.assert_allclose(left[lifted], mg, rtol=0.03)
    # Lifting the foot rocks the robot about x (roll): it shows in gyro x, not before.
    gyro_x_rms = lambda mask: np.sqrt(np.mean(log.gyro[mask, 0] ** 2))  # noqa: E731
    assert gyro_x_rms(log.time > 2.0) > 0.02
    assert gyro_x_rms(log.time > 2.0) > 5 * gyro_x_rms(leaning)


def test_a_strong_push_makes_it_fall_and_the_fall_is_detected():
    simulation = Simulation()
    simulation.run(hold(home_pose(), 0.2))
    simulation.apply_push([40.0, 0.0, 0.0], 0.2)
    log = simulation.run(hold(home_pose(), 2.0))
    assert simulation.fallen and log.metadata["fallen"]
    assert log.base_pose[-1, 2] < FALL_HEIGHT
    simulation.reset()
    assert not simulation.fallen


def test_a_light_push_is_absorbed():
    simulation = Simulation()
    simulation.apply_push([15.0, 0.0, 0.0], 0.1)
    log = simulation.run(hold(home_pose(), 2.0))
    assert not simulation.fallen
    assert np.abs(log.gyro[:, 1]).max() > 0.2  # it did rock


@pytest.mark.parametrize(("force", "axis", "sign"), [
    ([30.0, 0.0, 0.0], 1, +1),   # pushed forward: pitches forward, +y rotation
    ([-30.0, 0.0, 0.0], 1, -1),
    ([0.0, 30.0, 0.0], 0, -1),   # pushed left: rolls left, -x rotation
])
def test_gyro_sign_follows_the_trunk_rotation(force, axis, sign):
    simulation = Simulation()
    simulation.apply_push(force, 0.1)
    log = simulation.run(hold(home_pose(), 0.1))
    assert sign * log.gyro[-1, axis] > 0.3
    assert np.abs(log.gyro[-1, axis]) > 3 * np.abs(np.delete(log.gyro[-1], axis)).max()


def test_gyro_matches_the_finite_difference_of_the_trunk_orientation():
    """Falling (fast, 3-D rotation) at a 1 ms command period. MuJoCo integrates positions with
    the new velocity, so the rotation between consecutive trunk poses / dt is exactly the
    angular velocity of the later frame; the imu (on the torso) adds the waist's own rate."""
    simulation = Simulation(command_period=0.001)
    simulation.apply_push([0.0, 40.0, 0.0], 0.1)
    log = simulation.run(hold(home_pose(), 0.6, period=0.001))
    model = simulation.model
    waist_axis = model.jnt_axis[model.joint("waist_pitch").id]
    imu_in_torso = Rotation.from_quat(model.body(IMU_FRAME).quat, scalar_first=True)
    waist = log.q[:, JOINT_NAMES.index("waist_pitch")]
    trunk = Rotation.from_quat(log.base_pose[:, 3:])
    trunk_rate = (trunk[:-1].inv() * trunk[1:]).as_rotvec() / 0.001  # in the trunk frame
    torso_in_trunk = Rotation.from_rotvec(waist[1:, None] * waist_axis)
    waist_rate = np.diff(waist)[:, None] / 0.001 * waist_axis
    torso_rate = torso_in_trunk.inv().apply(trunk_rate) + waist_rate
    assert np.abs(trunk_rate).max() > 2.0  # a real rotation was tested
    np.testing.assert_allclose(log.gyro[1:], imu_in_torso.inv().apply(torso_rate), atol=1e-9)


def test_accelerometer_reads_gravity_in_the_imu_frame(standing):
    simulation, _, log = standing
    world_to_imu = simulation.data.site_xmat[simulation.model.site(IMU_FRAME).id].reshape(3, 3).T
    np.testing.assert_allclose(log.accel[-1], world_to_imu @ [0, 0, GRAVITY], atol=0.01)
    assert log.accel[-1, 0] < -0.5  # the home pose leans forward: gravity shows on -x


def test_corner_forces_sum_to_the_foot_contact_force(standing):
    simulation, _, log = standing
    model, data = simulation.model, simulation.data
    for side in ("left", "right"):
        pads = {model.geom(pad_name(s)).id for s in FOOT_SENSOR_NAMES if s.startswith(side)}
        normal = 0.0
        wrench = np.zeros(6)
        for i, contact in enumerate(data.contact):
            if {contact.geom1, contact.geom2} & pads:
                mujoco.mj_contactForce(model, data, i, wrench)
                normal += wrench[0]
        # mj_contactForce is evaluated at the last state, sensors one physics step earlier.
        total = simulation.read().foot_forces.reshape(2, 4)[0 if side == "left" else 1].sum()
        np.testing.assert_allclose(total, normal, rtol=1e-3)
    np.testing.assert_allclose(log.foot_force_totals[-1].sum(), weight(simulation), rtol=1e-3)
    assert np.all(log.foot_forces[-1] > 0)  # all four corners of both feet bear load


def test_same_inputs_give_the_same_log_bit_for_bit():
    noise = SensorNoise(gyro=0.01, accel=0.05, foot_force=0.5)
    targets = weight_shift_and_lift()[:150]
    logs = [Simulation(seed=seed, noise=noise).run(targets) for seed in (7, 7, 8)]
    reused = Simulation(seed=7, noise=noise)
    reused.run(targets[::-1])
    reused.reset()
    logs.append(reused.run(targets))  # a reset forgets everything, solver warm start included
    for name in SensorLog.ARRAYS:
        np.testing.assert_array_equal(getattr(logs[0], name), getattr(logs[1], name))
        np.testing.assert_array_equal(getattr(logs[0], name), getattr(logs[3], name))
    assert not np.array_equal(logs[0].gyro, logs[2].gyro)  # the seed drives the noise


def test_log_round_trips_through_its_file(standing, tmp_path):
    _, _, log = standing
    loaded = SensorLog.load(log.save(tmp_path / "standing.npz"))
    assert loaded.joint_names == JOINT_NAMES
    for name in SensorLog.ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(log, name))
    assert loaded.metadata["gains"] == log.metadata["gains"]
    assert loaded.metadata["software"]["mujoco"] == mujoco.__version__


def test_servo_setpoints_respect_the_speed_limit():
    simulation = Simulation()
    elbow = JOINT_NAMES.index("right_elbow")
    target = home_pose()
    target[elbow] -= 1.0
    first = simulation.step(target)
    assert simulation.data.act[elbow] == pytest.approx(home_pose()[elbow] - 0.05)
    assert abs(first.q[elbow] - home_pose()[elbow]) < 0.05
    log = simulation.run(hold(target, 0.5))
    assert log.q[-1, elbow] == pytest.approx(target[elbow], abs=0.01)


def test_targets_are_clamped_to_the_joint_limits():
    simulation = Simulation()
    elbow = JOINT_NAMES.index("left_elbow")
    target = home_pose()
    target[elbow] = 10.0
    simulation.run(hold(target, 0.5))
    assert simulation.data.act[elbow] == pytest.approx(np.radians(1.0))  # its upper limit


def test_bad_inputs_raise_typed_errors_naming_the_problem():
    simulation = Simulation()
    with pytest.raises(InvalidCommandError, match=r"shape \(3,\)"):
        simulation.step(np.zeros(3))
    bad = home_pose()
    bad[JOINT_NAMES.index("head_yaw")] = np.nan
    with pytest.raises(InvalidCommandError, match="head_yaw"):
        simulation.step(bad)
    too_far = home_pose()
    too_far[JOINT_NAMES.index("left_knee")] = 3.0
    with pytest.raises(InvalidCommandError, match=r"left_knee.*outside its limits"):
        simulation.reset(too_far)
    with pytest.raises(InvalidCommandError, match="reset base"):
        simulation.reset(base=np.zeros(7))
    with pytest.raises(SimulationParameterError, match="settle"):
        simulation.reset(settle=-1.0)
    with pytest.raises(InvalidCommandError, match="push force"):
        simulation.apply_push([1.0, 2.0], 0.1)
    with pytest.raises(SimulationParameterError, match="whole number"):
        Simulation(command_period=0.0015)


def settled_run(simulation, targets):
    simulation.reset(settle=0.2)
    return simulation.run(targets)


def delayed(targets, periods, q0):
    """``targets`` as the servos receive them ``periods`` periods late: ``q0`` meanwhile."""
    return np.vstack([np.tile(q0, (periods, 1)), targets[:len(targets) - periods]])


@pytest.mark.parametrize("periods", [1, 2])
def test_a_command_delay_reaches_the_servos_that_many_periods_later(periods):
    q0 = home_pose()
    step = q0.copy()
    step[JOINT_NAMES.index("left_shoulder_pitch")] += 0.04
    targets = np.vstack([hold(q0, 0.1), hold(step, 0.3)])
    gap = dataclasses.replace(RobotGap.nominal(), delay_periods=periods)
    nominal, late = Simulation(), Simulation(gap=gap)
    nominal.reset(q0, settle=0.2)
    late.reset(q0, settle=0.2)
    on_time, slow = nominal.run(targets), late.run(targets)
    shoulder = JOINT_NAMES.index("left_shoulder_pitch")
    moved = [np.flatnonzero(np.abs(log.q[:, shoulder] - q0[shoulder]) > 0.005)[0]
             for log in (on_time, slow)]
    assert moved[1] - moved[0] == periods
    nominal.reset(q0, settle=0.2)  # the same physics fed the targets late: bit for bit
    np.testing.assert_array_equal(nominal.run(delayed(targets, periods, q0)).q, slow.q)


def test_a_gap_robot_reports_no_base_pose_and_keeps_its_ground_truth_apart():
    simulation = Simulation(gap=RobotGap.from_seed(1), noise=GAP_NOISE, seed=5)
    simulation.reset(settle=0.2)
    log = simulation.run(weight_shift_and_lift()[:100])
    assert np.all(np.isnan(log.base_pose))
    truth = simulation.ground_truth()
    assert truth.frame.base_pose[2] == pytest.approx(0.228, abs=0.01)  # the trunk's height
    assert truth.dq.shape == (25,) and np.any(truth.dq != 0)
    np.testing.assert_array_equal(truth.frame.q, log.q[-1])  # encoders are exact
    assert np.abs(truth.frame.gyro - log.gyro[-1]).max() > 0  # the gyro is not
    assert not any("gap" in key or "scale" in key for key in simulation.metadata)
    assert simulation.metadata["gains"] == DEFAULT_GAINS.as_dict()  # nominal, not perturbed


def test_the_nominal_gap_moves_like_no_gap_but_hides_the_base_pose():
    targets = weight_shift_and_lift()[:150]
    plain, nominal_gap = Simulation(), Simulation(gap=RobotGap.nominal())
    logs = [settled_run(s, targets) for s in (plain, nominal_gap)]
    for field in ("q", "gyro", "accel", "foot_forces"):
        np.testing.assert_array_equal(getattr(logs[1], field), getattr(logs[0], field))
    np.testing.assert_array_equal(nominal_gap.ground_truth().frame.base_pose,
                                  logs[0].base_pose[-1])


def test_gap_noise_over_a_standing_run_has_the_stated_bias_and_spread():
    exact = Simulation(gap=RobotGap.nominal())
    noisy = Simulation(gap=RobotGap.nominal(), noise=GAP_NOISE, seed=11)
    logs = [settled_run(s, hold(home_pose(), 5.0)) for s in (exact, noisy)]
    gyro_error = logs[1].gyro - logs[0].gyro
    bias = gyro_error[:50].mean(axis=0)
    assert np.all(np.abs(bias) <= GAP_NOISE.gyro_bias + 0.005) and np.any(np.abs(bias) > 0.002)
    np.testing.assert_allclose(gyro_error[50:].mean(axis=0), bias, atol=0.003)  # constant
    np.testing.assert_allclose(gyro_error.std(axis=0), GAP_NOISE.gyro, rtol=0.1)
    loaded = logs[0].foot_forces > 1.0
    relative = (logs[1].foot_forces[loaded] / logs[0].foot_forces[loaded]) - 1.0
    assert relative.std() == pytest.approx(GAP_NOISE.foot_force_relative, rel=0.1)
