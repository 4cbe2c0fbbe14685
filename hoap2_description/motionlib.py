"""Motion-library export: a ``JointTrajectory`` as the ``.npz`` that humanoid motion-tracking
(RL imitation) training code loads.

Keys, T frames, B = every link of ``hoap2.urdf`` (34), all in the world frame (z up):

- ``fps`` () Hz; ``joint_names`` (25,) canonical order; ``body_names`` (B,) URDF link names;
- ``root_pos`` (T, 3) m and ``root_rot`` (T, 4) quaternion x, y, z, w: the pose of ``trunk``;
- ``root_lin_vel`` (T, 3) m/s and ``root_ang_vel`` (T, 3) rad/s, both in the world frame;
- ``dof_pos`` (T, 25) rad and ``dof_vel`` (T, 25) rad/s;
- ``body_pos`` (T, B, 3) m, each link frame's origin (Pinocchio forward kinematics).

Velocities are central differences of the positions (one-sided at the first and last frame);
the angular one is the rotation vector of R[t+1]·R[t-1]ᵀ over 2/fps. Names are fixed-width
unicode arrays, so ``np.load(path, allow_pickle=False)`` reads every key.
"""

from __future__ import annotations

import io
import os
import zipfile
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hoap2_description.configuration import to_pinocchio_q
from hoap2_description.exceptions import FileFormatError, InvalidTrajectoryError
from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.joints import JOINT_NAMES
from hoap2_description.poses import home_pose
from hoap2_description.trajectory import JointTrajectory


@cache
def _model():
    import pinocchio

    from hoap2_description.models import load_pinocchio_model

    model = load_pinocchio_model(floating_base=True)
    bodies = [f for f in range(model.nframes)
              if model.frames[f].type == pinocchio.FrameType.BODY]
    return model, model.createData(), bodies


def body_names() -> tuple[str, ...]:
    """The URDF's link names, in Pinocchio's frame order (the columns of ``body_pos``)."""
    model, _, bodies = _model()
    return tuple(model.frames[f].name for f in bodies)


def body_positions(q: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
    """(T, B, 3) world positions, m, of every link origin for canonical joints ``q`` (T, 25) rad
    and trunk poses ``base_pose`` (T, 7) (x, y, z m; qx, qy, qz, qw)."""
    import pinocchio

    model, data, bodies = _model()
    out = np.empty((len(q), len(bodies), 3))
    for t, (joints, base) in enumerate(zip(q, base_pose, strict=True)):
        pinocchio.framesForwardKinematics(model, data, to_pinocchio_q(model, joints, base))
        out[t] = [data.oMf[f].translation for f in bodies]
    return out


def world_angular_velocity(quaternions: np.ndarray, fps: float) -> np.ndarray:
    """(T, 3) rad/s in the world frame from (T, 4) x, y, z, w orientations sampled at ``fps``:
    central differences, one-sided at the ends."""
    rotations = Rotation.from_quat(quaternions)
    later = np.r_[np.arange(1, len(rotations)), len(rotations) - 1]
    earlier = np.r_[0, np.arange(len(rotations) - 1)]
    span = (later - earlier) / fps
    return (rotations[later] * rotations[earlier].inv()).as_rotvec() / span[:, None]


@dataclass
class MotionLibrary:
    """One clip in the motion-library layout (keys, shapes and units: the module docstring)."""

    fps: float
    joint_names: np.ndarray
    root_pos: np.ndarray
    root_rot: np.ndarray
    root_lin_vel: np.ndarray
    root_ang_vel: np.ndarray
    dof_pos: np.ndarray
    dof_vel: np.ndarray
    body_names: np.ndarray
    body_pos: np.ndarray

    @classmethod
    def from_trajectory(cls, trajectory: JointTrajectory) -> MotionLibrary:
        """The clip of ``trajectory``, which needs a base pose and at least 2 frames; joints it
        lacks stay at ``home_pose``."""
        if trajectory.base_pose is None:
            raise InvalidTrajectoryError("the trajectory has no base_pose; a motion library "
                                         "needs the root's path")
        if trajectory.n_frames < 2:
            raise InvalidTrajectoryError(f"the trajectory has {trajectory.n_frames} frame(s), "
                                         "expected at least 2 for the velocities")
        fps = float(trajectory.rate)
        dof_pos = trajectory.full(home_pose())
        root_pos, root_rot = trajectory.base_pose[:, :3], trajectory.base_pose[:, 3:]
        return cls(
            fps=fps, joint_names=np.array(JOINT_NAMES), root_pos=root_pos.copy(),
            root_rot=root_rot.copy(), root_lin_vel=np.gradient(root_pos, 1 / fps, axis=0),
            root_ang_vel=world_angular_velocity(root_rot, fps), dof_pos=dof_pos,
            dof_vel=np.gradient(dof_pos, 1 / fps, axis=0), body_names=np.array(body_names()),
            body_pos=body_positions(dof_pos, trajectory.base_pose))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the ``.npz`` atomically (no pickled members)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise FileFormatError(f"{path}: expected a file name ending in .npz")
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **{f.name: np.asarray(getattr(self, f.name))
                                       for f in fields(self)})
        return atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike) -> MotionLibrary:
        """Read a motion-library ``.npz``; a missing key or a wrong shape raises
        ``FileFormatError`` naming the file and the key."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (zipfile.BadZipFile, ValueError, OSError) as exc:
            raise FileFormatError(f"{path}: not a readable .npz archive ({exc})") from None
        keys = [f.name for f in fields(cls)]
        missing = [key for key in keys if key not in arrays]
        if missing:
            raise FileFormatError(f"{path}: missing key(s) {', '.join(missing)}; a motion "
                                  f"library has {', '.join(keys)}")
        frames, n_bodies = len(arrays["root_pos"]), len(arrays["body_names"])
        expected = {"fps": (), "joint_names": (len(JOINT_NAMES),), "root_pos": (frames, 3),
                    "root_rot": (frames, 4), "root_lin_vel": (frames, 3),
                    "root_ang_vel": (frames, 3), "dof_pos": (frames, len(JOINT_NAMES)),
                    "dof_vel": (frames, len(JOINT_NAMES)), "body_names": (n_bodies,),
                    "body_pos": (frames, n_bodies, 3)}
        for key, shape in expected.items():
            if arrays[key].shape != shape:
                raise FileFormatError(f"{path}: key '{key}' has shape {arrays[key].shape}, "
                                      f"expected {shape}")
        return cls(**{key: arrays[key] for key in keys}
                   | {"fps": float(arrays["fps"])})

    def to_trajectory(self) -> JointTrajectory:
        """The ``JointTrajectory`` the clip holds (velocities and bodies are derived from it)."""
        return JointTrajectory(tuple(str(n) for n in self.joint_names), self.fps, self.dof_pos,
                               np.hstack([self.root_pos, self.root_rot]))
