"""BVH reader: hierarchy, per-joint Euler channels, forward kinematics to world joint positions.

Every joint's world position, and every End Site's (named ``<joint>_End``), becomes a "marker".
Conventions: a joint's rotation channels compose in the order listed, intrinsically
(``Zrotation Yrotation Xrotation`` is R = Rz·Ry·Rx, angles in degrees); a joint's local
translation is its OFFSET, with each component given by a position channel replaced by that
channel's value (root and non-root joints alike). BVH carries no unit, so the unit is inferred
from the body size unless given (usually cm; CMU's ASF conversions are in ``cmu``, 1/0.45
inch), and the up axis is detected (usually +y) unless given. Joint names lose any ``prefix:``
namespace (``mixamorig:Hips`` -> ``Hips``). A first frame that jumps far from the rest of the
clip (the T-pose iClone and other converters prepend) is dropped and reported.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from retarget.exceptions import MocapFormatError
from retarget.markers import MarkerTrajectory
from retarget.raw import RawPoints, to_trajectory

ROTATION_CHANNELS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
POSITION_CHANNELS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
TPOSE_JUMP_FACTOR = 10.0  # first-frame jump vs the median frame-to-frame motion
TPOSE_MIN_JUMP = 0.05  # ... and at least this fraction of the body's size


@dataclass
class BvhJoint:
    """One node of the hierarchy. offset: (3,) file units; channels: names in file order."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    first_column: int = 0


def parse_bvh(path: str | os.PathLike) -> tuple[list[BvhJoint], np.ndarray, float]:
    """(joints incl. End Sites, (T, C) channel values, frame time s) of a BVH file."""
    path = Path(path)
    tokens = path.read_text(encoding="utf-8", errors="replace").split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise MocapFormatError(f"{path}: not a BVH file (it should start with 'HIERARCHY')")
    joints: list[BvhJoint] = []
    stack: list[int] = []
    columns = 0
    position = 1

    def take() -> str:
        nonlocal position
        if position >= len(tokens):
            raise MocapFormatError(f"{path}: file ends inside the hierarchy (truncated?)")
        position += 1
        return tokens[position - 1]

    def number(what: str) -> float:
        text = take()
        try:
            return float(text)
        except ValueError:
            raise MocapFormatError(f"{path}: expected a number for {what}, found "
                                   f"'{text}'") from None

    while True:
        token = take()
        if token in ("ROOT", "JOINT"):
            name = take()
        elif token == "End":
            take()  # "Site"
            name = f"{joints[stack[-1]].name}_End"
        elif token == "}":
            stack.pop()
            if not stack:
                break
            continue
        else:
            raise MocapFormatError(f"{path}: unexpected '{token}' in the hierarchy")
        if take() != "{":
            raise MocapFormatError(f"{path}: expected '{{' after {name}")
        if take() != "OFFSET":
            raise MocapFormatError(f"{path}: joint '{name}' has no OFFSET")
        offset = np.array([number(f"{name} OFFSET") for _ in range(3)])
        joint = BvhJoint(name, stack[-1] if stack else -1, offset, first_column=columns)
        if token != "End":
            if take() != "CHANNELS":
                raise MocapFormatError(f"{path}: joint '{name}' has no CHANNELS")
            for _ in range(int(number(f"{name} CHANNELS count"))):
                channel = take()
                if channel not in ROTATION_CHANNELS and channel not in POSITION_CHANNELS:
                    raise MocapFormatError(f"{path}: joint '{name}' has unknown channel "
                                           f"'{channel}' (expected X/Y/Z position/rotation)")
                joint.channels.append(channel)
            columns += len(joint.channels)
        joints.append(joint)
        stack.append(len(joints) - 1)
    if take() != "MOTION" or take() != "Frames:":
        raise MocapFormatError(f"{path}: expected 'MOTION' and 'Frames:' after the hierarchy")
    frames = int(number("Frames"))
    if take() != "Frame" or take() != "Time:":
        raise MocapFormatError(f"{path}: expected 'Frame Time:'")
    frame_time = number("Frame Time")
    values = tokens[position:]
    if len(values) < frames * columns:
        raise MocapFormatError(f"{path}: truncated: {frames} frames x {columns} channels "
                               f"announced, {len(values)} values found")
    try:
        motion = np.array(values[:frames * columns], dtype=float).reshape(frames, columns)
    except ValueError as exc:
        raise MocapFormatError(f"{path}: non-numeric motion value ({exc})") from None
    return joints, motion, frame_time


def axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices about the "X", "Y" or "Z" axis by ``degrees`` (T,).

    NumPy rather than SciPy's ``Rotation``: importing ``scipy.spatial`` costs more than the
    rest of a CMU file's retargeting start-up.
    """
    angles = np.radians(degrees)
    cos, sin = np.cos(angles), np.sin(angles)
    first, second = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    matrices = np.zeros((len(angles), 3, 3))
    matrices[:, "XYZ".index(axis), "XYZ".index(axis)] = 1.0
    matrices[:, first, first] = matrices[:, second, second] = cos
    matrices[:, first, second] = -sin
    matrices[:, second, first] = sin
    return matrices


def forward_kinematics(joints: list[BvhJoint], motion: np.ndarray) -> np.ndarray:
    """(T, J, 3) world positions of every joint (and End Site), file units and axes."""
    count = len(motion)
    rotations: list[np.ndarray] = []  # (T, 3, 3) world rotation of each joint
    positions = np.zeros((count, len(joints), 3))
    for j, joint in enumerate(joints):
        translation = np.tile(joint.offset, (count, 1))
        local = np.broadcast_to(np.eye(3), (count, 3, 3))
        for k, channel in enumerate(joint.channels):
            column = motion[:, joint.first_column + k]
            if channel in POSITION_CHANNELS:
                translation[:, POSITION_CHANNELS[channel]] = column
            else:  # intrinsic: each rotation about the axes already turned by the previous ones
                local = local @ axis_rotations(ROTATION_CHANNELS[channel], column)
        if joint.parent < 0:
            rotations.append(local)
            positions[:, j] = translation
        else:
            parent = rotations[joint.parent]
            rotations.append(parent @ local)
            positions[:, j] = positions[:, joint.parent] + np.einsum("tij,tj->ti", parent,
                                                                     translation)
    return positions


def read_bvh_raw(path: str | os.PathLike) -> RawPoints:
    """Parse a BVH file and run its forward kinematics into ``RawPoints``."""
    joints, motion, frame_time = parse_bvh(path)
    if not frame_time > 0:
        raise MocapFormatError(f"{path}: Frame Time is {frame_time}, expected seconds > 0")
    points = forward_kinematics(joints, motion)
    issues = []
    if _starts_with_tpose(points):
        points = points[1:]
        issues.append("frames: dropped frame 0, a rest pose (T-pose) prepended to the motion")
    rate = 1.0 / frame_time
    rate = float(np.round(rate)) if abs(rate - np.round(rate)) < 1e-3 * rate else rate
    names = _without_namespaces(tuple(j.name for j in joints), issues)
    return RawPoints(str(path), names, points, rate, "", "BVH", "",
                     issues, {"format": "bvh", "frame_time": frame_time,
                              "parents": [j.parent for j in joints],
                              "joint_names_in_file": [j.name for j in joints]})


def read_bvh(path: str | os.PathLike, units: str | None = None, up: str | None = None,
             start: float | None = None, end: float | None = None,
             rate: float | None = None) -> MarkerTrajectory:
    """Read a BVH file as a ``MarkerTrajectory`` (see ``retarget.raw.to_trajectory``)."""
    return to_trajectory(read_bvh_raw(path), units, up, start, end, rate)


def _without_namespaces(names: tuple[str, ...], issues: list[str]) -> tuple[str, ...]:
    """``names`` with any ``prefix:`` namespace removed (``mixamorig:Hips`` -> ``Hips``) so the
    presets match; kept as they are when removing it would make two names equal."""
    bare = tuple(name.rsplit(":", 1)[-1] for name in names)
    prefixes = sorted({name[:-len(b)] for name, b in zip(names, bare, strict=True) if name != b})
    if not prefixes:
        return names
    if len(set(bare)) < len(bare):
        issues.append(f"names: kept the namespace prefixes {', '.join(prefixes)}: without "
                      "them two joints would share a name")
        return names
    issues.append(f"names: removed the namespace prefix {', '.join(prefixes)} from "
                  f"{sum(n != b for n, b in zip(names, bare, strict=True))} joint names")
    return bare


def _starts_with_tpose(points: np.ndarray) -> bool:
    """True when frame 0's pose (relative to the root) jumps far from frame 1's."""
    if len(points) < 3:
        return False
    shape = points - points[:, :1]
    steps = np.linalg.norm(np.diff(shape, axis=0), axis=2).mean(axis=1)
    size = np.ptp(shape[1], axis=0).max()
    return bool(steps[0] > TPOSE_JUMP_FACTOR * np.median(steps[1:])
                and steps[0] > TPOSE_MIN_JUMP * size)
