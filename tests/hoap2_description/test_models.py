import mujoco
import numpy as np
import pinocchio
import pytest

from hoap2_description.configuration import (
    LOWER_LIMITS,
    UPPER_LIMITS,
    to_mujoco_qpos,
    to_pinocchio_q,
)
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.models import (
    MUJOCO_FREE_JOINT,
    load_humanoid_robot,
    load_mujoco_model,
    load_placo_robot,
)
from hoap2_description.poses import base_pose_on_floor

FRAMES = ("left_foot", "right_foot", "left_hand", "right_hand", "imu", "head", "camera",
          "head_base")


def _random_configurations(count: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(LOWER_LIMITS, UPPER_LIMITS)
        quaternion = rng.normal(size=4)
        base = np.concatenate([rng.uniform(-0.5, 0.5, 3), quaternion / np.linalg.norm(quaternion)])
        yield q, base


def test_pinocchio_model_has_a_free_flyer_and_the_25_joints(pin_model):
    assert (pin_model.nq, pin_model.nv) == (7 + 25, 6 + 25)
    assert pin_model.joints[1].shortname() == "JointModelFreeFlyer"
    assert set(pin_model.names[2:]) == set(JOINT_NAMES)
    for frame in (*FRAMES, "trunk", "torso", "left_hip_yaw"):
        assert pin_model.existFrame(frame), frame


def test_total_mass_is_hoap2s(pin_model, mj_model):
    mass = sum(inertia.mass for inertia in pin_model.inertias)
    assert 6.2 <= mass <= 7.2
    assert mass == pytest.approx(7.16, abs=0.01)  # [W], hands and force plates included
    assert mj_model.body_mass.sum() == pytest.approx(mass, abs=1e-9)


def test_leg_dimensions(pin_model):
    data = pin_model.createData()
    pinocchio.forwardKinematics(pin_model, data, pinocchio.neutral(pin_model))

    def joint_position(name):
        return data.oMi[pin_model.getJointId(name)].translation

    hip_spacing = joint_position("left_hip_yaw") - joint_position("right_hip_yaw")
    np.testing.assert_allclose(hip_spacing, [0.0, 0.078, 0.0], atol=1e-12)
    for side in ("left", "right"):
        thigh = joint_position(f"{side}_hip_pitch") - joint_position(f"{side}_knee")
        shank = joint_position(f"{side}_knee") - joint_position(f"{side}_ankle_pitch")
        np.testing.assert_allclose(thigh, [0.0, 0.0, 0.100], atol=1e-12)
        np.testing.assert_allclose(shank, [0.0, 0.0, 0.100], atol=1e-12)


def test_standing_straight_height_from_every_geom(mj_model):
    data = mujoco.MjData(mj_model)
    zero = np.zeros(len(JOINT_NAMES))
    data.qpos[:] = to_mujoco_qpos(mj_model, zero, base_pose_on_floor(zero))
    mujoco.mj_kinematics(mj_model, data)
    corners = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for g in range(mj_model.ngeom):
        half = mj_model.geom_size[g]
        if mj_model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            half = np.array([half[0], half[0], half[1]])
        elif mj_model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            half = np.full(3, half[0])
        rotation = data.geom_xmat[g].reshape(3, 3)
        corners.append(data.geom_xpos[g] + (signs * half) @ rotation.T)
    z = np.concatenate(corners)[:, 2]
    assert z.min() == pytest.approx(0.0, abs=1e-9)  # the soles are the lowest points
    assert 0.48 <= z.max() <= 0.50


def test_mujoco_model_keeps_frames_visuals_and_joints(mj_model):
    hinges = [mj_model.joint(j).name for j in range(mj_model.njnt)
              if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert sorted(hinges) == sorted(JOINT_NAMES)
    assert mj_model.joint(MUJOCO_FREE_JOINT).type == mujoco.mjtJoint.mjJNT_FREE
    for frame in FRAMES:
        assert mj_model.body(frame).mass == 0.0
    assert (mj_model.geom_group == 1).any(), "visual geoms were discarded"
    fixed = load_mujoco_model(floating_base=False)
    assert fixed.nq == len(JOINT_NAMES)


def test_pinocchio_and_mujoco_agree_on_frames_and_com(pin_model, mj_model):
    pin_data = pin_model.createData()
    mj_data = mujoco.MjData(mj_model)
    for q, base in _random_configurations(20):
        q_pin = to_pinocchio_q(pin_model, q, base)
        pinocchio.framesForwardKinematics(pin_model, pin_data, q_pin)
        mj_data.qpos[:] = to_mujoco_qpos(mj_model, q, base)
        mujoco.mj_kinematics(mj_model, mj_data)
        mujoco.mj_comPos(mj_model, mj_data)
        for frame in FRAMES:
            placement = pin_data.oMf[pin_model.getFrameId(frame)]
            body = mj_model.body(frame).id
            np.testing.assert_allclose(placement.translation, mj_data.xpos[body], atol=1e-6)
            np.testing.assert_allclose(placement.rotation, mj_data.xmat[body].reshape(3, 3),
                                       atol=1e-6)
        com = pinocchio.centerOfMass(pin_model, pin_data, q_pin)
        np.testing.assert_allclose(com, mj_data.subtree_com[0], atol=1e-6)


def test_placo_robot_wrapper_sees_the_25_joints():
    robot = load_placo_robot()
    assert set(robot.joint_names()) == set(JOINT_NAMES)


def test_placo_humanoid_finds_both_feet():
    robot = load_humanoid_robot()
    robot.update_kinematics()
    left, right = robot.get_T_world_left(), robot.get_T_world_right()
    np.testing.assert_allclose(left[:3, 3] - right[:3, 3], [0.0, 0.078, 0.0], atol=1e-9)
    np.testing.assert_allclose(left[:3, 3], robot.get_T_world_frame("left_foot")[:3, 3])
    # Straight legs: the sole is 2 x 0.100 m + 0.0405 m below the hip axes (trunk origin).
    trunk = robot.get_T_world_trunk()
    assert trunk[2, 3] - left[2, 3] == pytest.approx(0.2405, abs=1e-9)


def test_placo_walk_pattern_generator_walks_it_unchanged():
    import placo

    robot = load_humanoid_robot()
    parameters = placo.HumanoidParameters()
    parameters.single_support_duration = 0.4
    parameters.single_support_timesteps = 10
    parameters.double_support_ratio = 0.0
    parameters.startend_double_support_ratio = 1.5
    parameters.planned_timesteps = 48
    parameters.walk_com_height = 0.21
    parameters.walk_foot_height = 0.02
    parameters.walk_trunk_pitch = 0.0
    parameters.foot_length = 0.094
    parameters.foot_width = 0.056  # below feet_spacing - 0.02, see measured-notes.md
    parameters.feet_spacing = 0.078
    parameters.walk_max_dx_forward = 0.05
    solver = placo.KinematicsSolver(robot)
    solver.enable_velocity_limits(True)
    solver.dt = 0.01
    tasks = placo.WalkTasks()
    tasks.initialize_tasks(solver, robot)
    tasks.reach_initial_pose(np.eye(4), parameters.feet_spacing, parameters.walk_com_height,
                             parameters.walk_trunk_pitch)
    planner = placo.FootstepsPlannerRepetitive(parameters)
    planner.configure(0.03, 0.0, 0.0, 8)
    footsteps = planner.plan(placo.HumanoidRobot_Side.left, robot.get_T_world_left(),
                             robot.get_T_world_right())
    supports = placo.FootstepsPlanner.make_supports(footsteps, 0.0, True, False, True)
    generator = placo.WalkPatternGenerator(robot, parameters)
    trajectory = generator.plan(supports, robot.com_world(), 0.0)
    worst = 0.0
    for t in np.arange(0.0, trajectory.t_end, solver.dt).tolist():
        tasks.update_tasks_from_trajectory(trajectory, t)
        robot.update_kinematics()
        solver.solve(True)
        if not trajectory.support_is_both(t):
            robot.update_support_side(str(trajectory.support_side(t)))
            robot.ensure_on_floor()
        target = trajectory.get_T_world_left(t)[:3, 3]
        worst = max(worst, np.linalg.norm(robot.get_T_world_left()[:3, 3] - target))
    assert worst < 1e-3
    assert robot.get_T_world_left()[0, 3] == pytest.approx(7 * 0.03, abs=1e-3)
    for name, lower, upper in zip(JOINT_NAMES, LOWER_LIMITS, UPPER_LIMITS, strict=True):
        assert lower - 1e-6 <= robot.get_joint(name) <= upper + 1e-6, name


@pytest.mark.parametrize(("joint", "angle", "frame", "component", "direction"), [
    ("left_hip_pitch", 0.3, "left_foot", 0, -1),        # leg swings backwards
    ("left_hip_roll", 0.3, "left_foot", 1, +1),         # left leg out to the left
    ("right_hip_roll", -0.3, "right_foot", 1, -1),      # right leg out to the right
    ("left_knee", 0.5, "left_foot", 0, -1),             # shank folds backwards
    ("left_shoulder_pitch", 1.0, "left_hand", 2, -1),   # arm swings down
    ("left_shoulder_roll", 0.5, "left_hand", 1, +1),    # arm out to the left
    ("left_elbow", -0.5, "left_hand", 2, +1),           # forearm bends up
    ("waist_pitch", 0.3, "head", 0, +1),                # torso leans forward
    ("head_pitch", 0.5, "camera", 2, -1),               # head looks down
])
def test_joint_signs_are_as_documented(pin_model, joint, angle, frame, component, direction):
    data = pin_model.createData()
    q = np.zeros(len(JOINT_NAMES))
    positions = []
    for value in (0.0, angle):
        q[JOINT_NAMES.index(joint)] = value
        pinocchio.framesForwardKinematics(pin_model, data, to_pinocchio_q(pin_model, q))
        positions.append(data.oMf[pin_model.getFrameId(frame)].translation[component])
    assert direction * (positions[1] - positions[0]) > 0.01
