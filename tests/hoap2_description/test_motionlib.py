"""hoap2_description.motionlib: the motion-library .npz, its keys, shapes and units, checked
against finite differences, a known rotation and Pinocchio's forward kinematics."""

import numpy as np
import pinocchio
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description.exceptions import FileFormatError, InvalidTrajectoryError
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.models import load_pinocchio_model
from hoap2_description.motionlib import MotionLibrary
from hoap2_description.poses import home_pose
from hoap2_description.trajectory import JointTrajectory

RATE = 100.0
T = 120
YAW_RATE = 0.5  # rad/s about the world z axis
TILT = 0.3  # rad about the trunk's own x axis
KEYS = {"fps", "joint_names", "root_pos", "root_rot", "root_lin_vel", "root_ang_vel",
        "dof_pos", "dof_vel", "body_names", "body_pos"}


def _walk(rotations: Rotation | None = None) -> JointTrajectory:
    """1.2 s: every joint swinging 0.1 rad about home, the trunk moving at 0.3 m/s along x and
    bobbing, turning at YAW_RATE about the world z axis while tilted by TILT."""
    time = np.arange(T) / RATE
    phases = np.arange(len(JOINT_NAMES))
    q = home_pose() + 0.1 * np.sin(2 * np.pi * time[:, None] + phases)
    if rotations is None:
        turn = Rotation.from_euler("z", YAW_RATE * time[:, None])
        rotations = turn * Rotation.from_euler("x", TILT)
    position = np.column_stack([0.3 * time, np.zeros(T), 0.25 + 0.01 * np.sin(4 * time)])
    return JointTrajectory(JOINT_NAMES, RATE, q, np.hstack([position, rotations.as_quat()]))


@pytest.fixture(scope="module")
def library() -> MotionLibrary:
    return MotionLibrary.from_trajectory(_walk())


def test_the_file_has_the_keys_and_loads_without_pickle(library, tmp_path):
    path = library.save(tmp_path / "walk.npz")
    with np.load(path, allow_pickle=False) as archive:
        assert set(archive.files) == KEYS
        for key in ("joint_names", "body_names"):
            assert archive[key].dtype.kind == "U"  # fixed-width unicode, not objects
        assert archive["fps"].shape == () and float(archive["fps"]) == RATE
        shapes = {key: archive[key].shape for key in KEYS - {"fps"}}
    bodies = len(library.body_names)
    assert bodies == 34  # every link of hoap2.urdf
    assert shapes == {"joint_names": (25,), "root_pos": (T, 3), "root_rot": (T, 4),
                      "root_lin_vel": (T, 3), "root_ang_vel": (T, 3), "dof_pos": (T, 25),
                      "dof_vel": (T, 25), "body_names": (bodies,), "body_pos": (T, bodies, 3)}


def test_round_trip_keeps_every_value(library, tmp_path):
    again = MotionLibrary.load(library.save(tmp_path / "walk.npz"))
    assert again.fps == library.fps
    for key in KEYS - {"fps"}:
        np.testing.assert_array_equal(getattr(again, key), getattr(library, key))
    trajectory = again.to_trajectory()
    walk = _walk()
    np.testing.assert_array_equal(trajectory.q, walk.q)
    np.testing.assert_array_equal(trajectory.base_pose, walk.base_pose)
    assert tuple(library.joint_names) == JOINT_NAMES


def test_positions_are_the_trajectory_root_pose_xyzw_and_angles_in_rad(library):
    walk = _walk()
    np.testing.assert_array_equal(library.root_pos, walk.base_pose[:, :3])
    np.testing.assert_array_equal(library.root_rot, walk.base_pose[:, 3:])  # x, y, z, w
    np.testing.assert_array_equal(library.dof_pos, walk.q)


def test_velocities_are_finite_differences_of_the_positions(library):
    np.testing.assert_allclose(library.root_lin_vel,
                               np.gradient(library.root_pos, 1 / RATE, axis=0))
    np.testing.assert_allclose(library.dof_vel, np.gradient(library.dof_pos, 1 / RATE, axis=0))
    # and close to the motion's own derivatives (second-order differences inside the clip)
    time = np.arange(T) / RATE
    np.testing.assert_allclose(library.root_lin_vel[1:-1, 0], 0.3)
    np.testing.assert_allclose(library.root_lin_vel[1:-1, 2], 0.04 * np.cos(4 * time[1:-1]),
                               atol=2e-5)  # central differences err by f''' h^2 / 6
    swing = 0.2 * np.pi * np.cos(2 * np.pi * time[:, None] + np.arange(25))
    np.testing.assert_allclose(library.dof_vel[1:-1], swing[1:-1], atol=1e-3)


