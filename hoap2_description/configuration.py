"""Joint vectors: canonical order <-> Pinocchio ``q`` and MuJoCo ``qpos``, and limit arrays.

A canonical joint vector is (25,) rad in ``JOINT_NAMES`` order. A base pose is (7,): the
position of ``trunk`` in the world (x, y, z) m, then its orientation quaternion
(qx, qy, qz, qw), Pinocchio's order (MuJoCo's free joint stores qw first; converted here).
Pinocchio and MuJoCo order the joints differently from each other and from the canonical
order, so every mapping goes by joint name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hoap2_description.exceptions import InvalidConfigurationError
from hoap2_description.joints import JOINT_NAMES, JOINTS

QUATERNION_NORM_TOLERANCE = 1e-6
"""|‖q‖ − 1| allowed in ``base_pose`` quaternions:
float64 quaternions from an IK or a simulator are unit to ~1e-15, while one rounded to a few
decimals (or not normalised at all) is caught. Poses are rejected, not renormalised, because a
non-unit quaternion is a sign of a wrong column order or units upstream."""

if TYPE_CHECKING:
    import mujoco
    import pinocchio


def _read_only(values: list[float]) -> np.ndarray:
    array = np.array(values)
    array.flags.writeable = False  # shared module constants: copy before changing
    return array


LOWER_LIMITS = _read_only([j.lower for j in JOINTS])
"""(25,) lower position limits, canonical order, rad."""
UPPER_LIMITS = _read_only([j.upper for j in JOINTS])
"""(25,) upper position limits, canonical order, rad."""
VELOCITY_LIMITS = _read_only([j.velocity for j in JOINTS])
"""(25,) speed limits, canonical order, rad/s."""
EFFORT_LIMITS = _read_only([j.effort for j in JOINTS])
"""(25,) torque limits, canonical order, N·m."""

IDENTITY_BASE_POSE = _read_only([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def _joint_vector(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (len(JOINT_NAMES),):
        raise InvalidConfigurationError(
            f"joint vector has shape {q.shape}, expected ({len(JOINT_NAMES)},) in canonical order"
        )
    return q


def _base_pose(base_pose: np.ndarray | None) -> np.ndarray:
    if base_pose is None:
        return IDENTITY_BASE_POSE.copy()
    base_pose = np.asarray(base_pose, dtype=float)
    if base_pose.shape != (7,):
        raise InvalidConfigurationError(
            f"base pose has shape {base_pose.shape}, expected (7,): x, y, z, qx, qy, qz, qw"
        )
    norm = np.linalg.norm(base_pose[3:])
    if not np.isfinite(norm) or abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InvalidConfigurationError(
            f"base pose quaternion {base_pose[3:]} has norm {norm}, expected a unit quaternion"
        )
    return base_pose


@dataclass(frozen=True)
class _Layout:
    """Where a simulator's configuration vector keeps HOAP-2's joints and base.

    joints: (25,) index of each canonical joint. base: index of the free joint's 7 entries, or
    ``None`` for a fixed base. quaternion: indices into (qx, qy, qz, qw) in storage order.
    """

    what: str
    size: int
    joints: np.ndarray
    base: int | None
    quaternion: tuple[int, int, int, int]


def _compose(layout: _Layout, template: np.ndarray, q: np.ndarray,
             base_pose: np.ndarray | None) -> np.ndarray:
    q = _joint_vector(q)
    out = np.array(template, dtype=float)
    if layout.base is not None:
        pose = _base_pose(base_pose)
        out[layout.base:layout.base + 3] = pose[:3]
        out[layout.base + 3:layout.base + 7] = pose[3:][list(layout.quaternion)]
    elif base_pose is not None:
        raise InvalidConfigurationError(f"base pose given for a fixed-base {layout.what} model")
    out[layout.joints] = q
    return out


def _split(layout: _Layout, vector: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    vector = np.asarray(vector, dtype=float)
    if vector.shape != (layout.size,):
        raise InvalidConfigurationError(
            f"{layout.what} configuration has shape {vector.shape}, expected ({layout.size},)"
        )
    base = None
    if layout.base is not None:
        quaternion = np.empty(4)
        quaternion[list(layout.quaternion)] = vector[layout.base + 3:layout.base + 7]
        base = np.concatenate([vector[layout.base:layout.base + 3], quaternion])
    return vector[layout.joints].copy(), base


def _missing(what: str, names: list[str]) -> None:
    if names:
        raise InvalidConfigurationError(f"{what} model lacks joint(s) {', '.join(names)}")


def pinocchio_q_indices(model: pinocchio.Model) -> np.ndarray:
    """(25,) index in Pinocchio's ``q`` of each canonical joint."""
    _missing("Pinocchio", [n for n in JOINT_NAMES if not model.existJointName(n)])
    return np.array([model.idx_qs[model.getJointId(n)] for n in JOINT_NAMES])


def _pinocchio_layout(model: pinocchio.Model) -> _Layout:
    free = model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
    return _Layout("Pinocchio", model.nq, pinocchio_q_indices(model),
                   model.idx_qs[1] if free else None, (0, 1, 2, 3))


def to_pinocchio_q(model: pinocchio.Model, q: np.ndarray,
                   base_pose: np.ndarray | None = None) -> np.ndarray:
    """(nq,) Pinocchio configuration for canonical ``q`` (25,) rad and ``base_pose`` (7,)
    (identity when omitted; must be omitted for a fixed-base model)."""
    return _compose(_pinocchio_layout(model), np.zeros(model.nq), q, base_pose)


def from_pinocchio_q(model: pinocchio.Model,
                     q_pin: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(canonical q (25,) rad, base pose (7,) or ``None`` for a fixed base) from Pinocchio's."""
    return _split(_pinocchio_layout(model), q_pin)


def mujoco_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """(25,) index in MuJoCo's ``qpos`` of each canonical joint."""
    import mujoco

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    _missing("MuJoCo", [n for n, i in zip(JOINT_NAMES, ids, strict=True) if i < 0])
    return model.jnt_qposadr[ids]


def _mujoco_layout(model: mujoco.MjModel) -> _Layout:
    import mujoco

    free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    base = int(model.jnt_qposadr[free[0]]) if len(free) else None
    # MuJoCo stores (qw, qx, qy, qz).
    return _Layout("MuJoCo", model.nq, mujoco_qpos_indices(model), base, (3, 0, 1, 2))


def to_mujoco_qpos(model: mujoco.MjModel, q: np.ndarray,
                   base_pose: np.ndarray | None = None) -> np.ndarray:
    """(nq,) MuJoCo ``qpos`` for canonical ``q`` (25,) rad and ``base_pose`` (7,), xyzw quaternion
    (identity when omitted; must be omitted for a model without a free joint)."""
    return _compose(_mujoco_layout(model), model.qpos0, q, base_pose)


def from_mujoco_qpos(model: mujoco.MjModel,
                     qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(canonical q (25,) rad, base pose (7,) xyzw or ``None`` without a free joint)."""
    return _split(_mujoco_layout(model), qpos)