def test_root_angular_velocity_is_in_the_world_frame(library):
    # A turn about the world z axis while tilted: (0, 0, YAW_RATE) in the world, which in the
    # trunk's own frame would be (0, YAW_RATE sin TILT, YAW_RATE cos TILT).
    np.testing.assert_allclose(library.root_ang_vel, np.tile([0, 0, YAW_RATE], (T, 1)),
                               atol=1e-9)


def test_root_angular_velocity_matches_the_quaternion_derivative():
    time = np.arange(T) / RATE
    rotations = Rotation.from_rotvec(np.column_stack([0.4 * np.sin(3 * time), 0.2 * time,
                                                      np.cos(2 * time)]))
    library = MotionLibrary.from_trajectory(_walk(rotations))
    xyzw = library.root_rot
    derivative = np.gradient(xyzw, 1 / RATE, axis=0)
    # world-frame ω = 2 q̇ ⊗ q⁻¹ (vector part), with q = (v, w)
    v, w = xyzw[:, :3], xyzw[:, 3:]
    dv, dw = derivative[:, :3], derivative[:, 3:]
    omega = 2 * (w * dv - dw * v - np.cross(dv, v))
    np.testing.assert_allclose(library.root_ang_vel[1:-1], omega[1:-1], atol=2e-4)


@pytest.mark.parametrize("frame", [0, 57, T - 1])
def test_body_positions_are_pinocchio_forward_kinematics(library, frame):
    model = load_pinocchio_model()
    data = model.createData()
    q_pin = np.zeros(model.nq)
    q_pin[:7] = np.r_[library.root_pos[frame], library.root_rot[frame]]
    for name, angle in zip(library.joint_names, library.dof_pos[frame], strict=True):
        q_pin[model.idx_qs[model.getJointId(str(name))]] = angle
    pinocchio.framesForwardKinematics(model, data, q_pin)
    for b, name in enumerate(library.body_names):
        expected = data.oMf[model.getFrameId(str(name))].translation
        np.testing.assert_allclose(library.body_pos[frame, b], expected, atol=1e-12)
    trunk = list(library.body_names).index("trunk")
    np.testing.assert_allclose(library.body_pos[:, trunk], library.root_pos, atol=1e-12)


def test_a_trajectory_without_root_or_with_one_frame_is_refused():
    walk = _walk()
    with pytest.raises(InvalidTrajectoryError, match="no base_pose"):
        MotionLibrary.from_trajectory(JointTrajectory(JOINT_NAMES, RATE, walk.q))
    with pytest.raises(InvalidTrajectoryError, match="1 frame"):
        MotionLibrary.from_trajectory(walk.slice(0, 1))


def test_joints_the_trajectory_lacks_stay_at_home():
    walk = _walk()
    legs = JointTrajectory(JOINT_NAMES[:12], RATE, walk.q[:, :12], walk.base_pose)
    library = MotionLibrary.from_trajectory(legs)
    np.testing.assert_array_equal(library.dof_pos[:, 12:], np.tile(home_pose()[12:], (T, 1)))


def test_a_file_lacking_a_key_or_of_the_wrong_shape_is_named(library, tmp_path):
    arrays = {key: getattr(library, key) for key in KEYS}
    path = tmp_path / "bad.npz"
    np.savez(path, **{k: v for k, v in arrays.items() if k != "dof_vel"})
    with pytest.raises(FileFormatError, match=rf"{path}: missing key\(s\) dof_vel"):
        MotionLibrary.load(path)
    np.savez(path, **(arrays | {"body_pos": arrays["body_pos"][:, :3]}))
    with pytest.raises(FileFormatError, match="key 'body_pos' has shape"):
        MotionLibrary.load(path)
    with pytest.raises(FileFormatError, match=r"ending in \.npz"):
        library.save(tmp_path / "walk.pkl")
